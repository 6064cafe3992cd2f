"""Bag writing and reading: byte-exact round trips, metadata v9, crash recovery, errors."""
import os
import shutil

from agro_bringup import msgdefs
from agro_bringup.bag import BagError, BagReader, BagWriter, DURATION_INFINITE, qos_to_dict
from agro_common.interfaces import COMMAND_QOS, LATCHED_QOS, SENSOR_QOS
from agro_msgs.msg import (AttitudeControllerState, Mode, SteeringCommand, Touchdown,
                           WheelCommand)
from mcap.reader import make_reader
from mcap.writer import Writer as McapWriter
from mcap_ros2.decoder import DecoderFactory
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Imu, JointState
import yaml

QOS_KEYS = {'history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
            'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions'}


def _imu(i):
    m = Imu()
    m.header.stamp.sec, m.header.stamp.nanosec = 10 + i // 100, (i % 100) * 10_000_000
    m.header.frame_id = 'imu_link'
    m.orientation.w = 1.0
    m.orientation.x = 0.001 * i
    m.angular_velocity.z = -0.5 * i
    m.linear_acceleration.z = 9.80665 + i
    m.orientation_covariance[0] = -1.0
    return m


def _imu_index(cdr):
    """I of a serialized _imu(i)."""
    return round(deserialize_message(cdr, Imu).orientation.x * 1000)


def _agro_samples():
    return {
        '/wheels/command': WheelCommand(mode=WheelCommand.MODE_TORQUE,
                                        setpoint=[0.5, -1.25, 2.0, 12.0]),
        '/steering/command': SteeringCommand(angle=[0.785, -0.785, 0.1, -0.2]),
        '/mode': Mode(state=Mode.FREEFALL, armed=True, reason='|a| < 0.3 g for 3 samples'),
        '/attitude/state': AttitudeControllerState(
            wheel_torque=[1.0, 2.0, 3.0, 4.0], wheel_torque_unsaturated=[1.0, 2.0, 3.0, 5.0],
            steering_angle=[0.1, 0.2, 0.3, 0.4], saturated=True),
        '/sim/touchdown': Touchdown(release_time=1.5, touchdown_time=2.0, first_wheel=3,
                                    first_wheel_name='rear_right',
                                    contact_time=[2.01, 2.02, 2.03, 2.0],
                                    contact_spread=0.03, peak_accel_g=11.0),
        '/wheels/state': JointState(name=['front_right', 'front_left'],
                                    position=[1.0, 2.0], velocity=[3.0, -4.0]),
    }


def _write_sample_bag(path, imu_count=50, close=True):
    """Write a bag with IMU samples and one of each AGRO type; return (writer, written)."""
    written = []
    bag = BagWriter(path)
    bag.add_topic('/imu/data', 'sensor_msgs/msg/Imu', [SENSOR_QOS])
    for topic, msg in _agro_samples().items():
        qos = LATCHED_QOS if topic == '/mode' else COMMAND_QOS
        bag.add_topic(topic, msgdefs.type_name_of(msg), [qos])
    for i in range(imu_count):
        data = serialize_message(_imu(i))
        bag.write('/imu/data', data, 1_000_000_000 + i * 5_000_000)
        written.append(('/imu/data', data, 1_000_000_000 + i * 5_000_000))
    for k, (topic, msg) in enumerate(_agro_samples().items()):
        data = serialize_message(msg)
        t_ns = 1_000_000_000 + k * 7_000_000 + 1  # interleaved with the IMU
        bag.write(topic, data, t_ns)
        written.append((topic, data, t_ns))
    if close:
        bag.close()
    written.sort(key=lambda w: w[2])
    return bag, written


def test_round_trip_is_byte_exact_and_time_ordered(tmp_path):
    _, written = _write_sample_bag(tmp_path / 'bag')
    reader = BagReader(tmp_path / 'bag')
    got = [(topic, data, t) for topic, _, data, t in reader.messages()]
    assert got == written
    assert reader.topics()['/imu/data'] == 'sensor_msgs/msg/Imu'
    assert reader.topics()['/attitude/state'] == 'agro_msgs/msg/AttitudeControllerState'
    assert reader.message_count == len(written)
    assert not reader.truncated


def test_decoded_messages_equal_the_originals(tmp_path):
    _write_sample_bag(tmp_path / 'bag', imu_count=3)
    samples = _agro_samples()
    imu_i = 0
    for topic, msg, _ in BagReader(tmp_path / 'bag').decoded():
        if topic == '/imu/data':
            assert msg == _imu(imu_i)
            imu_i += 1
        else:
            assert msg == samples[topic]
    assert imu_i == 3


def test_topic_filter(tmp_path):
    _write_sample_bag(tmp_path / 'bag', imu_count=5)
    topics = {t for t, _, _, _ in BagReader(tmp_path / 'bag').messages(['/mode', '/x'])}
    assert topics == {'/mode'}


def test_metadata_yaml_is_version_9_with_qos_lists(tmp_path):
    _, written = _write_sample_bag(tmp_path / 'run7')
    doc = yaml.safe_load((tmp_path / 'run7' / 'metadata.yaml').read_text())
    info = doc['rosbag2_bagfile_information']
    assert info['version'] == 9
    assert info['storage_identifier'] == 'mcap'
    assert info['relative_file_paths'] == ['run7_0.mcap']
    assert (tmp_path / 'run7' / 'run7_0.mcap').is_file()
    assert info['message_count'] == len(written)
    assert info['starting_time']['nanoseconds_since_epoch'] == written[0][2]
    assert info['duration']['nanoseconds'] == written[-1][2] - written[0][2]
    assert info['files'][0]['path'] == 'run7_0.mcap'
    assert info['files'][0]['message_count'] == len(written)
    for key in ('compression_format', 'compression_mode', 'custom_data', 'ros_distro'):
        assert key in info
    by_name = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert by_name['/imu/data']['message_count'] == 50
    imu_meta = by_name['/imu/data']['topic_metadata']
    assert imu_meta['type'] == 'sensor_msgs/msg/Imu'
    assert imu_meta['serialization_format'] == 'cdr'
    assert 'type_description_hash' in imu_meta
    profiles = imu_meta['offered_qos_profiles']
    assert isinstance(profiles, list) and len(profiles) == 1
    assert set(profiles[0]) == QOS_KEYS
    assert profiles[0]['reliability'] == 'best_effort'
    assert profiles[0]['history'] == 'keep_last' and profiles[0]['depth'] == 5
    assert profiles[0]['deadline'] == DURATION_INFINITE
    mode = by_name['/mode']['topic_metadata']['offered_qos_profiles'][0]
    assert mode['durability'] == 'transient_local' and mode['reliability'] == 'reliable'


def test_mcap_follows_the_ros2_profile_and_decodes_with_mcap_ros2(tmp_path):
    """What Foxglove and rosbag2's MCAP plugin rely on."""
    _write_sample_bag(tmp_path / 'bag', imu_count=4)
    with open(tmp_path / 'bag' / 'bag_0.mcap', 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        summary = reader.get_summary()
        assert header.profile == 'ros2'
        assert summary is not None and summary.statistics.message_count == 4 + 6
        for channel in summary.channels.values():
            schema = summary.schemas[channel.schema_id]
            assert channel.message_encoding == 'cdr'
            assert schema.encoding == 'ros2msg'
            assert schema.name.count('/msg/') == 1
            profiles = yaml.safe_load(channel.metadata['offered_qos_profiles'])
            assert isinstance(profiles, list) and set(profiles[0]) == QOS_KEYS
        assert 'rosbag2' in [m.name for m in reader.iter_metadata()]
        decoded = {c.topic: m for _, c, _, m in reader.iter_decoded_messages()}
    assert decoded['/imu/data'].linear_acceleration.z == pytest.approx(9.80665 + 3)
    assert decoded['/sim/touchdown'].first_wheel_name == 'rear_right'
    assert list(decoded['/wheels/command'].setpoint) == [0.5, -1.25, 2.0, 12.0]


def test_schema_text_lists_each_dependency_once():
    text = msgdefs.schema_text('sensor_msgs/msg/Imu')
    assert text.startswith('std_msgs/Header header\n')
    sections = text.split('=' * 80 + '\n')
    names = [s.splitlines()[0] for s in sections[1:]]
    assert names == ['MSG: std_msgs/Header', 'MSG: builtin_interfaces/Time',
                     'MSG: geometry_msgs/Quaternion', 'MSG: geometry_msgs/Vector3']
    touchdown = msgdefs.schema_text('agro_msgs/Touchdown')
    assert touchdown.count('MSG: geometry_msgs/Vector3\n') == 1
    with pytest.raises(msgdefs.MessageDefinitionError):
        msgdefs.schema_text('no_such_msgs/msg/Thing')
    assert msgdefs.message_class('agro_msgs/msg/Mode') is Mode


def test_reads_single_mcap_file_and_directory_without_metadata(tmp_path):
    _, written = _write_sample_bag(tmp_path / 'bag', imu_count=5)
    direct = [(t, d, ns) for t, _, d, ns in BagReader(tmp_path / 'bag' / 'bag_0.mcap')
              .messages()]
    assert direct == written
    os.remove(tmp_path / 'bag' / 'metadata.yaml')
    no_meta = [(t, d, ns) for t, _, d, ns in BagReader(tmp_path / 'bag').messages()]
    assert no_meta == written


def test_split_files_are_merged_in_time_order_and_ties_keep_file_order(tmp_path):
    """A bag split in two files (ros2 bag record --max-bag-size): read as one stream."""
    def write(name, times):
        with BagWriter(tmp_path / name) as bag:
            bag.add_topic('/imu/data', 'sensor_msgs/msg/Imu', [SENSOR_QOS])
            for i, t_ns in times:
                bag.write('/imu/data', serialize_message(_imu(i)), t_ns)
    write('bag', [(i, 10 * i) for i in range(0, 50, 2)])           # even samples, file 0
    write('second', [(i, 10 * i) for i in range(1, 50, 2)] + [(100, 480)])  # odd, file 1
    os.rename(tmp_path / 'second' / 'second_0.mcap', tmp_path / 'bag' / 'bag_1.mcap')
    os.remove(tmp_path / 'bag' / 'metadata.yaml')
    reader = BagReader(tmp_path / 'bag')
    assert len(reader.files) == 2
    got = [(_imu_index(d), t) for _, _, d, t in reader.messages()]
    assert [t for _, t in got] == sorted(t for _, t in got)
    assert [i for i, _ in got if i < 100] == list(range(50))
    at_480 = [i for i, t in got if t == 480]
    assert at_480 == [48, 100]                   # equal times: the earlier file first


def test_flushed_messages_survive_a_crash(tmp_path):
    """The file as left by a SIGKILL right after flush(): no summary, all flushed data."""
    bag, written = _write_sample_bag(tmp_path / 'live', imu_count=30, close=False)
    bag.flush()
    unflushed = serialize_message(_imu(999))
    bag.write('/imu/data', unflushed, 9_000_000_000)  # in memory only
    crashed = tmp_path / 'crashed'
    shutil.copytree(tmp_path / 'live', crashed)
    bag.close()
    os.rename(crashed / 'live_0.mcap', crashed / 'crashed_0.mcap')
    meta = (crashed / 'metadata.yaml').read_text().replace('live_0.mcap', 'crashed_0.mcap')
    (crashed / 'metadata.yaml').write_text(meta)
    reader = BagReader(crashed)
    assert reader.truncated
    got = [(t, d, ns) for t, _, d, ns in reader.messages()]
    assert got == written
    info = yaml.safe_load(meta)['rosbag2_bagfile_information']
    assert info['message_count'] == len(written)  # metadata.yaml was current at flush


def test_truncated_anywhere_reads_a_prefix_without_error(tmp_path):
    """Chunks flushed one by one, then the file cut at many points."""
    bag = BagWriter(tmp_path / 'bag')
    bag.add_topic('/imu/data', 'sensor_msgs/msg/Imu')
    all_msgs = []
    for i in range(40):
        data = serialize_message(_imu(i))
        bag.write('/imu/data', data, i)
        all_msgs.append(data)
        if i % 4 == 3:
            bag.flush()
    bag.close()
    raw = (tmp_path / 'bag' / 'bag_0.mcap').read_bytes()
    cut_dir = tmp_path / 'cut'
    cut_dir.mkdir()
    previous = 0
    for cut in range(9, len(raw), max(len(raw) // 60, 1)):
        path = cut_dir / 'cut.mcap'
        path.write_bytes(raw[:cut])
        got = [d for _, _, d, _ in BagReader(path).messages()]
        assert got == all_msgs[:len(got)]
        assert len(got) >= previous
        previous = len(got)
    assert previous >= 36
    garbage = cut_dir / 'garbage.mcap'
    garbage.write_bytes(raw[:len(raw) // 2] + b'\xff' * 100)
    got = [d for _, _, d, _ in BagReader(garbage).messages()]
    assert got == all_msgs[:len(got)]


def test_writer_refuses_a_non_empty_directory(tmp_path):
    (tmp_path / 'full').mkdir()
    (tmp_path / 'full' / 'x').write_text('x')
    with pytest.raises(BagError, match='not empty'):
        BagWriter(tmp_path / 'full')
    bag = BagWriter(tmp_path / 'ok')
    with pytest.raises(BagError, match='not added'):
        bag.write('/nope', b'', 0)
    with pytest.raises(BagError):
        bag.add_topic('/x', 'no_such_msgs/msg/Thing')
    bag.close()
    with pytest.raises(BagError, match='closed'):
        bag.add_topic('/y', 'std_msgs/msg/String')


@pytest.mark.parametrize('case', ['missing', 'empty_dir', 'text_file', 'bad_mcap',
                                  'bad_db3', 'bad_yaml', 'storage'])
def test_unreadable_bags_raise_one_line_bag_error(tmp_path, case):
    path = tmp_path / 'b'
    if case == 'empty_dir':
        path.mkdir()
    elif case == 'text_file':
        path.write_text('hello')
    elif case == 'bad_mcap':
        path = tmp_path / 'b.mcap'
        path.write_bytes(b'not an mcap at all')
    elif case == 'bad_db3':
        path = tmp_path / 'b.db3'
        path.write_bytes(b'not sqlite' * 100)
    elif case == 'bad_yaml':
        path.mkdir()
        (path / 'metadata.yaml').write_text('{[')
    elif case == 'storage':
        path.mkdir()
        (path / 'metadata.yaml').write_text(yaml.safe_dump({'rosbag2_bagfile_information': {
            'version': 9, 'storage_identifier': 'hdf5', 'relative_file_paths': ['b_0.h5']}}))
    with pytest.raises(BagError) as err:
        BagReader(path)
    assert '\n' not in str(err.value) and str(err.value)


def test_unknown_type_is_a_bag_error_on_decode(tmp_path):
    path = tmp_path / 'foreign.mcap'
    with open(path, 'wb') as f:
        w = McapWriter(f)
        w.start(profile='ros2')
        sid = w.register_schema('exotic_msgs/msg/Thing', 'ros2msg', b'int32 a\n')
        cid = w.register_channel('/thing', 'cdr', sid, {'offered_qos_profiles': ''})
        w.add_message(cid, log_time=5, data=b'\x00\x01\x00\x00\x07\x00\x00\x00',
                      publish_time=5)
        w.finish()
    reader = BagReader(path)
    assert reader.topics() == {'/thing': 'exotic_msgs/msg/Thing'}
    assert [m[2] for m in reader.messages()] == [b'\x00\x01\x00\x00\x07\x00\x00\x00']
    with pytest.raises(BagError, match='exotic_msgs'):
        list(reader.decoded())


def test_qos_dict_is_the_v9_form():
    d = qos_to_dict(LATCHED_QOS)
    assert set(d) == QOS_KEYS
    assert (d['history'], d['depth'], d['reliability'], d['durability']) == (
        'keep_last', 1, 'reliable', 'transient_local')
    assert d['lifespan'] == DURATION_INFINITE
    sensor = qos_to_dict(SENSOR_QOS)
    assert (sensor['reliability'], sensor['durability']) == ('best_effort', 'volatile')
