# Attitude controller (agro_control attitude_controller). Gains: the paper's.
attitude_controller:
  ros__parameters:
    kp_roll_nm_rad: 75.0
    kd_roll_nm_s_rad: 12.0
    kp_pitch_nm_rad: 75.0
    kd_pitch_nm_s_rad: 12.0
    kp_yaw_nm_rad: 0.0
    kd_yaw_nm_s_rad: 0.0
    freefall_alpha_rad: 0.7853981633974483   # pi/4, the paper's isotropic configuration
    enabled: true                             # false: zero wheel torque in FREEFALL (the "controller off" runs)
