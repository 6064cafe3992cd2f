"""The rclpy QoS profiles of the topic table (:mod:`agro_common.topic_names`).

And the names re-exported for the nodes.

The simulator and the hardware drivers use these same definitions, which is what makes
the simulator a drop-in: no other node can tell which of them is running.
"""
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)

from agro_common import topic_names as names
from agro_common.topic_names import (  # noqa: F401 - re-exported here
    ACTUATOR_TOPICS, ARM_SERVICE, ATTITUDE_MARKERS_TOPIC, ATTITUDE_STATE_TOPIC, BASE_FRAME,
    CLOCK_TOPIC, CMD_VEL_TOPIC, DIAGNOSTICS_TOPIC, IMU_FRAME, IMU_RESET_EKF_SERVICE,
    IMU_RPY_TOPIC, IMU_TEMPERATURE_TOPIC, IMU_TOPIC, IMU_ZERO_GYROS_SERVICE,
    MODE_DETECTION_TOPIC, MODE_SETPOINT_TOPIC, MODE_TOPIC, ODOM_FRAME, SIGNED_ARM_SERVICE,
    SIM_MARKERS_TOPIC, SIM_ODOM_TOPIC, SIM_TOUCHDOWN_TOPIC, STEERING_COMMAND_TOPIC,
    STEERING_STATE_TOPIC, TOPICS, WHEEL_COMMAND_TOPIC, WHEEL_STATE_TOPIC, absolute)

SENSOR_QOS: QoSProfile = qos_profile_sensor_data
"""Sensors (IMU, joint states): best effort, keep last 5."""

COMMAND_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)
"""Commands and controller state: reliable, keep last 10."""

LATEST_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                        history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)
"""A command where only the newest counts (/cmd_vel): reliable, keep last 1, so a flood
never queues behind the IMU."""

LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         history=HistoryPolicy.KEEP_LAST,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Mode and state: reliable, transient local, keep last 1 (late joiners get the last)."""

EVENT_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                       history=HistoryPolicy.KEEP_LAST,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Rare events (touchdown): reliable, transient local, keep last 10."""

CLOCK_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                       history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)
"""/clock: reliable, keep last 10."""

QOS_BY_KIND: dict[str, QoSProfile] = {
    names.SENSOR: SENSOR_QOS, names.COMMAND: COMMAND_QOS, names.LATEST: LATEST_QOS,
    names.LATCHED: LATCHED_QOS, names.EVENT: EVENT_QOS, names.CLOCK: CLOCK_QOS,
}


def qos(topic: str) -> QoSProfile:
    """Return the QoS profile of a topic of the table.

    The topic is a relative name, or its absolute form in the root namespace.
    """
    key = topic if topic in TOPICS else topic.lstrip('/')
    return QOS_BY_KIND[TOPICS[key].qos]
