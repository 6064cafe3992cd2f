"""The launch files start the graph the in-process runner builds, from installed files.

``launch``/``launch_ros`` are not installable here, so minimal stand-ins that record their
constructor arguments are put in ``sys.modules`` (test/conftest.py ``describe``); the
installed launch files are then loaded and their ``generate_launch_description()`` called.
What they describe must be what ``agro_bringup.graph`` says and what ``GraphRunner`` builds,
and every file they name must be where ``ros2 launch``/``ros2 run`` will look for it. What
rcl makes of the arguments is tested with real node processes in test_rcl_params.py.
"""
from __future__ import annotations

import os
from typing import Any

import pytest
import yaml
from ament_index_python.packages import get_package_prefix, get_package_share_directory

from agro_bringup import graph
from agro_bringup.param_files import read_sections, section_matches
from agro_sim.scenarios import scenario_names

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHARE = get_package_share_directory('agro_bringup')
CONFIG = os.path.join(SHARE, 'config')


def node_actions(ld):
    return [e for e in ld.entities if type(e).__name__ == 'LaunchNode']


def entry_of(node) -> dict[str, Any]:
    """Return a launched node as graph.launch_entries describes one."""
    kw = node.kwargs
    files = [p for p in kw['parameters'] if isinstance(p, str)]
    dicts = [p for p in kw['parameters'] if isinstance(p, dict)]
    sim_time = [d['use_sim_time'] for d in dicts if 'use_sim_time' in d]
    assert len(sim_time) == 1, kw['parameters']
    fixed = {k: v for d in dicts for k, v in d.items()
             if k != 'use_sim_time' and type(v).__name__ != 'LaunchConfiguration'}
    return {'package': kw['package'], 'executable': kw['executable'], 'name': kw['name'],
            'config': [os.path.basename(p) for p in files], 'use_sim_time': sim_time[0],
            'parameters': fixed,
            'remappings': [tuple(r) for r in kw.get('remappings') or []],
            'env': dict(kw.get('additional_env') or {})}


LAUNCH_FILES = {'sim': 'sim.launch.py', 'robot': 'robot.launch.py'}
LAUNCH_ARGUMENT_KEYS = {a.parameter for args in graph.LAUNCH_ARGUMENTS.values()
                        for a in args if a.parameter}   # set by launch arguments instead


@pytest.mark.parametrize('graph_name', sorted(LAUNCH_FILES))
def test_launch_file_starts_the_graph_table(describe, graph_name):
    ld = describe(LAUNCH_FILES[graph_name])
    entries = [entry_of(n) for n in node_actions(ld)]
    assert entries == graph.launch_entries(graph_name)
    # and that table is the whole graph, each node once
    assert [e['name'] for e in entries] == [s.name for s in graph.GRAPHS[graph_name]]
    assert len({e['name'] for e in entries}) == len(entries)


# every node of a graph started as a process, one after another: 48 s at load 15 here
@pytest.mark.timeout(400)
@pytest.mark.parametrize('graph_name', sorted(LAUNCH_FILES))
def test_every_node_process_refuses_a_wrong_length_array(describe, graph_name):
    """Every launched node gets ROS_PYTHON_CHECK_FIELDS=1, so a bad array assignment fails.

    Rclpy sends a float64[4] given 5 values as its first 4 (no subscriber can tell) unless
    ROS_PYTHON_CHECK_FIELDS=1 was in the environment when the message module was imported:
    every launched node gets it, ``agro`` exports it (``agro env`` too), and with it the
    publisher's own assignment fails.
    """
    import subprocess
    import sys
    for node in node_actions(describe(LAUNCH_FILES[graph_name])):
        assert node.kwargs.get('additional_env', {}).get('ROS_PYTHON_CHECK_FIELDS') == '1', \
            node.kwargs['name']
    printed = subprocess.run(['bash', os.path.join(REPO, 'agro'), 'env'], check=True,
                             capture_output=True, text=True).stdout
    assert 'ROS_PYTHON_CHECK_FIELDS=1' in printed.split()
    probe = ('from agro_msgs.msg import WheelCommand\n'
             'm = WheelCommand()\n'
             'try:\n    m.setpoint = [1.0] * 5\nexcept AssertionError:\n    print("refused")\n'
             'else:\n    print(len(m.setpoint))\n')
    for env, want in ((graph.NODE_ENV, 'refused'), ({'ROS_PYTHON_CHECK_FIELDS': ''}, '5')):
        out = subprocess.run([sys.executable, '-c', probe], check=True, capture_output=True,
                             text=True, env={**os.environ, **env}).stdout.strip()
        assert out == want


def test_sim_launch_matches_the_in_process_runner(describe):
    entries = [entry_of(n) for n in node_actions(describe('sim.launch.py'))]
    runner = graph.GraphRunner(['sim', 'mode_manager', 'attitude_controller'],
                               use_sim_time=True)
    try:
        assert entries == graph.runner_entries(runner)
        checked = 0
        for node in node_actions(describe('sim.launch.py')):
            name = node.kwargs['name']
            built = runner.nodes[name]
            for params in node.kwargs['parameters']:
                if isinstance(params, dict):
                    # the launch arguments land on parameters those nodes really declare
                    for key in params:
                        assert built.has_parameter(key), (name, key)
                    continue
                # every value of each file the launch passes is in effect in the runner's
                # node: the runner really loaded the same files
                for section, flat in read_sections(params):
                    if not section_matches(section, '/' + name):
                        continue
                    for key, value in flat.items():
                        if key in LAUNCH_ARGUMENT_KEYS:
                            continue
                        got = built.get_parameter(key).value
                        assert list(got) == value if isinstance(value, list) else \
                            got == value, (name, key, got, value)
                        checked += 1
        assert checked > 50        # robot.yaml alone is 20 values per node
    finally:
        runner.close()


@pytest.mark.parametrize('graph_name', sorted(LAUNCH_FILES))
def test_launch_arguments_are_the_table_with_usable_defaults(describe, graph_name):
    ld = describe(LAUNCH_FILES[graph_name])
    declared = describe.arguments(ld)
    table = {a.name: a for a in graph.LAUNCH_ARGUMENTS[graph_name]}
    assert set(declared) == set(table)
    used = {v.name for n in node_actions(ld) for p in n.kwargs['parameters']
            if isinstance(p, dict) for v in p.values() if type(v).__name__ ==
            'LaunchConfiguration'}
    used |= {n.kwargs['namespace'].name for n in node_actions(ld)}
    assert used == set(declared), 'a LaunchConfiguration without its DeclareLaunchArgument'
    for name, arg in table.items():
        assert declared[name]['default_value'] == arg.default
        if arg.node:   # the parameter it sets is really declared by that node
            assert arg.node in [s.name for s in graph.GRAPHS[graph_name]], arg
    if graph_name == 'sim':
        assert declared['scenario']['default_value'] in scenario_names()
        assert yaml.safe_load(declared['armed']['default_value']) is True
        for name in scenario_names():   # the help text lists every scenario a user can pick
            assert name in declared['scenario']['description']


@pytest.mark.parametrize('graph_name', sorted(LAUNCH_FILES))
def test_launch_parameter_files_are_installed(describe, graph_name):
    for node in node_actions(describe(LAUNCH_FILES[graph_name])):
        for p in node.kwargs['parameters']:
            if isinstance(p, str):
                assert os.path.dirname(p) == CONFIG, p
                assert os.path.isfile(p), f'{node.kwargs["name"]}: {p} is not installed'
                with open(p, encoding='utf-8') as f:
                    assert isinstance(yaml.safe_load(f), dict), p


@pytest.mark.parametrize('graph_name', sorted(LAUNCH_FILES))
def test_launch_executables_are_where_ros2_run_looks(describe, graph_name):
    for node in node_actions(describe(LAUNCH_FILES[graph_name])):
        pkg, exe = node.kwargs['package'], node.kwargs['executable']
        path = os.path.join(get_package_prefix(pkg), 'lib', pkg, exe)
        assert os.path.isfile(path), f'{pkg}/{exe}: no {path}'
        assert os.access(path, os.X_OK), f'{path} is not executable'


@pytest.mark.parametrize('spec', [s for g in graph.GRAPHS.values() for s in g],
                         ids=lambda s: s.name)
def test_every_node_class_imports(spec):
    from rclpy.node import Node as RclpyNode
    cls = graph.node_class(spec)
    assert isinstance(cls, type) and issubclass(cls, RclpyNode), spec.factory


def _sections(name: str) -> list[str]:
    sections = [s for s, _ in read_sections(os.path.join(CONFIG, name))]
    assert sections, name
    return sections


@pytest.mark.parametrize('spec', list(graph.ALL_NODES.values()), ids=lambda s: s.name)
def test_each_parameter_file_has_a_section_for_its_node(spec):
    # a file with no section for the node would silently set nothing; and the node's
    # sections must match it under any namespace (/**/name), not only at the root
    assert spec.config, spec.name
    for name in spec.config:
        for ns in ('/', '/agro2'):
            fqn = (ns.rstrip('/') + '/' + spec.name)
            assert any(section_matches(s, fqn) for s in _sections(name)), (fqn, name)


def test_no_parameter_file_uses_the_section_of_launch_arguments_and_p():
    # rcl applies sections in order of first appearance: a "/**" in a file would come
    # before the node's own sections and make launch arguments and -p lose to them
    for name in sorted(os.listdir(CONFIG)):
        if name.endswith('.yaml'):
            assert '/**' not in _sections(name), name


def test_no_parameter_file_section_names_an_unknown_node():
    # a misspelt section (or a renamed node) is ignored by ROS without a word
    users: dict[str, set[str]] = {}
    for spec in graph.ALL_NODES.values():
        for name in spec.config:
            users.setdefault(name, set()).add(spec.name)
    for name, nodes in users.items():
        for section in _sections(name):
            assert any(section_matches(section, '/' + n) for n in nodes), (name, section)
            if section != '/**/*':   # robot.yaml's section is for every node using it
                assert sum(section_matches(section, '/' + n) for n in nodes) == 1, \
                    (name, section)


@pytest.mark.parametrize('spec', [s for s in graph.ALL_NODES.values() if s.name != 'recorder'],
                         ids=lambda s: s.name)
def test_every_node_starts_from_its_parameter_files_alone(spec, tmp_path):
    # robot.* have no default: a node reading them (the servo driver: robot.steering_*)
    # must be given robot.yaml, and a node that does not must not (it refuses robot.*)
    import rclpy
    from rclpy.context import Context
    context = Context()
    rclpy.init(context=context)
    try:
        cls = graph.node_class(spec)
        overrides = {'port': str(tmp_path / 'missing')} if spec.package == 'agro_drivers' \
            else {}
        node = graph.make_node(spec, context, use_sim_time=spec.name != 'sim',
                               overrides=overrides)
        assert isinstance(node, cls)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def test_robot_launch_refuses_to_start_the_actuator_drivers_without_the_key(
        describe, monkeypatch, tmp_path, robot_key):
    """Issue 21: nothing signed the robot's commands; now nothing starts without the key."""
    import stat
    ld = describe('robot.launch.py')
    keyed = {e.kwargs['name']: [p for p in e.kwargs['parameters'] if isinstance(p, dict)][0]
             for e in node_actions(ld)}
    for name in ('mode_manager', 'attitude_controller', 'odrive_front', 'odrive_rear',
                 'servo_driver', 'rc_bridge'):
        assert keyed[name]['key_file'] == robot_key, name
    assert 'allow_unsigned_arm' not in keyed['mode_manager'], 'the robot arms signed only'
    sim = {e.kwargs['name']: [p for p in e.kwargs['parameters'] if isinstance(p, dict)][0]
           for e in node_actions(describe('sim.launch.py'))}
    assert sim['mode_manager']['allow_unsigned_arm'] is True
    assert all('key_file' not in p for p in sim.values()), 'the simulator needs no key'
    for problem in ('missing', 'readable'):
        if problem == 'missing':
            monkeypatch.setenv('AGRO_KEY_FILE', str(tmp_path / 'absent.key'))
        else:
            monkeypatch.setenv('AGRO_KEY_FILE', robot_key)
            os.chmod(robot_key, stat.S_IRUSR | stat.S_IWUSR | stat.S_IRGRP)
        with pytest.raises(RuntimeError) as err:
            describe('robot.launch.py')
        text = str(err.value)
        assert '\n' not in text and 'actuator drivers' in text, text
        assert ('agro key init' if problem == 'missing' else 'chmod 600') in text, text
    describe('sim.launch.py')
