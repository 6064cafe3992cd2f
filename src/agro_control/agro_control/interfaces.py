"""Topic and service names and QoS profiles shared by every AGRO node.

The simulator and the hardware drivers use these same definitions, which is what makes
the simulator a drop-in: no other node can tell which of them is running.
"""
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)

from agro_control.topic_names import (  # noqa: F401 - re-exported here
    IMU_TOPIC, IMU_RPY_TOPIC, IMU_TEMPERATURE_TOPIC, WHEEL_COMMAND_TOPIC, WHEEL_STATE_TOPIC,
    STEERING_COMMAND_TOPIC, STEERING_STATE_TOPIC, CMD_VEL_TOPIC, MODE_TOPIC,
    ATTITUDE_STATE_TOPIC, DIAGNOSTICS_TOPIC, SIM_ODOM_TOPIC, SIM_TOUCHDOWN_TOPIC, CLOCK_TOPIC,
    ARM_SERVICE, IMU_ZERO_GYROS_SERVICE, IMU_RESET_EKF_SERVICE, IMU_FRAME, BASE_FRAME,
    ODOM_FRAME)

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
