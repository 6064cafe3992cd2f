"""The recorder as its own process.

SIGKILL loses at most the last second, SIGINT and SIGTERM close the bag cleanly.
Publishers live in this test process (same domain).
"""
import os
import signal
import subprocess
import sys
import time

from agro_bringup.bag import BagReader, recover_bag
from agro_common.interfaces import COMMAND_QOS
from agro_msgs.msg import WheelCommand
from mcap.reader import make_reader
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rosbags.rosbag2 import Reader as RosbagsReader
import yaml

RATE_HZ = 100.0


def _start_recorder(bag_dir, *params):
    args = [a for p in params for a in ('-p', p)]
    return subprocess.Popen(
        [sys.executable, '-m', 'agro_bringup.recorder_node', '--ros-args',
         '-p', f'output:={bag_dir}', '-p', 'flush_period_s:=0.5', *args],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=dict(os.environ))


@pytest.fixture
def publisher(ros_context):
    node = Node('recorder_signal_probe', context=ros_context)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    pub = node.create_publisher(WheelCommand, '/wheels/command', COMMAND_QOS)
    try:
        yield ex, pub
    finally:
        node.destroy_node()
        ex.shutdown()


def _publish_numbered(ex, pub, proc, duration_s):
    """Wait for the recorder's subscription, then publish numbered commands.

    They go at RATE_HZ for duration_s. Returns [(number, monotonic publish time)].
    """
    deadline = time.monotonic() + 20.0
    while pub.get_subscription_count() == 0:
        assert proc.poll() is None, proc.communicate()[0].decode()
        assert time.monotonic() < deadline, 'the recorder never subscribed'
        ex.spin_once(timeout_sec=0.02)
    # matching is seen on the writer side first; give the reader side time to match too
    # (data from a writer the reader has not matched yet is dropped by DDS)
    settle = time.monotonic() + 0.5
    while time.monotonic() < settle:
        ex.spin_once(timeout_sec=0.02)
    sent = []
    t0 = time.monotonic()
    i = 0
    while time.monotonic() - t0 < duration_s:
        target = t0 + i / RATE_HZ
        while time.monotonic() < target:
            ex.spin_once(timeout_sec=max(0.0, min(0.005, target - time.monotonic())))
        pub.publish(WheelCommand(mode=WheelCommand.MODE_TORQUE,
                                 setpoint=[float(i), 0.0, 0.0, 0.0]))
        sent.append((i, time.monotonic()))
        i += 1
    return sent


def _recovered_numbers(bag_dir):
    reader = BagReader(bag_dir)
    return reader, [int(m.setpoint[0]) for _, m, _ in reader.decoded(['/wheels/command'])]


def test_sigkill_loses_at_most_the_last_second(tmp_path, publisher):
    ex, pub = publisher
    bag_dir = tmp_path / 'killed'
    proc = _start_recorder(bag_dir, 'max_bag_duration_s:=1.0')
    try:
        sent = _publish_numbered(ex, pub, proc, 3.0)
        t_kill = time.monotonic()
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
    assert proc.returncode == -signal.SIGKILL
    reader, numbers = _recovered_numbers(bag_dir)
    assert reader.truncated  # no summary: it really was killed
    must_have = {i for i, t in sent if t < t_kill - 1.0}
    assert len(must_have) >= 150
    missing = sorted(must_have - set(numbers))
    assert not missing, f'{len(missing)} messages older than 1 s lost: {missing[:10]}'
    assert numbers == sorted(numbers) and len(set(numbers)) == len(numbers)
    # metadata.yaml was rewritten at the last flush and still parses
    info = yaml.safe_load((bag_dir / 'metadata.yaml').read_text())
    assert info['rosbag2_bagfile_information']['message_count'] >= len(must_have)
    # split every second: every file but the last is complete for any MCAP tool
    files = info['rosbag2_bagfile_information']['relative_file_paths']
    assert len(files) >= 3
    for name in files[:-1]:
        with open(bag_dir / name, 'rb') as f:
            assert make_reader(f).get_summary().statistics.message_count > 0
    with open(bag_dir / files[-1], 'rb') as f:
        with pytest.raises(Exception):
            make_reader(f).get_summary()
    lines = recover_bag(bag_dir)
    assert lines[-2].startswith(f'{files[-1]}: rewritten complete')
    with RosbagsReader(bag_dir) as r:     # another rosbag2 implementation reads it all
        recovered = [int(deserialize_message(raw, WheelCommand).setpoint[0])
                     for _, _, raw in r.messages()]
    assert recovered == numbers
    assert not BagReader(bag_dir).truncated


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_sigint_and_sigterm_close_the_bag_cleanly(tmp_path, publisher, sig):
    ex, pub = publisher
    bag_dir = tmp_path / f'stopped_{sig.name}'
    proc = _start_recorder(bag_dir)
    try:
        sent = _publish_numbered(ex, pub, proc, 1.0)
        # let the last messages arrive before stopping
        t_end = time.monotonic() + 0.3
        while time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.02)
        proc.send_signal(sig)
        out, _ = proc.communicate(timeout=15)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
    assert proc.returncode == 0, out.decode()
    assert b'Traceback' not in out
    reader, numbers = _recovered_numbers(bag_dir)
    assert not reader.truncated
    assert numbers == [i for i, _ in sent]  # reliable and closed cleanly: everything
    with open(bag_dir / f'{bag_dir.name}_0.mcap', 'rb') as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics.message_count == len(sent)
    info = yaml.safe_load((bag_dir / 'metadata.yaml').read_text())
    assert info['rosbag2_bagfile_information']['message_count'] == len(sent)


def test_rclpy_default_context_is_untouched():
    """These tests use private contexts only."""
    assert not rclpy.ok()
