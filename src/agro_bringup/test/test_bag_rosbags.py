"""Interoperability with another rosbag2 implementation (the `rosbags` package).

- bags written by `rosbags` (version 9, MCAP and sqlite3, as `ros2 bag record` on the
  robot writes them) are read by our reader;
- bags written by us are read by `rosbags` with every message intact.
"""
from agro_bringup import msgdefs
from agro_bringup.bag import BagReader, BagWriter
from agro_common.interfaces import COMMAND_QOS, LATCHED_QOS, SENSOR_QOS
from agro_msgs.msg import AttitudeControllerState, Mode, WheelCommand
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.interfaces import QosDurability, QosReliability
from rosbags.typesys import get_types_from_msg, get_typestore, Stores
from sensor_msgs.msg import Imu

AGRO_TYPES = ('agro_msgs/msg/WheelCommand', 'agro_msgs/msg/SteeringCommand',
              'agro_msgs/msg/Mode', 'agro_msgs/msg/AttitudeControllerState',
              'agro_msgs/msg/Touchdown')


@pytest.fixture(scope='module')
def typestore():
    store = get_typestore(Stores.ROS2_JAZZY)
    for name in AGRO_TYPES:
        store.register(get_types_from_msg(msgdefs.msg_text(name), name))
    return store


def _rosbags_imu(store, i):
    Imu_ = store.types['sensor_msgs/msg/Imu']
    Header = store.types['std_msgs/msg/Header']
    Time = store.types['builtin_interfaces/msg/Time']
    Quaternion = store.types['geometry_msgs/msg/Quaternion']
    Vector3 = store.types['geometry_msgs/msg/Vector3']
    return Imu_(
        header=Header(stamp=Time(sec=50 + i, nanosec=1234), frame_id='imu_link'),
        orientation=Quaternion(x=0.0, y=0.0, z=0.1 * i, w=1.0),
        orientation_covariance=np.zeros(9),
        angular_velocity=Vector3(x=0.5, y=-0.25 * i, z=0.0),
        angular_velocity_covariance=np.zeros(9),
        linear_acceleration=Vector3(x=0.0, y=0.0, z=9.8 + i),
        linear_acceleration_covariance=np.full(9, 0.01))


@pytest.mark.parametrize('storage', [StoragePlugin.MCAP, StoragePlugin.SQLITE3])
def test_reads_a_bag_written_by_rosbags(tmp_path, typestore, storage):
    path = tmp_path / 'robot_bag'
    mode_type = typestore.types['agro_msgs/msg/Mode']
    header = typestore.types['std_msgs/msg/Header']
    time_type = typestore.types['builtin_interfaces/msg/Time']
    with Writer(path, version=9, storage_plugin=storage) as writer:
        imu_conn = writer.add_connection('/imu/data', 'sensor_msgs/msg/Imu',
                                         typestore=typestore)
        mode_conn = writer.add_connection('/mode', 'agro_msgs/msg/Mode',
                                          typestore=typestore)
        for i in range(20):
            writer.write(imu_conn, 2_000_000_000 + i * 10_000_000,
                         typestore.serialize_cdr(_rosbags_imu(typestore, i),
                                                 'sensor_msgs/msg/Imu'))
        writer.write(mode_conn, 2_055_000_000, typestore.serialize_cdr(
            mode_type(header=header(stamp=time_type(sec=3, nanosec=0), frame_id=''),
                      state=1, armed=True, reason='free fall', session=1, counter=0,
                      mac=np.zeros(32, dtype=np.uint8)),
            'agro_msgs/msg/Mode'))
    reader = BagReader(path)
    assert reader.storage_identifier == ('mcap' if storage == StoragePlugin.MCAP
                                         else 'sqlite3')
    assert reader.topics() == {'/imu/data': 'sensor_msgs/msg/Imu',
                               '/mode': 'agro_msgs/msg/Mode'}
    decoded = list(reader.decoded())
    assert len(decoded) == 21
    times = [t for _, _, t in decoded]
    assert times == sorted(times)
    imus = [m for topic, m, _ in decoded if topic == '/imu/data']
    for i, msg in enumerate(imus):
        assert isinstance(msg, Imu)
        assert msg.header.stamp.sec == 50 + i and msg.header.frame_id == 'imu_link'
        assert msg.orientation.z == pytest.approx(0.1 * i)
        assert msg.angular_velocity.y == pytest.approx(-0.25 * i)
        assert msg.linear_acceleration.z == pytest.approx(9.8 + i)
        assert list(msg.linear_acceleration_covariance) == [0.01] * 9
    mode = next(m for topic, m, _ in decoded if topic == '/mode')
    assert (mode.state, mode.armed, mode.reason) == (Mode.FREEFALL, True, 'free fall')
    assert decoded[6][0] == '/mode'  # 2.055 s sorts between IMU samples 5 and 6
    # the .mcap/.db3 file alone (no metadata.yaml) reads the same
    single = next(p for p in path.iterdir() if p.suffix in ('.mcap', '.db3'))
    assert BagReader(single).message_count == 21


def test_rosbags_reads_our_bag_with_every_message_intact(tmp_path, typestore):
    path = tmp_path / 'ours'
    imus = []
    for i in range(25):
        m = Imu()
        m.header.stamp.sec, m.header.frame_id = 7 + i, 'imu_link'
        m.orientation.w, m.orientation.y = 1.0, -0.01 * i
        m.angular_velocity.x = 0.3 * i
        m.linear_acceleration.z = 9.81 - 0.2 * i
        m.orientation_covariance[8] = 0.5
        imus.append(m)
    commands = [WheelCommand(mode=WheelCommand.MODE_TORQUE,
                             setpoint=[0.1 * i, -0.1 * i, 1.0, -1.0]) for i in range(10)]
    states = [AttitudeControllerState(wheel_torque=[float(i), 0.0, -1.0, 2.5],
                                      saturated=bool(i % 2)) for i in range(10)]
    mode = Mode(state=Mode.LANDING, armed=True, reason='impact 8 g')
    with BagWriter(path) as bag:
        bag.add_topic('/imu/data', 'sensor_msgs/msg/Imu', [SENSOR_QOS])
        bag.add_topic('/wheels/command', 'agro_msgs/msg/WheelCommand', [COMMAND_QOS])
        bag.add_topic('/attitude/state', 'agro_msgs/msg/AttitudeControllerState',
                      [COMMAND_QOS])
        bag.add_topic('/mode', 'agro_msgs/msg/Mode', [LATCHED_QOS])
        for i, m in enumerate(imus):
            bag.write('/imu/data', serialize_message(m), 1000 + 10 * i)
        for i, (c, s) in enumerate(zip(commands, states)):
            bag.write('/wheels/command', serialize_message(c), 1001 + 10 * i)
            bag.write('/attitude/state', serialize_message(s), 1002 + 10 * i)
        bag.write('/mode', serialize_message(mode), 1500)

    with Reader(path) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert conns['/imu/data'].msgtype == 'sensor_msgs/msg/Imu'
        assert conns['/imu/data'].msgcount == 25
        imu_qos = conns['/imu/data'].ext.offered_qos_profiles[0]
        assert imu_qos.reliability == QosReliability.BEST_EFFORT
        mode_qos = conns['/mode'].ext.offered_qos_profiles[0]
        assert mode_qos.durability == QosDurability.TRANSIENT_LOCAL
        got = {}
        for conn, t_ns, raw in reader.messages():
            got.setdefault(conn.topic, []).append(
                (t_ns, typestore.deserialize_cdr(raw, conn.msgtype)))
    assert [t for t, _ in got['/imu/data']] == [1000 + 10 * i for i in range(25)]
    for (_, a), b in zip(got['/imu/data'], imus):
        assert (a.header.stamp.sec, a.header.frame_id) == (b.header.stamp.sec, 'imu_link')
        assert (a.orientation.w, a.orientation.y) == (b.orientation.w, b.orientation.y)
        assert a.angular_velocity.x == b.angular_velocity.x
        assert a.linear_acceleration.z == b.linear_acceleration.z
        assert list(a.orientation_covariance) == list(b.orientation_covariance)
    for (_, a), b in zip(got['/wheels/command'], commands):
        assert a.mode == b.mode and list(a.setpoint) == list(b.setpoint)
    for (_, a), b in zip(got['/attitude/state'], states):
        assert list(a.wheel_torque) == list(b.wheel_torque) and a.saturated == b.saturated
    (_, m), = got['/mode']
    assert (m.state, m.armed, m.reason) == (Mode.LANDING, True, 'impact 8 g')
