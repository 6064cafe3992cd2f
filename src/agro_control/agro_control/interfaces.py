"""Topic and service names and QoS profiles shared by every AGRO node.

The simulator and the hardware drivers use these same definitions, which is what makes
the simulator a drop-in: no other node can tell which of them is running.
"""
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)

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

SENSOR_QOS: QoSProfile = qos_profile_sensor_data
"""Sensors (IMU, joint states): best effort, keep last 5."""

COMMAND_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)
"""Commands and controller state: reliable, keep last 10."""

LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         history=HistoryPolicy.KEEP_LAST,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Mode and state: reliable, transient local, keep last 1 (late joiners get the last)."""

EVENT_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                       history=HistoryPolicy.KEEP_LAST,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Rare events (touchdown): reliable, transient local, keep last 10."""
