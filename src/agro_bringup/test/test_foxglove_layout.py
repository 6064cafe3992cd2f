"""The Foxglove layout in the repository opens on what the graph really publishes.

Every topic it names is one of ours and every message path resolves on that topic's
type.
"""
import json
import pathlib
import re

import importlib

import pytest

LAYOUT = pathlib.Path(__file__).resolve().parents[1] / 'foxglove' / 'agro_layout.json'

TOPIC_TYPES = {
    '/sim/markers': 'visualization_msgs/msg/MarkerArray',
    '/attitude/markers': 'visualization_msgs/msg/MarkerArray',
    '/attitude/state': 'agro_msgs/msg/AttitudeControllerState',
    '/imu/rpy': 'geometry_msgs/msg/Vector3Stamped',
    '/imu/data': 'sensor_msgs/msg/Imu',
    '/mode': 'agro_msgs/msg/Mode',
}


def _paths(layout):
    for panel_id, cfg in layout['configById'].items():
        for p in cfg.get('paths', []):
            yield panel_id, p['value']


def test_layout_is_whole():
    layout = json.loads(LAYOUT.read_text())
    ids = set(layout['configById'])

    def leaves(node):
        if isinstance(node, str):
            return [node]
        return leaves(node['first']) + leaves(node['second'])
    assert sorted(leaves(layout['layout'])) == sorted(ids)
    assert set(layout['configById']['3D!agro3d']['topics']) <= set(TOPIC_TYPES)


@pytest.mark.parametrize('panel,path', list(_paths(json.loads(LAYOUT.read_text()))))
def test_every_plotted_path_resolves(panel, path):
    topic, _, fields = path.partition('.')
    assert topic in TOPIC_TYPES, f'{panel}: {topic} is not a topic of ours'
    pkg, _, name = TOPIC_TYPES[topic].split('/')
    value = getattr(importlib.import_module(f'{pkg}.msg'), name)()
    for part in fields.split('.'):
        m = re.fullmatch(r'(\w+)(?:\[(\d+)\])?', part)
        assert m, f'{panel}: cannot read {path}'
        value = getattr(value, m.group(1))
        if m.group(2) is not None:
            value = value[int(m.group(2))]
    assert isinstance(value, (int, float)), f'{panel}: {path} is not a number'


def test_layout_topics_are_the_topic_tables():
    """Check the layout against the shared topic table.

    The 3D panel's marker topics are the ones the sim and the controller publish (the
    shared topic table), with the types the layout expects.
    """
    from agro_common import topic_names as tn
    layout = json.loads(LAYOUT.read_text())
    for topic in layout['configById']['3D!agro3d']['topics']:
        assert topic.lstrip('/') in tn.TOPICS, topic
        assert tn.TOPICS[topic.lstrip('/')].type == TOPIC_TYPES[topic], topic
    assert {tn.absolute(tn.SIM_MARKERS_TOPIC), tn.absolute(tn.ATTITUDE_MARKERS_TOPIC)} <= \
        set(layout['configById']['3D!agro3d']['topics'])
