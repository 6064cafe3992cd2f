"""Exactly one writer of each actuator topic, in every graph of the graph table.

Every graph is started in-process (drivers with their ports absent, the recorder
into a temporary directory) and the ROS graph is asked who publishes wheels/command
and steering/command.
"""
import os

import pytest

from agro_bringup.graph import GRAPHS, GraphRunner
from agro_common import topic_names


def _overrides(graph, tmp_path):
    out = {}
    names = {s.name for s in GRAPHS[graph]}
    if 'recorder' in names:
        out['recorder'] = {'output': os.path.join(str(tmp_path), 'bag')}
    return out


@pytest.mark.parametrize('graph', sorted(GRAPHS))
def test_each_actuator_topic_has_exactly_one_publisher(graph, tmp_path, robot_key):
    names = [s.name for s in GRAPHS[graph]]
    with GraphRunner(names, use_sim_time=graph == 'sim',
                     overrides=_overrides(graph, tmp_path)) as runner:
        probe = runner.create_node('one_writer_probe')

        def writers(topic):
            return sorted(f'{i.node_namespace.rstrip("/")}/{i.node_name}' for i in
                          probe.get_publishers_info_by_topic(topic_names.absolute(topic)))

        def seen():
            return all(writers(t) for t in topic_names.ACTUATOR_TOPICS)
        runner.spin_until(seen, timeout_s=10.0)
        runner.spin_for(0.3)   # any second writer would be discovered by now too
        for topic in topic_names.ACTUATOR_TOPICS:
            assert writers(topic) == ['/attitude_controller'], (graph, topic)
        assert topic_names.TOPICS[topic_names.WHEEL_COMMAND_TOPIC].writer == \
            'attitude_controller'


def test_topic_table_names_are_relative_but_clock_and_diagnostics():
    for name in topic_names.TOPICS:
        assert name.startswith('/') == (name in ('/clock', '/diagnostics')), name
    for name in topic_names.SERVICES:
        assert not name.startswith('/')
    assert topic_names.absolute('imu/data') == '/imu/data'
    assert topic_names.absolute('imu/data', '/agro2/') == '/agro2/imu/data'
    assert topic_names.absolute('/clock', '/agro2') == '/clock'
