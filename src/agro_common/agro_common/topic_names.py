"""Every topic and service of the AGRO graph in ONE table.

Name, type and QoS kind (no ROS imports, so the plain core modules and the bag tools use it
too; the rclpy QoS profiles are derived from the kinds in :mod:`agro_common.interfaces`).

Names are relative (``imu/data``), so ``--ros-args -r __ns:=/agro2`` puts a second robot on
the same domain; ``/diagnostics`` stays global by ROS convention. ``/clock`` is named
absolute (rclpy's time source subscribes to it), and every node of the AGRO graphs gets
``-r /clock:=clock`` (``agro_bringup.graph.REMAPPINGS``), so each robot has its own clock,
``/agro2/clock`` under ``/agro2``. Bags record
absolute names: :func:`absolute` gives the name a topic has under a namespace.
"""
from __future__ import annotations

import dataclasses

SENSOR = 'sensor'
"""QoS kind: sensor data (best effort, keep last 5; rclpy's qos_profile_sensor_data)."""
COMMAND = 'command'
"""QoS kind: commands and controller state (reliable, volatile, keep last 10)."""
LATEST = 'latest'
"""QoS kind: a command where only the newest counts (reliable, volatile, keep last 1)."""
LATCHED = 'latched'
"""QoS kind: mode and state (reliable, transient local, keep last 1)."""
EVENT = 'event'
"""QoS kind: rare events (reliable, transient local, keep last 10)."""
CLOCK = 'clock'
"""QoS kind: /clock (reliable, volatile, keep last 10)."""

QOS_KINDS = (SENSOR, COMMAND, LATEST, LATCHED, EVENT, CLOCK)


@dataclasses.dataclass(frozen=True)
class Topic:
    """One topic.

    Its name (relative unless global by convention), its type
    (``pkg/msg/Name``), the QoS kind its publishers offer and its one writer.
    """

    name: str
    type: str
    qos: str
    writer: str

    def __post_init__(self) -> None:
        if self.qos not in QOS_KINDS:
            raise ValueError(f'unknown QoS kind {self.qos!r}')


IMU_TOPIC = 'imu/data'                       # REP-145, frame imu_link
IMU_RPY_TOPIC = 'imu/rpy'                    # [rad]
IMU_TEMPERATURE_TOPIC = 'imu/temperature'    # [deg C]
WHEEL_COMMAND_TOPIC = 'wheels/command'
WHEEL_STATE_TOPIC = 'wheels/state'
STEERING_COMMAND_TOPIC = 'steering/command'
STEERING_STATE_TOPIC = 'steering/state'
CMD_VEL_TOPIC = 'cmd_vel'
MODE_TOPIC = 'mode'
MODE_SETPOINT_TOPIC = 'mode_manager/setpoint'
MODE_DETECTION_TOPIC = 'mode_manager/detection'
ATTITUDE_STATE_TOPIC = 'attitude/state'
DIAGNOSTICS_TOPIC = '/diagnostics'           # global by convention
SIM_ODOM_TOPIC = 'sim/odom'                  # ground truth
SIM_TOUCHDOWN_TOPIC = 'sim/touchdown'        # ground truth
SIM_MARKERS_TOPIC = 'sim/markers'            # ground truth drawn (frame odom)
ATTITUDE_MARKERS_TOPIC = 'attitude/markers'  # what the controller believes (frame odom)
CLOCK_TOPIC = '/clock'                       # remapped per robot: graph.REMAPPINGS

TOPICS: dict[str, Topic] = {t.name: t for t in (
    Topic(IMU_TOPIC, 'sensor_msgs/msg/Imu', SENSOR, 'um7_driver or sim'),
    Topic(IMU_RPY_TOPIC, 'geometry_msgs/msg/Vector3Stamped', SENSOR, 'um7_driver'),
    Topic(IMU_TEMPERATURE_TOPIC, 'sensor_msgs/msg/Temperature', SENSOR, 'um7_driver'),
    Topic(WHEEL_STATE_TOPIC, 'sensor_msgs/msg/JointState', SENSOR, 'odrive_driver x2 or sim'),
    Topic(STEERING_STATE_TOPIC, 'sensor_msgs/msg/JointState', SENSOR, 'servo_driver or sim'),
    Topic(WHEEL_COMMAND_TOPIC, 'agro_msgs/msg/WheelCommand', COMMAND, 'attitude_controller'),
    Topic(STEERING_COMMAND_TOPIC, 'agro_msgs/msg/SteeringCommand', COMMAND,
          'attitude_controller'),
    Topic(CMD_VEL_TOPIC, 'geometry_msgs/msg/Twist', LATEST, 'rc_bridge, any teleop'),
    Topic(MODE_TOPIC, 'agro_msgs/msg/Mode', LATCHED, 'mode_manager'),
    Topic(MODE_SETPOINT_TOPIC, 'agro_msgs/msg/ModeSetpoint', COMMAND, 'mode_manager'),
    Topic(MODE_DETECTION_TOPIC, 'agro_msgs/msg/ModeDetection', LATCHED, 'mode_manager'),
    Topic(ATTITUDE_STATE_TOPIC, 'agro_msgs/msg/AttitudeControllerState', COMMAND,
          'attitude_controller'),
    Topic(DIAGNOSTICS_TOPIC, 'diagnostic_msgs/msg/DiagnosticArray', COMMAND, 'drivers'),
    Topic(CLOCK_TOPIC, 'rosgraph_msgs/msg/Clock', CLOCK, 'sim'),
    Topic(SIM_ODOM_TOPIC, 'nav_msgs/msg/Odometry', SENSOR, 'sim'),
    Topic(SIM_TOUCHDOWN_TOPIC, 'agro_msgs/msg/Touchdown', EVENT, 'sim'),
    Topic(SIM_MARKERS_TOPIC, 'visualization_msgs/msg/MarkerArray', COMMAND, 'sim'),
    Topic(ATTITUDE_MARKERS_TOPIC, 'visualization_msgs/msg/MarkerArray', COMMAND,
          'attitude_controller'),
)}
"""Every topic by (relative) name."""

ACTUATOR_TOPICS = (WHEEL_COMMAND_TOPIC, STEERING_COMMAND_TOPIC)
"""The topics the actuators obey; their one writer is ``attitude_controller``."""

ARM_SERVICE = 'arm'                          # std_srvs/SetBool: true arms, false disarms
SIGNED_ARM_SERVICE = 'arm_signed'            # agro_msgs/SignedArm: signed with the robot key
IMU_ZERO_GYROS_SERVICE = 'imu/zero_gyros'    # std_srvs/Trigger
IMU_RESET_EKF_SERVICE = 'imu/reset_ekf'      # std_srvs/Trigger

SERVICES: dict[str, tuple[str, str]] = {
    ARM_SERVICE: ('std_srvs/srv/SetBool', 'mode_manager'),
    SIGNED_ARM_SERVICE: ('agro_msgs/srv/SignedArm', 'mode_manager'),
    IMU_ZERO_GYROS_SERVICE: ('std_srvs/srv/Trigger', 'um7_driver or sim'),
    IMU_RESET_EKF_SERVICE: ('std_srvs/srv/Trigger', 'um7_driver or sim'),
}
"""Every service: type and server."""

IMU_FRAME = 'imu_link'
BASE_FRAME = 'base_link'
ODOM_FRAME = 'odom'


def absolute(name: str, namespace: str = '/') -> str:
    """Return the fully qualified name of a topic or service under ``namespace``.

    What a bag records: ``absolute('imu/data') == '/imu/data'``, ``absolute('imu/data',
    '/agro2') == '/agro2/imu/data'``; a global name (``/clock``) is returned unchanged.
    """
    if name.startswith('/'):
        return name
    if not name:
        raise ValueError('empty topic name')
    ns = namespace.strip('/')
    return f'/{ns}/{name}' if ns else f'/{name}'
