"""Which nodes make up the AGRO graphs, and a runner for them.

The runner puts any set of them in one process on one executor (no ``launch`` needed).

The launch files (``launch/sim.launch.py``, ``launch/robot.launch.py``) are generated from
the same table (:mod:`agro_bringup.graph_table`), so the in-process graph and a launched
graph cannot drift apart.
"""
from __future__ import annotations

import dataclasses
import importlib
import os
import sys
import time
import traceback
from typing import Any, Callable, Iterable, Mapping, Optional, Sequence

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from agro_common import signing
from agro_common.param_spec import ParamError
from agro_common.ros_params import ALWAYS_ALLOWED
from agro_sim.scenarios import scenario_names

from .graph_table import ALL_NODES, GRAPHS, SIM_TIME_GRAPHS, NodeSpec
from .param_files import config_dir


KEYED_GRAPHS = {'robot'}
"""Graphs that run only with the robot key: each node of :data:`KEYED_NODES` in them gets
``key_file`` (signed ``/mode``, commands and arm requests, agro_common.signing)."""

KEYED_NODES = ('mode_manager', 'attitude_controller', 'odrive_front', 'odrive_rear',
               'servo_driver', 'rc_bridge', 'sim')
"""The nodes that sign or verify (they declare ``key_file``)."""

ACTUATOR_DRIVERS = ('odrive_front', 'odrive_rear', 'servo_driver')
"""The nodes that move the robot: never started without the robot key."""

GRAPH_PARAMETERS: dict[str, dict[str, dict[str, Any]]] = {
    'sim': {'mode_manager': {'allow_unsigned_arm': True}},
    'robot': {},
}
"""Parameters a graph sets on its nodes beyond their files (like ``use_sim_time``): the
simulator keeps the plain ``arm`` service; the robot arms only signed or by its RC switch."""


def require_key(path: Optional[str] = None, *, what: str = 'the actuator drivers') -> str:
    """Return the key file a keyed graph runs with (default :func:`signing.default_key_path`).

    Raises :class:`~agro_common.param_spec.ParamError` (one line naming ``agro key init``)
    when it is missing or unusable.
    """
    path = os.path.abspath(os.path.expanduser(path or signing.default_key_path()))
    try:
        signing.load_key(path)
    except signing.KeyFileError as exc:
        raise ParamError(f'not starting {what} without the robot key: {exc}') from None
    return path


def fixed_parameters(names: Iterable[str], key_file: Optional[str] = None
                     ) -> dict[str, dict[str, Any]]:
    """``{node: {parameter: value}}`` a graph of ``names`` sets beyond the nodes' files.

    The sim graph's (:data:`GRAPH_PARAMETERS`) when the simulator is in it, and
    ``key_file`` for every keyed node when given.
    """
    names = list(names)
    out: dict[str, dict[str, Any]] = {}
    if 'sim' in names:
        for node, params in GRAPH_PARAMETERS['sim'].items():
            if node in names:
                out.setdefault(node, {}).update(params)
    if key_file:
        for node in names:
            if node in KEYED_NODES:
                out.setdefault(node, {})['key_file'] = key_file
    return out


@dataclasses.dataclass(frozen=True)
class LaunchArgument:
    """One launch argument.

    ``ros2 launch agro_bringup <graph>.launch.py name:=value`` sets parameter
    ``parameter`` of node ``node`` (the namespace argument sets none).
    """

    name: str
    default: str              # as typed on the command line (YAML: true, 1.5, ledge)
    description: str
    node: str = ''
    parameter: str = ''


NAMESPACE_ARGUMENT = LaunchArgument(
    'namespace', '', 'namespace of every node and of the relative topic names (two robots '
    "on one domain: namespace:=agro1, namespace:=agro2), the robot's clock too (/agro1/clock); "
    '/diagnostics stays global')

CLOCK_REMAP = ('/clock', 'clock')
"""One clock per robot: every node of every graph gets ``-r /clock:=clock``.

The replacement is relative, so rcl expands it in the node's namespace: at the root it is
``/clock`` (nothing changes for one robot, ``ros2 bag``, Foxglove), under ``__ns:=/agro2``
it is ``/agro2/clock``. The sim publishes its clock there and the nodes on sim time (rclpy's
time source subscribes to ``/clock``) listen there, so two simulated robots on one domain
never hear each other's time."""

REMAPPINGS: tuple[tuple[str, str], ...] = (CLOCK_REMAP,)
"""The name remappings of every node (``-r from:=to``), as the launch files, ``agro graph``
and the in-process runner give them."""


def clock_topic(namespace: str = '') -> str:
    """Return the absolute clock topic of the robot in ``namespace`` (``/agro2/clock``)."""
    ns = namespace.strip('/')
    return f'/{ns}/clock' if ns else '/clock'

LAUNCH_ARGUMENTS: dict[str, tuple[LaunchArgument, ...]] = {
    'sim': (
        LaunchArgument('scenario', 'drop', ', '.join(scenario_names()), 'sim', 'scenario'),
        LaunchArgument('from_driving', 'false', 'start with the steering at 0 (driving) '
                       'instead of the freefall configuration', 'sim', 'from_driving'),
        LaunchArgument('armed', 'true', 'arm the simulated robot at start', 'mode_manager',
                       'armed_on_start'),
        LaunchArgument('controller', 'true', 'attitude controller on (false: zero wheel '
                       'torque in FREEFALL, the uncontrolled throw)', 'attitude_controller',
                       'enabled'),
        NAMESPACE_ARGUMENT,
    ),
    'robot': (NAMESPACE_ARGUMENT,),
}
"""The launch arguments of each launch file: the one table the launch files, docs/PARAMETERS.md
and the tests read."""


def node_launch_arguments(graph: str, node: str) -> dict[str, str]:
    """``{parameter: launch argument name}`` of one node of a launch file."""
    return {a.parameter: a.name for a in LAUNCH_ARGUMENTS[graph] if a.node == node}


def config_files(spec: NodeSpec, directory: Optional[str] = None) -> list[str]:
    """Absolute paths of a node's parameter files."""
    d = directory or config_dir()
    return [os.path.join(d, name) for name in spec.config]


def node_class(spec: NodeSpec) -> type:
    """Import the node class of a spec."""
    module, _, cls = spec.factory.partition(':')
    return getattr(importlib.import_module(module), cls)


def ros_arguments(spec: NodeSpec, namespace: str = '', directory: Optional[str] = None
                  ) -> list[str]:
    """Return the ``--ros-args`` a launch file gives the node.

    Its name, namespace, :data:`REMAPPINGS` (its robot's clock) and parameter files.
    """
    args = ['--ros-args', '-r', f'__node:={spec.name}']
    if namespace.strip('/'):
        args += ['-r', f"__ns:=/{namespace.strip('/')}"]
    for source, target in REMAPPINGS:
        args += ['-r', f'{source}:={target}']
    for path in config_files(spec, directory):
        args += ['--params-file', path]
    return args


def _rclpy_param_errors() -> tuple[type, ...]:
    from rclpy import exceptions as ex
    return tuple(getattr(ex, n) for n in (
        'ParameterException', 'InvalidParameterException', 'InvalidParameterTypeException',
        'InvalidParameterValueException', 'ParameterAlreadyDeclaredException',
        'ParameterUninitializedException', 'ParameterImmutableException',
        'ParameterNotDeclaredException') if hasattr(ex, n))


def make_node(spec: NodeSpec, context: Context, *, use_sim_time: bool,
              overrides: Optional[Mapping[str, Any]] = None, namespace: str = '') -> Node:
    """Build one node in-process the way launch would start it.

    Its parameter files as ``--params-file`` arguments, its name remapped,
    ``use_sim_time`` set, ``overrides`` applied. A bad or undeclared parameter raises
    :class:`ParamError` (one line naming the node and the parameter).
    """
    params = [Parameter('use_sim_time', value=use_sim_time)]
    params += [Parameter(k, value=v) for k, v in (overrides or {}).items()]
    try:
        node = node_class(spec)(context=context, cli_args=ros_arguments(spec, namespace),
                                parameter_overrides=params)
    except ParamError as exc:
        text = str(exc)
        raise ParamError(text if text.startswith(spec.name) else f'{spec.name}: {text}') \
            from None
    except _rclpy_param_errors() as exc:
        raise ParamError(f'{spec.name}: {str(exc).splitlines()[0]}') from None
    unknown = sorted(k for k in (overrides or {})
                     if not node.has_parameter(k) and k not in ALWAYS_ALLOWED)
    if unknown:   # nodes on refuse_undeclared never get here; the others are caught too
        node.destroy_node()
        raise ParamError(f'{spec.name}: unknown parameter {unknown[0]}; see ros2 param list '
                         'or docs/PARAMETERS.md')
    return node


SIM_EXECUTOR = 'events'
"""The executor of a graph with the simulator in lockstep or paced (``agro throw``, ``agro
graph sim``).

rclpy's SingleThreadedExecutor rebuilds its wait set (every subscription, timer, service
and QoS event handler of the three nodes) for each callback it runs, about ten per IMU
sample in lockstep; the EventsExecutor does not, and runs the lockstep graph several
times faster (``bench/bench_sim_node.py``). The lockstep makes the results independent of
it."""


def default_executor(names: Sequence[str], sim: Optional[Node]) -> str:
    """Return the executor of a graph of ``names`` (``sim``: its sim node, if any).

    :data:`SIM_EXECUTOR` when the sim is paced (``real_time_factor`` > 0) or in lockstep
    with the attitude controller; else 'single'. Free-running without lockstep, the sim
    steps once per executor pass, which gives each subscriber in the process every sample
    only on the SingleThreadedExecutor (on the EventsExecutor its 0.1 ms step timer floods
    the queue and the subscribers lose most samples).
    """
    if sim is None:
        return 'single'
    params = getattr(sim, 'params', {})
    paced = params.get('real_time_factor', 0.0) > 0.0
    lockstep = bool(params.get('lockstep', False)) and 'attitude_controller' in names
    return SIM_EXECUTOR if paced or lockstep else 'single'


class GraphRunner:
    """Any set of AGRO nodes in one process, on one executor, on a private context.

    :param names: node names from :data:`ALL_NODES`.
    :param use_sim_time: run every node but the simulator on the sim's /clock.
    :param overrides: ``{node_name: {parameter: value}}``; a node not in ``names`` or a
        parameter the node does not declare raises :class:`ParamError`.
    :param executor: 'single' (SingleThreadedExecutor) or 'events' (rclpy's experimental
        EventsExecutor); None: :func:`default_executor` (:data:`SIM_EXECUTOR` for the sim
        in lockstep or paced, else 'single').
    :param namespace: namespace of every node (``/agro2``), as ``-r __ns:=`` would give.
    :param key_file: the robot key, given to every node of :data:`KEYED_NODES` as
        ``key_file``; required (a one-line :class:`ParamError` naming ``agro key init``)
        when an actuator driver is in ``names``.

    An exception out of a node's callback does not end the graph: the runner logs it (once
    per node and exception type), forces FAULT (:meth:`fault`) and keeps spinning.
    """

    def __init__(self, names: Iterable[str], *, use_sim_time: bool = False,
                 overrides: Optional[Mapping[str, Mapping[str, Any]]] = None,
                 executor: Optional[str] = None, namespace: str = '',
                 key_file: Optional[str] = None) -> None:
        names = list(names)
        unknown = [n for n in names if n not in ALL_NODES]
        if unknown:
            raise ValueError(f"unknown node(s) {', '.join(unknown)} "
                             f"(known: {', '.join(ALL_NODES)})")
        stray = sorted(set(overrides or {}) - set(names))
        if stray:
            raise ParamError(f"-p for node {stray[0]}, which is not in this graph "
                             f"({', '.join(names)})")
        drivers = [n for n in names if n in ACTUATOR_DRIVERS]
        if drivers and not key_file:
            key_file = require_key(what=', '.join(drivers))
        merged = fixed_parameters(names, key_file)
        for node, params in (overrides or {}).items():
            merged.setdefault(node, {}).update(params)
        overrides = merged
        self.namespace = namespace
        self.faults: list[str] = []
        """One line per callback exception the runner caught (node: exception)."""
        self._reported: set[tuple[str, str]] = set()
        self.context = Context()
        rclpy.init(context=self.context)
        self.nodes: dict[str, Node] = {}
        self.executor: Any = None
        try:
            if executor not in (None, 'single', 'events'):
                raise ValueError(f"executor must be 'single' or 'events', not '{executor}'")
            for name in names:
                spec = ALL_NODES[name]
                sim_time = use_sim_time and name != 'sim'
                self.nodes[name] = make_node(spec, self.context, use_sim_time=sim_time,
                                             overrides=(overrides or {}).get(name),
                                             namespace=namespace)
            if executor is None:
                executor = default_executor(names, self.nodes.get('sim'))
            if executor == 'events':
                from rclpy.experimental import EventsExecutor
                self.executor = EventsExecutor(context=self.context)
            else:
                self.executor = SingleThreadedExecutor(context=self.context)
            for node in self.nodes.values():
                self.executor.add_node(node)
        except BaseException:
            self.close()
            raise

    def add(self, node: Node, name: Optional[str] = None) -> Node:
        """Put one more node (a probe, an operator) on the runner's executor."""
        self.nodes[name or node.get_name()] = node
        self.executor.add_node(node)
        return node

    def create_node(self, name: str, *, use_sim_time: bool = False) -> Node:
        """Return a plain helper node on the runner's context and executor.

        At the root namespace; on sim time it keeps the time of this runner's robot
        (:func:`clock_topic` of the runner's namespace).
        """
        node = rclpy.create_node(name, context=self.context, parameter_overrides=[
            Parameter('use_sim_time', value=use_sim_time)],
            cli_args=['--ros-args', '-r', f'/clock:={clock_topic(self.namespace)}'])
        return self.add(node, name)

    def spin_once(self, timeout_sec: float = 0.01) -> None:
        """One executor step.

        An exception from a node's callback is logged and turns into FAULT instead of
        ending the graph; once the context is shutting down (a signal), an exception out of
        rclpy's wait or take is a clean stop.
        """
        try:
            self.executor.spin_once(timeout_sec=timeout_sec)
        except (KeyboardInterrupt, SystemExit):
            raise
        except Exception as exc:  # noqa: BLE001 - one node's bug must not end the graph
            if not self.context.ok():
                return
            self._callback_failed(exc)

    def spin_until(self, done: Callable[[], bool], timeout_s: float,
                   tick: Optional[Callable[[], None]] = None) -> bool:
        """Spin until ``done()`` or ``timeout_s`` of wall time; ``tick`` runs between spins."""
        deadline = time.monotonic() + timeout_s
        while not done():
            if time.monotonic() > deadline or not self.context.ok():
                return done()
            self.spin_once(timeout_sec=0.01)
            if tick is not None:
                tick()
        return True

    def _failing_node(self, exc: BaseException) -> str:
        """Return the innermost node whose method the traceback passes through ('' if none)."""
        name = ''
        for frame, _ in traceback.walk_tb(exc.__traceback__):
            owner = frame.f_locals.get('self')
            if isinstance(owner, Node):
                try:
                    name = owner.get_name()
                except Exception:  # noqa: BLE001 - a destroyed node
                    pass
        return name

    def _callback_failed(self, exc: BaseException) -> None:
        node = self._failing_node(exc) or 'a node'
        line = f'{node}: callback raised {type(exc).__name__}: {exc}'.splitlines()[0]
        key = (node, type(exc).__name__)
        if key not in self._reported:
            self._reported.add(key)
            detail = ''.join(traceback.format_exception(type(exc), exc, exc.__traceback__))
            print(f'[agro graph] ERROR {line}; forcing FAULT\n{detail}', file=sys.stderr,
                  flush=True)
        self.faults.append(line)
        self.fault(line)

    def fault(self, reason: str) -> bool:
        """Put the graph's mode manager into FAULT through :meth:`ModeManager.fault`.

        The actuators then stop through their gate. False when no mode manager runs
        here.
        """
        manager = self.nodes.get('mode_manager')
        if manager is None:
            return False
        manager.fault(reason)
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


NODE_ENV = {'ROS_PYTHON_CHECK_FIELDS': '1'}
"""Environment of every launched node process: rclpy checks each message field it is given
(a ``float64[4]`` given 3 or 5 values raises in the publisher instead of going out as 4
values, the missing ones from uninitialised memory, the fifth dropped). rosidl reads it when
a message module is first imported, so it must be set before the process starts; ``agro``
sets it too."""


def launch_entries(graph: str, *, use_sim_time: Optional[bool] = None,
                   key_file: Optional[str] = None) -> list[dict[str, Any]]:
    """Return what a launch file starts for a graph.

    Package, executable, name, parameter files, use_sim_time, remappings and the graph's own
    parameters (:func:`fixed_parameters`; ``key_file`` for a keyed graph) of each node, in
    order (used by launch/*.launch.py and the tests). A keyed graph without ``key_file``
    raises the one-line :class:`ParamError` of :func:`require_key`.
    """
    if graph not in GRAPHS:
        raise ValueError(f"unknown graph '{graph}' (known: {', '.join(GRAPHS)})")
    sim_time = graph in SIM_TIME_GRAPHS if use_sim_time is None else use_sim_time
    if graph in KEYED_GRAPHS and not key_file:
        key_file = require_key()
    names = [s.name for s in GRAPHS[graph]]
    fixed = fixed_parameters(names, key_file if graph in KEYED_GRAPHS else None)
    return [{'package': s.package, 'executable': s.executable, 'name': s.name,
             'config': list(s.config), 'use_sim_time': sim_time and s.name != 'sim',
             'parameters': fixed.get(s.name, {}), 'remappings': list(REMAPPINGS),
             'env': dict(NODE_ENV)}
            for s in GRAPHS[graph]]


def launch_description(graph: str) -> Any:
    """Return the ``LaunchDescription`` of ``launch/<graph>.launch.py``.

    Every node of the graph table with its installed parameter files in order, then one dict
    of ``use_sim_time`` and the node's launch arguments (launch_ros writes it to a temporary
    parameter file, the last one, so with the files' section names it always wins), all in
    the namespace of the ``namespace`` argument. Imports ``launch`` only when called. The
    robot graph needs the robot key (``$AGRO_KEY_FILE``, else ``~/.config/agro/robot.key``):
    without it this raises one line naming ``agro key init`` and nothing starts.
    """
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument
    from launch.substitutions import LaunchConfiguration
    from launch_ros.actions import Node as LaunchNode

    try:
        entries = launch_entries(graph)
    except ParamError as exc:
        raise RuntimeError(f'{graph}.launch.py: {exc}') from None
    config = config_dir()
    actions: list[Any] = [DeclareLaunchArgument(a.name, default_value=a.default,
                                                description=a.description)
                          for a in LAUNCH_ARGUMENTS[graph]]
    for entry in entries:
        params: list[Any] = [os.path.join(config, f) for f in entry['config']]
        params.append({'use_sim_time': entry['use_sim_time'], **entry['parameters'],
                       **{p: LaunchConfiguration(a) for p, a in
                          node_launch_arguments(graph, entry['name']).items()}})
        actions.append(LaunchNode(package=entry['package'], executable=entry['executable'],
                                  name=entry['name'],
                                  namespace=LaunchConfiguration(NAMESPACE_ARGUMENT.name),
                                  parameters=params, remappings=entry['remappings'],
                                  output='screen', additional_env=entry['env']))
    return LaunchDescription(actions)


def runner_entries(runner: GraphRunner) -> list[dict[str, Any]]:
    """Return the same description read back from a running in-process graph.

    A remapping is listed when the node resolves its source name to the target expanded in
    the node's namespace (what rcl made of it).
    """
    out = []
    for name, node in runner.nodes.items():
        if name not in ALL_NODES:
            continue
        spec = ALL_NODES[name]
        keys = set(fixed_parameters(runner.nodes).get(name, {}))
        if name in KEYED_NODES and node.get_parameter('key_file').value:
            keys.add('key_file')
        remaps = [(src, dst) for src, dst in REMAPPINGS
                  if node.resolve_topic_name(src) == node.resolve_topic_name(dst,
                                                                             only_expand=True)]
        out.append({'package': spec.package, 'executable': spec.executable,
                    'name': node.get_name(), 'config': list(spec.config),
                    'use_sim_time': bool(node.get_parameter('use_sim_time').value),
                    'parameters': {k: node.get_parameter(k).value for k in sorted(keys)},
                    'remappings': remaps,
                    'env': {k: os.environ.get(k, '') for k in NODE_ENV}})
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
