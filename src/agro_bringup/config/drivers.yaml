# AGRO hardware drivers (agro_drivers): what this robot overrides. Every parameter's
# default, unit and range is in its node's PARAMS table (rendered in docs/PARAMETERS.md);
# protocol facts and their sources: docs/HARDWARE.md. "uncertain" marks a value no primary
# source confirms; check it on the robot and change it here.
# Run one odrive_driver per board, named odrive_front / odrive_rear
# (ros2 run agro_drivers odrive_driver --ros-args -r __node:=odrive_front --params-file ...).

/**/um7_driver:
  ros__parameters:
    port: /dev/ttyUSB0                  # the wiring: the UM7's USB serial adapter
    # Defaults worth checking on the robot (uncertain, see docs/HARDWARE.md): accel_unit g,
    # euler_rate_lsb_per_deg_s 16, mount_roll_rad/mount_pitch_rad/mount_yaw_rad 0 (sensor
    # sticker side up, x forward). world_frame enu (REP-103); nwu only for old recordings.

/**/odrive_front:
  ros__parameters:
    # robot-specific values only; every default, range and unit: the PARAMS table in
    # agro_drivers/odrive/node.py (docs/PARAMETERS.md "odrive_front"). Torque and speed clamps:
    # robot.motor_torque_limit_nm and robot.motor_no_load_speed_rad_s from robot.yaml
    # (the launch files load it before this file).
    port: /dev/ttyACM1
    wheels: [front_right, front_left]   # axis 0, axis 1
    directions: [1, -1]                 # uncertain: motor mirroring, check by spinning each wheel

/**/odrive_rear:
  ros__parameters:
    port: /dev/ttyACM2
    wheels: [rear_left, rear_right]
    directions: [-1, 1]                 # uncertain, as above

/**/servo_driver:
  ros__parameters:
    # robot-specific values only; defaults and ranges: PARAMS in agro_drivers/maestro/node.py.
    # steering/state is the servo model's estimate (robot.steering_* limits).
    port: /dev/ttyACM0                  # Maestro Command Port ("USB Dual Port" mode)
    channels: [0, 1, 2, 3]              # front_right, front_left, rear_left, rear_right
    # this robot's calibration (uncertain: HS-311's 0.1 deg/us, no HS-1000SGT data; the sign
    # per wheel follows the mounting). min_us/max_us: widen the Maestro channel limits
    # (default 992-2000 us) to match.
    center_us: [1500.0, 1500.0, 1500.0, 1500.0]
    us_per_rad: [572.958, 572.958, 572.958, 572.958]
    min_us: 900.0
    max_us: 2100.0

/**/rc_bridge:
  ros__parameters:
    port: /dev/ttyAMA0                  # the wiring: behind a hardware inverter
    # channels [1, 0, 3, 4] and scales [2.0, -1.0, -2.0] are the defaults: the transmitter's
    # channel order (AETR) and the full-stick speeds; override here for another radio.
