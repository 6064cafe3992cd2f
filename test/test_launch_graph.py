"""The launch files start the graph the in-process runner builds, from installed files.

``launch``/``launch_ros`` are not installable here, so minimal stand-ins that record their
constructor arguments are put in ``sys.modules``; the installed launch files are then
loaded and their ``generate_launch_description()`` called. What they describe must be what
``agro_bringup.graph`` says and what ``GraphRunner`` builds, and every file they name must be
where ``ros2 launch``/``ros2 run`` will look for it.
"""
from __future__ import annotations

import importlib.util
import os
import sys
import types
from typing import Any

import pytest
import yaml
from ament_index_python.packages import get_package_prefix, get_package_share_directory

from agro_bringup import graph
from agro_sim.scenarios import scenario_names

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHARE = get_package_share_directory('agro_bringup')
CONFIG = os.path.join(SHARE, 'config')


class _Recorded:
    """Base of the stand-ins: keeps positional and keyword constructor arguments."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self.args = args
        self.kwargs = kwargs


class LaunchDescription(_Recorded):
    @property
    def entities(self) -> list:
        return list(self.args[0]) if self.args else []


class DeclareLaunchArgument(_Recorded):
    def __init__(self, name: str, **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self.name = name


class LaunchConfiguration(_Recorded):
    def __init__(self, name: str, **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self.name = name


class Node(_Recorded):
    pass


def _stub_modules() -> dict[str, types.ModuleType]:
    mods = {name: types.ModuleType(name) for name in
            ('launch', 'launch.actions', 'launch.substitutions', 'launch_ros',
             'launch_ros.actions')}
    mods['launch'].LaunchDescription = LaunchDescription
    mods['launch'].actions = mods['launch.actions']
    mods['launch'].substitutions = mods['launch.substitutions']
    mods['launch.actions'].DeclareLaunchArgument = DeclareLaunchArgument
    mods['launch.substitutions'].LaunchConfiguration = LaunchConfiguration
    mods['launch_ros'].actions = mods['launch_ros.actions']
    mods['launch_ros.actions'].Node = Node
    return mods


def launch_file(name: str) -> str:
    """The installed launch file (what ``ros2 launch agro_bringup <name>`` runs); the
    checkout's copy only when the package is not installed."""
    installed = os.path.join(SHARE, 'launch', name)
    if os.path.isfile(installed):
        return installed
    return os.path.join(REPO, 'src', 'agro_bringup', 'launch', name)


@pytest.fixture
def describe(monkeypatch):
    """Load a launch file against the stand-ins and return its LaunchDescription."""
    for name, mod in _stub_modules().items():
        monkeypatch.setitem(sys.modules, name, mod)

    def load(name: str) -> LaunchDescription:
        spec = importlib.util.spec_from_file_location(
            f'agro_test_launch_{name.replace(".", "_")}', launch_file(name))
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        ld = module.generate_launch_description()
        assert isinstance(ld, LaunchDescription)
        return ld
    return load


def node_actions(ld: LaunchDescription) -> list[Node]:
    return [e for e in ld.entities if isinstance(e, Node)]


def entry_of(node: Node) -> dict[str, Any]:
    """A launched node as graph.launch_entries describes one."""
    kw = node.kwargs
    files = [p for p in kw['parameters'] if isinstance(p, str)]
    dicts = [p for p in kw['parameters'] if isinstance(p, dict)]
    sim_time = [d['use_sim_time'] for d in dicts if 'use_sim_time' in d]
    assert len(sim_time) == 1, kw['parameters']
    return {'package': kw['package'], 'executable': kw['executable'], 'name': kw['name'],
            'config': [os.path.basename(p) for p in files], 'use_sim_time': sim_time[0]}


LAUNCH_FILES = {'sim': 'sim.launch.py', 'robot': 'robot.launch.py'}
LAUNCH_ARGUMENT_KEYS = {'scenario', 'armed_on_start'}   # set by launch arguments instead


def _flatten(params: dict, prefix: str = '') -> dict:
    """Nested ros__parameters as ROS parameter names (robot: {a: 1} -> robot.a)."""
    out = {}
    for key, value in params.items():
        if isinstance(value, dict):
            out.update(_flatten(value, f'{prefix}{key}.'))
        else:
            out[f'{prefix}{key}'] = value
    return out


@pytest.mark.parametrize('graph_name', sorted(LAUNCH_FILES))
def test_launch_file_starts_the_graph_table(describe, graph_name):
    ld = describe(LAUNCH_FILES[graph_name])
    entries = [entry_of(n) for n in node_actions(ld)]
    assert entries == graph.launch_entries(graph_name)
    # and that table is the whole graph, each node once
    assert [e['name'] for e in entries] == [s.name for s in graph.GRAPHS[graph_name]]
    assert len({e['name'] for e in entries}) == len(entries)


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
                with open(params, encoding='utf-8') as f:
                    doc = yaml.safe_load(f)
                for section in ('/**', name):
                    flat = _flatten(doc.get(section, {}).get('ros__parameters', {}))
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


def test_sim_launch_arguments_are_declared_with_usable_defaults(describe):
    ld = describe('sim.launch.py')
    declared = {e.name: e.kwargs for e in ld.entities if isinstance(e, DeclareLaunchArgument)}
    used = {v.name for n in node_actions(ld) for p in n.kwargs['parameters']
            if isinstance(p, dict) for v in p.values() if isinstance(v, LaunchConfiguration)}
    assert used == {'scenario', 'armed'}
    assert used <= set(declared), 'a LaunchConfiguration without its DeclareLaunchArgument'
    assert declared['scenario']['default_value'] in scenario_names()
    assert yaml.safe_load(declared['armed']['default_value']) is True
    # the help text lists every scenario a user can pick
    for name in scenario_names():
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


def _sections(name: str) -> set[str]:
    with open(os.path.join(CONFIG, name), encoding='utf-8') as f:
        data = yaml.safe_load(f)
    assert isinstance(data, dict) and data, name
    for key, value in data.items():
        assert isinstance(value, dict) and 'ros__parameters' in value, (name, key)
    return set(data)


@pytest.mark.parametrize('spec', list(graph.ALL_NODES.values()), ids=lambda s: s.name)
def test_each_parameter_file_has_a_section_for_its_node(spec):
    # a file with no section for the node (and no '/**') would silently set nothing
    assert spec.config, spec.name
    for name in spec.config:
        sections = _sections(name)
        assert spec.name in sections or '/**' in sections, (spec.name, name, sections)


def test_no_parameter_file_section_names_an_unknown_node():
    # a misspelt section (or a renamed node) is ignored by ROS without a word
    users: dict[str, set[str]] = {}
    for spec in graph.ALL_NODES.values():
        for name in spec.config:
            users.setdefault(name, set()).add(spec.name)
    for name, nodes in users.items():
        stray = _sections(name) - nodes - {'/**'}
        assert not stray, f'{name}: sections {sorted(stray)} match no node using it'
