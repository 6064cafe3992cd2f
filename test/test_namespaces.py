"""Two robots on one domain.

Sim graphs under two namespaces do not hear each other (only ``/diagnostics`` and ROS's own
topics are global, by convention); each robot has its own clock (``/agro_a/clock``), so two
simulated robots dropped at once both land controlled.
"""
from __future__ import annotations

import math
import threading
import time

from agro_bringup.closed_loop import landed_level
from agro_bringup.envelope import SUCCESS_ANGLE_DEG
from agro_bringup.graph import GraphRunner
from agro_common import interfaces as io
from agro_msgs.msg import Mode, Touchdown

GLOBAL = {'/diagnostics', '/rosout', '/parameter_events'}
UNKNOWN = '_NODE_NAMESPACE_UNKNOWN_'


def _namespace_of(node_namespace: str) -> str:
    return '/' + node_namespace.strip('/').split('/')[0] if node_namespace.strip('/') else '/'


def test_two_namespaced_sim_graphs_do_not_hear_each_other():
    names = ['sim', 'mode_manager', 'attitude_controller']
    a = GraphRunner(names, use_sim_time=True, namespace='/agro_a')
    try:
        b = GraphRunner(names, use_sim_time=True, namespace='/agro_b')
        try:
            probe = a.nodes['mode_manager']
            assert probe.get_fully_qualified_name() == '/agro_a/mode_manager'

            def ends(topic):
                return probe.get_publishers_info_by_topic(topic) + \
                    probe.get_subscriptions_info_by_topic(topic)

            def discovered() -> bool:   # both graphs seen, every endpoint's node known
                topics = [t for t, _ in probe.get_topic_names_and_types() if t not in GLOBAL]
                return any(t.startswith('/agro_b/') for t in topics) and \
                    any(t.startswith('/agro_a/') for t in topics) and \
                    all(UNKNOWN not in e.node_namespace for t in topics for e in ends(t))
            deadline = time.monotonic() + 30.0
            while not discovered() and time.monotonic() < deadline:
                a.spin_once(0.05)
                b.spin_once(0.05)
            assert discovered(), sorted(dict(probe.get_topic_names_and_types()))
            # no graph publishes or listens to a global clock: each robot has its own
            assert '/clock' not in dict(probe.get_topic_names_and_types())
            assert '/agro_a/clock' in dict(probe.get_topic_names_and_types())
            checked = 0
            for topic, _ in probe.get_topic_names_and_types():
                if topic in GLOBAL:
                    continue
                spaces = {_namespace_of(e.node_namespace) for e in ends(topic)}
                # every topic of a robot is used by that robot's nodes only
                assert len(spaces) <= 1 and (not spaces or topic.startswith(
                    next(iter(spaces)).rstrip('/') + '/')), (topic, spaces)
                checked += 1
            assert checked >= 10
        finally:
            b.close()
    finally:
        a.close()


class _Robot:
    """One simulated robot (sim, mode manager, attitude controller) under a namespace.

    Spun in its own thread (two robots are two processes on a real domain); between spins
    it samples the sim time of its mode manager and attitude controller.
    """

    def __init__(self, namespace: str) -> None:
        self.ns = namespace
        self.runner = GraphRunner(['sim', 'mode_manager', 'attitude_controller'],
                                  use_sim_time=True, namespace=namespace, overrides={
                                      'sim': {'scenario': 'drop'},
                                      'mode_manager': {'armed_on_start': True}})
        probe = self.runner.create_node(f'probe{namespace.replace("/", "_")}')
        self.modes: list[Mode] = []
        self.touchdown: list[Touchdown] = []
        probe.create_subscription(Mode, io.absolute(io.MODE_TOPIC, namespace),
                                  self.modes.append, io.LATCHED_QOS)
        probe.create_subscription(Touchdown, io.absolute(io.SIM_TOUCHDOWN_TOPIC, namespace),
                                  self.touchdown.append, io.EVENT_QOS)
        self.times_ns: dict[str, list[int]] = {'mode_manager': [], 'attitude_controller': []}
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, name=namespace, daemon=True)

    def now_s(self) -> float:
        return self.runner.nodes['mode_manager'].get_clock().now().nanoseconds * 1e-9

    def _sample(self) -> None:
        for name, seen in self.times_ns.items():
            t = self.runner.nodes[name].get_clock().now().nanoseconds
            if not seen or seen[-1] != t:
                seen.append(t)

    def _spin(self) -> None:
        self.runner.spin_until(lambda: self.stop.is_set() or bool(self.touchdown),
                               timeout_s=float('inf'), tick=self._sample)

    def backward_jumps_s(self) -> dict[str, list[float]]:
        return {name: [(b - a) * 1e-9 for a, b in zip(seen, seen[1:]) if b < a]
                for name, seen in self.times_ns.items()}


def test_two_simulated_robots_keep_their_own_time_and_both_land_controlled():
    """Two sims, one domain: each robot's nodes run on its own sim's clock, never the other's.

    Robot b starts 0.3 s of sim time after robot a (so their clocks differ by more than the
    mode manager's 0.2 s IMU timeout); both are armed at start and dropped (the paper's
    drop: 0.5 s on the fixture, 0.85 m). Sharing one /clock, each node saw both sims' times
    (time jumping back and forth by 0.3 s) and a robot went to FAULT and fell uncontrolled.
    """
    a = _Robot('/agro_a')
    try:
        b = _Robot('/agro_b')
        try:
            a.thread.start()
            # wall-time deadlines are generous (a drop takes a few s of wall time here; the
            # machine is shared): they only bound a hang, nothing is timed
            deadline = time.monotonic() + 120.0
            while a.now_s() < 0.3 and not a.touchdown and time.monotonic() < deadline:
                time.sleep(0.01)   # robot a's own progress, polled
            assert 0.3 <= a.now_s() and not a.touchdown, 'robot a did not start'
            b.thread.start()
            for robot in (a, b):
                robot.thread.join(timeout=max(0.0, deadline + 180.0 - time.monotonic()))
            a.stop.set()
            b.stop.set()
            for robot in (a, b):
                robot.thread.join(timeout=30.0)
            for robot in (a, b):
                assert robot.touchdown, f'{robot.ns}: no touchdown within the deadline'
                assert robot.backward_jumps_s() == {'mode_manager': [],
                                                    'attitude_controller': []}, robot.ns
                states = [m.state for m in robot.modes]
                assert Mode.FAULT not in states, \
                    (robot.ns, [m.reason for m in robot.modes if m.state == Mode.FAULT])
                assert Mode.FREEFALL in states and all(m.armed for m in robot.modes), \
                    (robot.ns, states)
                td = robot.touchdown[0]
                figs = {'true_touchdown': {'roll_rad': td.roll, 'pitch_rad': td.pitch,
                                           'contact_spread_s': td.contact_spread}}
                assert landed_level(figs, max_angle_deg=SUCCESS_ANGLE_DEG), \
                    (robot.ns, math.degrees(td.roll), math.degrees(td.pitch),
                     td.contact_spread)
        finally:
            b.stop.set()
            if b.thread.is_alive():
                b.thread.join(timeout=30.0)
            b.runner.close()
    finally:
        a.stop.set()
        if a.thread.is_alive():
            a.thread.join(timeout=30.0)
        a.runner.close()


def test_agro_graph_and_launched_node_processes_listen_to_their_robots_clock(spawn):
    """The one graph table's remapping reaches processes: ``agro graph`` and node executables.

    ``agro graph sim --namespace agro_p`` (the CLI, through GraphRunner) and a mode manager
    process started with the graph table's ``--ros-args`` under ``agro_q`` (what the
    launch files pass) publish and listen to ``/agro_p/clock`` and ``/agro_q/clock``;
    nothing of theirs is on ``/clock``.
    """
    import os

    import rclpy
    from ament_index_python.packages import get_package_prefix
    from rclpy.context import Context

    from agro_bringup import graph

    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    spawn([os.path.join(repo, 'agro'), 'graph', 'sim', '--namespace', 'agro_p'], 'agro_graph')
    spec = graph.ALL_NODES['mode_manager']
    exe = os.path.join(get_package_prefix(spec.package), 'lib', spec.package, spec.executable)
    spawn([exe] + graph.ros_arguments(spec, 'agro_q') + ['-p', 'use_sim_time:=true'],
          'mode_manager')
    context = Context()
    rclpy.init(context=context)
    try:
        probe = rclpy.create_node('clock_probe', context=context)

        def ends(topic, kind):
            infos = (probe.get_publishers_info_by_topic(topic) if kind == 'pub'
                     else probe.get_subscriptions_info_by_topic(topic))
            return sorted(f'{e.node_namespace}/{e.node_name}' for e in infos)

        want = {('/agro_p/clock', 'pub'): ['/agro_p/sim'],
                ('/agro_p/clock', 'sub'): ['/agro_p/attitude_controller',
                                           '/agro_p/mode_manager'],
                ('/agro_q/clock', 'sub'): ['/agro_q/mode_manager']}
        # discovery of two starting processes on the shared machine: a deadline, not a wait
        deadline = time.monotonic() + 120.0
        while any(ends(t, k) != v for (t, k), v in want.items()) \
                and time.monotonic() < deadline:
            time.sleep(0.1)
        assert {key: ends(*key) for key in want} == want
        assert [e for e in ends('/clock', 'pub') + ends('/clock', 'sub')
                if e.startswith(('/agro_p/', '/agro_q/'))] == []
        probe.destroy_node()
    finally:
        context.try_shutdown()
