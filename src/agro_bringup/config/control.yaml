# Attitude controller (agro_control attitude_controller): overrides of its parameter table
# (agro_control/attitude_controller.py PARAMS: every parameter with its default, unit and
# range, docs/PARAMETERS.md; the node refuses a name it does not declare and a value out of
# range). The defaults are the paper's gains (roll and pitch 75 N m/rad, 12 N m s/rad; yaw
# off, it acts through beta) and the isotropic freefall configuration alpha = pi/4.
# Nothing is overridden by default; for example:
#   kp_roll_nm_rad: 80.0          # a retune of the roll gain [N m/rad]
#   enabled: false                # zero wheel torque in FREEFALL (the "controller off" runs)
#   speed_balance_gain: 0.5       # preferred torque -gain*tau_max*omega/omega_noload
# Units are in the names. Wheel order everywhere: front_right, front_left, rear_left, rear_right.
/**/attitude_controller:
  ros__parameters: {}
