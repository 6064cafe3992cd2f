"""Topic, service and frame names shared by every AGRO node and tool (no ROS imports, so
the plain core modules and the bag tools use them too; the QoS profiles live in
agro_control.interfaces)."""

IMU_TOPIC = '/imu/data'                 # sensor_msgs/Imu, REP-145, frame imu_link
IMU_RPY_TOPIC = '/imu/rpy'              # geometry_msgs/Vector3Stamped [rad]
IMU_TEMPERATURE_TOPIC = '/imu/temperature'  # sensor_msgs/Temperature [deg C]
WHEEL_COMMAND_TOPIC = '/wheels/command'      # agro_msgs/WheelCommand
WHEEL_STATE_TOPIC = '/wheels/state'          # sensor_msgs/JointState
STEERING_COMMAND_TOPIC = '/steering/command'  # agro_msgs/SteeringCommand
STEERING_STATE_TOPIC = '/steering/state'      # sensor_msgs/JointState
CMD_VEL_TOPIC = '/cmd_vel'              # geometry_msgs/Twist
MODE_TOPIC = '/mode'                    # agro_msgs/Mode
ATTITUDE_STATE_TOPIC = '/attitude/state'  # agro_msgs/AttitudeControllerState
DIAGNOSTICS_TOPIC = '/diagnostics'      # diagnostic_msgs/DiagnosticArray
SIM_ODOM_TOPIC = '/sim/odom'            # nav_msgs/Odometry (ground truth)
SIM_TOUCHDOWN_TOPIC = '/sim/touchdown'  # agro_msgs/Touchdown (ground truth)
CLOCK_TOPIC = '/clock'                  # rosgraph_msgs/Clock

ARM_SERVICE = '/arm'                    # std_srvs/SetBool: true arms, false disarms
IMU_ZERO_GYROS_SERVICE = '/imu/zero_gyros'  # std_srvs/Trigger
IMU_RESET_EKF_SERVICE = '/imu/reset_ekf'    # std_srvs/Trigger

IMU_FRAME = 'imu_link'
BASE_FRAME = 'base_link'
ODOM_FRAME = 'odom'
