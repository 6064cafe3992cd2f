"""Which nodes make up the AGRO graphs, and a runner that puts any set of them in one
process on one executor (no ``launch`` needed).

The launch files (``launch/sim.launch.py``, ``launch/robot.launch.py``) are generated from
the same :data:`GRAPHS` table, so the in-process graph and a launched graph cannot drift
apart.
"""
from __future__ import annotations

import dataclasses
import importlib
import os
import time
from typing import Any, Callable, Iterable, Mapping, Optional, Sequence

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter


@dataclasses.dataclass(frozen=True)
class NodeSpec:
    """One node of a graph: how ``ros2 run``/launch start it and how the runner makes it."""

    name: str                 # node name (the parameter files' section)
    package: str
    executable: str           # console script in lib/<package>
    factory: str              # 'module:Class' built in-process with **Node kwargs
    config: tuple[str, ...]   # parameter files in share/agro_bringup/config, in order


_CONTROL = (
    NodeSpec('mode_manager', 'agro_control', 'mode_manager',
             'agro_control.mode_manager:ModeManager', ('robot.yaml', 'mode_manager.yaml')),
    NodeSpec('attitude_controller', 'agro_control', 'attitude_controller',
             'agro_control.attitude_controller:AttitudeController',
             ('robot.yaml', 'control.yaml')),
)
_SIM = NodeSpec('sim', 'agro_sim', 'sim', 'agro_sim.sim_node:SimNode', ('robot.yaml', 'sim.yaml'))
_DRIVERS = (
    NodeSpec('um7_driver', 'agro_drivers', 'um7_driver', 'agro_drivers.um7_node:Um7Driver',
             ('drivers.yaml',)),
    NodeSpec('odrive_front', 'agro_drivers', 'odrive_driver',
             'agro_drivers.odrive_node:OdriveDriver', ('robot.yaml', 'drivers.yaml')),
    NodeSpec('odrive_rear', 'agro_drivers', 'odrive_driver',
             'agro_drivers.odrive_node:OdriveDriver', ('robot.yaml', 'drivers.yaml')),
    NodeSpec('servo_driver', 'agro_drivers', 'servo_driver',
             'agro_drivers.servo_node:ServoDriver', ('drivers.yaml',)),
    NodeSpec('rc_bridge', 'agro_drivers', 'rc_bridge', 'agro_drivers.rc_node:RcBridge',
             ('drivers.yaml',)),
)
_RECORDER = NodeSpec('recorder', 'agro_bringup', 'recorder',
                     'agro_bringup.recorder_node:Recorder', ('recorder.yaml',))

GRAPHS: dict[str, tuple[NodeSpec, ...]] = {
    'sim': (_SIM,) + _CONTROL,
    'robot': _DRIVERS + _CONTROL + (_RECORDER,),
}
"""The graphs: ``sim`` (simulator and control, on sim time) and ``robot`` (drivers,
control and recorder)."""

ALL_NODES: dict[str, NodeSpec] = {s.name: s for g in GRAPHS.values() for s in g}
SIM_TIME_GRAPHS = {'sim'}


def config_dir() -> str:
    """share/agro_bringup/config of the installed package (the source copy as fallback)."""
    try:
        from ament_index_python.packages import get_package_share_directory
        path = os.path.join(get_package_share_directory('agro_bringup'), 'config')
        if os.path.isdir(path):
            return path
    except Exception:  # noqa: BLE001 - not installed: use the checkout
        pass
    return os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'config')


def config_files(spec: NodeSpec, directory: Optional[str] = None) -> list[str]:
    """Absolute paths of a node's parameter files."""
    d = directory or config_dir()
    return [os.path.join(d, name) for name in spec.config]


def node_class(spec: NodeSpec) -> type:
    """Import the node class of a spec."""
    module, _, cls = spec.factory.partition(':')
    return getattr(importlib.import_module(module), cls)


def make_node(spec: NodeSpec, context: Context, *, use_sim_time: bool,
              overrides: Optional[Mapping[str, Any]] = None) -> Node:
    """Build one node in-process the way launch would start it: its parameter files as
    ``--params-file`` arguments, its name remapped, ``use_sim_time`` set."""
    args = ['--ros-args', '-r', f'__node:={spec.name}']
    for path in config_files(spec):
        args += ['--params-file', path]
    params = [Parameter('use_sim_time', value=use_sim_time)]
    params += [Parameter(k, value=v) for k, v in (overrides or {}).items()]
    return node_class(spec)(context=context, cli_args=args, parameter_overrides=params)


class GraphRunner:
    """Any set of AGRO nodes in one process, on one executor, on a private context.

    :param names: node names from :data:`ALL_NODES`.
    :param use_sim_time: run every node but the simulator on the sim's /clock.
    :param overrides: ``{node_name: {parameter: value}}``.
    :param executor: 'single' (SingleThreadedExecutor) or 'events' (rclpy's experimental
        EventsExecutor).
    """

    def __init__(self, names: Iterable[str], *, use_sim_time: bool = False,
                 overrides: Optional[Mapping[str, Mapping[str, Any]]] = None,
                 executor: str = 'single') -> None:
        names = list(names)
        unknown = [n for n in names if n not in ALL_NODES]
        if unknown:
            raise ValueError(f"unknown node(s) {', '.join(unknown)} "
                             f"(known: {', '.join(ALL_NODES)})")
        self.context = Context()
        rclpy.init(context=self.context)
        self.nodes: dict[str, Node] = {}
        try:
            if executor == 'events':
                from rclpy.experimental import EventsExecutor
                self.executor = EventsExecutor(context=self.context)
            elif executor == 'single':
                self.executor = SingleThreadedExecutor(context=self.context)
            else:
                raise ValueError(f"executor must be 'single' or 'events', not '{executor}'")
            for name in names:
                spec = ALL_NODES[name]
                sim_time = use_sim_time and name != 'sim'
                node = make_node(spec, self.context, use_sim_time=sim_time,
                                 overrides=(overrides or {}).get(name))
                self.add(node, name)
        except BaseException:
            self.close()
            raise

    def add(self, node: Node, name: Optional[str] = None) -> Node:
        """Put one more node (a probe, an operator) on the runner's executor."""
        self.nodes[name or node.get_name()] = node
        self.executor.add_node(node)
        return node

    def create_node(self, name: str, *, use_sim_time: bool = False) -> Node:
        """A plain helper node on the runner's context and executor."""
        node = rclpy.create_node(name, context=self.context, parameter_overrides=[
            Parameter('use_sim_time', value=use_sim_time)])
        return self.add(node, name)

    def spin_until(self, done: Callable[[], bool], timeout_s: float,
                   tick: Optional[Callable[[], None]] = None) -> bool:
        """Spin until ``done()`` or ``timeout_s`` of wall time; ``tick`` runs between spins."""
        deadline = time.monotonic() + timeout_s
        while not done():
            if time.monotonic() > deadline or not self.context.ok():
                return done()
            self.executor.spin_once(timeout_sec=0.01)
            if tick is not None:
                tick()
        return True

    def spin_for(self, seconds: float) -> None:
        """Spin for a wall-clock duration."""
        self.spin_until(lambda: False, seconds)

    def close(self) -> None:
        """Destroy every node and shut the context down (the demos' shutdown, in-process)."""
        for node in list(self.nodes.values())[::-1]:
            try:
                if hasattr(node, 'close'):
                    node.close()
                node.destroy_node()
            except Exception:  # noqa: BLE001 - keep closing the others
                pass
        self.nodes.clear()
        if getattr(self, 'executor', None) is not None:
            self.executor.shutdown()
        self.context.try_shutdown()

    def __enter__(self) -> 'GraphRunner':
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def launch_entries(graph: str, *, use_sim_time: Optional[bool] = None) -> list[dict[str, Any]]:
    """What a launch file starts for a graph: package, executable, name, parameter files
    and use_sim_time of each node, in order (used by launch/*.launch.py and the tests)."""
    if graph not in GRAPHS:
        raise ValueError(f"unknown graph '{graph}' (known: {', '.join(GRAPHS)})")
    sim_time = graph in SIM_TIME_GRAPHS if use_sim_time is None else use_sim_time
    return [{'package': s.package, 'executable': s.executable, 'name': s.name,
             'config': list(s.config), 'use_sim_time': sim_time and s.name != 'sim'}
            for s in GRAPHS[graph]]


def runner_entries(runner: GraphRunner) -> list[dict[str, Any]]:
    """The same description read back from a running in-process graph."""
    out = []
    for name, node in runner.nodes.items():
        if name not in ALL_NODES:
            continue
        spec = ALL_NODES[name]
        out.append({'package': spec.package, 'executable': spec.executable,
                    'name': node.get_name(), 'config': list(spec.config),
                    'use_sim_time': bool(node.get_parameter('use_sim_time').value)})
    return out


def parse_assignments(items: Sequence[str]) -> dict[str, dict[str, Any]]:
    """``node:param=value`` strings to ``{node: {param: value}}`` (YAML-typed values)."""
    import yaml

    out: dict[str, dict[str, Any]] = {}
    for item in items:
        node, sep, rest = item.partition(':')
        param, eq, value = rest.partition('=')
        if not sep or not eq or not node or not param:
            raise ValueError(f"'{item}' is not node:parameter=value")
        out.setdefault(node, {})[param] = yaml.safe_load(value)
    return out
