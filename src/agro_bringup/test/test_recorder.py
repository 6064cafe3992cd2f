"""The recorder node in-process: what it records, with which QoS and which clock."""
import os
import time

from agro_bringup.bag import BagReader
from agro_bringup.metrics import SERIES_TOPICS
from agro_bringup.recorder_node import PARAMS, TOPIC_TABLE, Recorder
from agro_common.param_spec import ParamError
from agro_common.interfaces import COMMAND_QOS, LATCHED_QOS, SENSOR_QOS
from agro_msgs.msg import Mode, WheelCommand
from builtin_interfaces.msg import Time
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu
from std_msgs.msg import String


@pytest.fixture
def graph(ros_context):
    """(executor, probe node, make_recorder) in one private context."""
    ex = SingleThreadedExecutor(context=ros_context)
    nodes = []
    probe = Node('recorder_probe', context=ros_context)
    nodes.append(probe)
    ex.add_node(probe)

    def make_recorder(**params):
        rec = Recorder(context=ros_context, parameter_overrides=[
            Parameter(k, value=v) for k, v in params.items()])
        nodes.append(rec)
        ex.add_node(rec)
        return rec

    try:
        yield ex, probe, make_recorder
    finally:
        for node in nodes:
            node.destroy_node()
        ex.shutdown()


def _imu(i):
    m = Imu()
    m.header.stamp.sec = i
    m.header.frame_id = 'imu_link'
    m.linear_acceleration.z = float(i)
    return m


def test_records_default_topics_with_their_qos(tmp_path, graph, spin_until):
    ex, probe, make_recorder = graph
    # a latched /mode published before the recorder exists is still recorded
    mode_pub = probe.create_publisher(Mode, '/mode', LATCHED_QOS)
    mode = Mode(state=Mode.GROUND, armed=True, reason='startup')
    mode_pub.publish(mode)
    imu_pub = probe.create_publisher(Imu, '/imu/data', SENSOR_QOS)
    cmd_pub = probe.create_publisher(WheelCommand, '/wheels/command', COMMAND_QOS)
    rec = make_recorder(output=str(tmp_path / 'bag'), flush_period_s=0.1)
    assert spin_until(ex, lambda: imu_pub.get_subscription_count() > 0
                      and cmd_pub.get_subscription_count() > 0, 10.0)
    spin_until(ex, lambda: False, 0.3)  # let the reader side match the writers too
    sent_imu, sent_cmd = [], []
    for i in range(30):
        sent_imu.append(_imu(i))
        imu_pub.publish(sent_imu[-1])
        sent_cmd.append(WheelCommand(mode=WheelCommand.MODE_TORQUE,
                                     setpoint=[float(i), 0.0, -1.0, 2.0]))
        cmd_pub.publish(sent_cmd[-1])
        ex.spin_once(timeout_sec=0.005)
    spin_until(ex, lambda: rec.message_count >= 61, 10.0)
    rec.close()
    reader = BagReader(tmp_path / 'bag')
    assert reader.topics() == {'/mode': 'agro_msgs/msg/Mode',
                               '/imu/data': 'sensor_msgs/msg/Imu',
                               '/wheels/command': 'agro_msgs/msg/WheelCommand'}
    got = {}
    for topic, msg, _ in reader.decoded():
        got.setdefault(topic, []).append(msg)
    assert got['/mode'] == [mode]
    assert got['/wheels/command'] == sent_cmd  # reliable: all, in order
    # best effort: in order, and on localhost practically nothing lost
    imu = got['/imu/data']
    assert len(imu) >= 27 and all(m in sent_imu for m in imu)
    assert [m.header.stamp.sec for m in imu] == sorted(m.header.stamp.sec for m in imu)
    info = reader.topic_info()
    assert info['/mode'].offered_qos_profiles[0]['durability'] == 'transient_local'
    assert info['/imu/data'].offered_qos_profiles[0]['reliability'] == 'best_effort'
    assert info['/wheels/command'].offered_qos_profiles[0]['reliability'] == 'reliable'
    assert not reader.truncated


def test_extra_topic_is_typed_by_discovery(tmp_path, graph, spin_until):
    ex, probe, make_recorder = graph
    pub = probe.create_publisher(String, '/extra/chatter',
                                 QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    rec = make_recorder(output=str(tmp_path / 'bag'), topics=['/extra/chatter', '/imu/data'])
    assert spin_until(ex, lambda: pub.get_subscription_count() > 0, 10.0)
    spin_until(ex, lambda: False, 0.3)
    for i in range(5):
        pub.publish(String(data=f'hello {i}'))
    assert spin_until(ex, lambda: rec.message_count >= 5, 10.0)
    rec.close()
    reader = BagReader(tmp_path / 'bag')
    assert reader.topics() == {'/extra/chatter': 'std_msgs/msg/String'}
    assert [m.data for _, m, _ in reader.decoded()] == [f'hello {i}' for i in range(5)]
    qos = reader.topic_info()['/extra/chatter'].offered_qos_profiles
    assert qos and qos[0]['reliability'] == 'reliable'


def test_log_time_is_the_node_clock_under_sim_time(tmp_path, graph, spin_until):
    ex, probe, make_recorder = graph
    clock_pub = probe.create_publisher(Clock, '/clock', 10)
    imu_pub = probe.create_publisher(Imu, '/imu/data', SENSOR_QOS)
    rec = make_recorder(output=str(tmp_path / 'bag'), use_sim_time=True)
    sim_s = 1234

    def clock_seen():
        clock_pub.publish(Clock(clock=Time(sec=sim_s, nanosec=500_000_000)))
        return rec.get_clock().now().nanoseconds == sim_s * 10**9 + 500_000_000
    assert spin_until(ex, clock_seen, 10.0)
    assert spin_until(ex, lambda: imu_pub.get_subscription_count() > 0, 10.0)
    for i in range(3):
        imu_pub.publish(_imu(i))
    assert spin_until(ex, lambda: rec.message_count >= 3, 10.0)
    rec.close()
    times = [t for _, _, _, t in BagReader(tmp_path / 'bag').messages()]
    assert times == [sim_s * 10**9 + 500_000_000] * 3


def test_parameters_and_defaults(tmp_path, graph, monkeypatch):
    monkeypatch.chdir(tmp_path)
    _, _, make_recorder = graph
    rec = make_recorder()
    topics = list(rec.get_parameter('topics').value)
    # by default: everything agro report needs, each typed without waiting for discovery
    # the shared table's (relative) names, recorded fully qualified: /imu/data at the root
    recorded = {rec.resolve_topic_name(t) for t in topics}
    assert set(SERIES_TOPICS) <= recorded and recorded <= set(TOPIC_TABLE)
    assert '/clock' not in topics           # the log time already is sim time
    assert 0.0 < rec.get_parameter('flush_period_s').value <= 1.0
    assert rec.get_parameter('max_bag_duration_s').value == 10.0
    assert rec.get_parameter('output').value == ''
    output = os.path.basename(rec.bag_path)
    assert output.startswith('agro_') and rec.bag_path == str(tmp_path / output)
    for name in PARAMS:
        assert rec.describe_parameter(name).description
    rec.close()
    rec.close()  # idempotent
    assert (tmp_path / output / 'metadata.yaml').is_file()


@pytest.mark.parametrize('params, needle', [
    ({'topics': ['']}, 'topics[0]: an empty string'),
    ({'topics': []}, 'topics'),
    ({'flush_period_s': 0.0}, 'flush_period_s'),
    ({'flush_period_s': 1e9}, 'flush_period_s'),
    ({'max_bag_duration_s': -1.0}, 'max_bag_duration_s'),
    ({'flush_period': 0.5}, 'unknown parameter flush_period'),
])
def test_bad_parameters_are_refused_with_one_line(tmp_path, graph, params, needle):
    _, _, make_recorder = graph
    with pytest.raises(ParamError) as err:
        make_recorder(output=str(tmp_path / 'bag'), **params)
    assert needle in str(err.value) and '\n' not in str(err.value)
    assert not (tmp_path / 'bag').exists()    # refused before any file is made


def test_type_hash_and_namespaced_names(tmp_path, ros_context, spin_until):
    """Under __ns:=/agro2 the recorder records /agro2/imu/data (fully qualified).

    As rosbag2 does, with the RIHS01 type hash rclpy reports for the topic.
    """
    ex = SingleThreadedExecutor(context=ros_context)
    probe = Node('ns_probe', namespace='/agro2', context=ros_context)
    rec = Recorder(context=ros_context, namespace='/agro2', parameter_overrides=[
        Parameter('output', value=str(tmp_path / 'bag')),
        Parameter('topics', value=['imu/data', '/mode'])])
    try:
        for node in (probe, rec):
            ex.add_node(node)
        imu_pub = probe.create_publisher(Imu, 'imu/data', SENSOR_QOS)
        mode_pub = probe.create_publisher(Mode, '/mode', LATCHED_QOS)
        mode_pub.publish(Mode(state=Mode.GROUND))
        assert spin_until(ex, lambda: imu_pub.get_subscription_count() > 0, 10.0)
        spin_until(ex, lambda: False, 0.3)
        imu_pub.publish(_imu(1))
        assert spin_until(ex, lambda: rec.message_count >= 2, 10.0)
        expected = str(probe.get_publishers_info_by_topic('/agro2/imu/data')[0]
                       .topic_type_hash)
        rec.close()
    finally:
        probe.destroy_node()
        rec.destroy_node()
        ex.shutdown()
    info = BagReader(tmp_path / 'bag').topic_info()
    assert set(info) == {'/agro2/imu/data', '/mode'}
    assert expected.startswith('RIHS01_') and len(expected) == 7 + 64
    assert info['/agro2/imu/data'].type_description_hash == expected
    assert info['/agro2/imu/data'].type_description_hash != info['/mode'].type_description_hash


def _fd_of(path):
    """Return the descriptor this process has open on ``path``."""
    return next(int(n) for n in os.listdir('/proc/self/fd')
                if os.path.realpath(f'/proc/self/fd/{n}') == str(path))


def test_a_full_disk_is_logged_once_per_state_change(tmp_path, graph, spin_until, capfd):
    """The bag file's descriptor pointed at /dev/full: every write there fails with ENOSPC.

    One error line when the flushes start failing (with the count so far), one line when
    they work again; not one line per 0.02 s flush. Recording goes on afterwards.
    """
    ex, probe, make_recorder = graph
    imu_pub = probe.create_publisher(Imu, '/imu/data', SENSOR_QOS)
    rec = make_recorder(output=str(tmp_path / 'bag'), topics=['/imu/data'],
                        flush_period_s=0.02)
    assert spin_until(ex, lambda: imu_pub.get_subscription_count() > 0, 10.0)
    spin_until(ex, lambda: False, 0.3)

    def publish_while_spinning(seconds):
        for _ in range(int(seconds / 0.01)):
            imu_pub.publish(_imu(1))
            ex.spin_once(timeout_sec=0.01)

    publish_while_spinning(0.3)
    assert rec.message_count > 0
    fd = _fd_of(tmp_path / 'bag' / 'bag_0.mcap')
    saved, full = os.dup(fd), os.open('/dev/full', os.O_WRONLY)
    capfd.readouterr()
    try:
        os.dup2(full, fd)                        # the disk is full from now on
        # until several flushes have failed (an event, not a time: a loaded machine runs
        # fewer flush timers per second), at most 10 s
        deadline = time.monotonic() + 10.0
        while rec.write_failures < 3 and time.monotonic() < deadline:
            publish_while_spinning(0.1)
    finally:
        os.dup2(saved, fd)                       # space again
        os.close(saved)
        os.close(full)
    deadline = time.monotonic() + 10.0           # until a flush works again, at most 10 s
    while rec.bag_failing and time.monotonic() < deadline:
        publish_while_spinning(0.1)
    logged = capfd.readouterr().err.splitlines()
    failed = [line for line in logged if 'failed:' in line]
    assert len(failed) == 1, '\n'.join(logged)
    assert 'No space left on device' in failed[0] and '(1 failures so far)' in failed[0]
    assert rec.write_failures >= 3               # the flushes were tried, and counted
    (again,) = [line for line in logged if 'work again' in line]
    assert f'after {rec.write_failures} failed attempts' in again
    assert not rec.bag_failing
    before = rec.message_count
    publish_while_spinning(0.2)
    rec.close()
    assert BagReader(tmp_path / 'bag').message_count >= before
