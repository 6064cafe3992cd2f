#!/usr/bin/env python3
"""Speed of the sim node (the node side: messages, lockstep, pacing).

With baselines measured in the same run. Prints (no asserts):

1. free-running real-time factor of the sim node alone, (a) with the robot on its fixture
   (the physics is skipped: the node's own cost per IMU sample) and (b) released on the
   ground (physics included); baseline: a bare rclpy node publishing the same messages per
   sample from the same timer, with no simulation (the floor rclpy sets). Target: >= 5.
2. ``real_time_factor: 1``: the /imu/data rate and period jitter (|period - 5 ms|, p50 and
   p99), (a) of the publish instants (the sim node in this process, its publisher timed)
   and (b) of the receive times in another process (what ``ros2 topic hz`` sees: the sim
   node a process of its own, started as a launch file starts it). Baselines, measured the
   same two ways: a bare rclpy node publishing Imu from a 5 ms executor timer, and a bare
   Python loop on absolute deadlines (sleep, then spin on the clock; in (b) a thread
   publishing Imu). Target: 200 Hz, p99 < 1 ms.
3. the lockstep graph (sim + mode manager + attitude controller in one process, armed, the
   robot driving on the ground): real-time factor on the EventsExecutor (what ``agro
   throw`` and ``agro graph`` use with the sim), beside the SingleThreadedExecutor.
   Target: >= 2.
4. ``agro throw`` with no arguments (two throws, bags, plot): wall time. Target: <= 10 s.

    eval "$(./agro env)" && . install/local_setup.bash
    ROS_DOMAIN_ID=<free id> python bench/bench_sim_node.py [--seconds 3] [--skip-throw]
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from typing import Callable

import numpy as np

from bench_util import stop_processes

BARE_PUBLISHER = r"""
import sys, rclpy
from rclpy.node import Node
from sensor_msgs.msg import Imu
from agro_common import interfaces as io
rclpy.init()
node = Node('bench_bare_imu')
pub = node.create_publisher(Imu, io.IMU_TOPIC, io.SENSOR_QOS)
msg = Imu()
def tick():
    msg.header.stamp = node.get_clock().now().to_msg()
    pub.publish(msg)
node.create_timer(0.005, tick)
try:
    rclpy.spin(node)
except BaseException:
    pass
"""

DEADLINE_PUBLISHER = r"""
import threading, time, rclpy
from rclpy.node import Node
from sensor_msgs.msg import Imu
from agro_common import interfaces as io
rclpy.init()
node = Node('bench_deadline_imu')
pub = node.create_publisher(Imu, io.IMU_TOPIC, io.SENSOR_QOS)
msg = Imu()
stop = threading.Event()
def loop():
    deadline = time.monotonic()
    while True:
        deadline += 0.005
        if stop.wait(max(deadline - time.monotonic() - 3e-4, 0.0)):
            return
        while time.monotonic() < deadline:
            pass
        msg.header.stamp = node.get_clock().now().to_msg()
        pub.publish(msg)
thread = threading.Thread(target=loop, daemon=True)
thread.start()
try:
    rclpy.spin(node)
except BaseException:
    pass
stop.set()
thread.join()
"""

PERIOD_S = 0.005
"""The IMU period at 200 Hz [s]."""


def _spin(executor, seconds: float, until: Callable[[], bool] = lambda: False) -> None:
    from agro_common import spinning
    spinning.spin_until(executor, until, seconds)


def free_run(seconds: float, released: bool) -> float:
    """Real-time factor of the sim node alone, free-running."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.logging import LoggingSeverity

    from agro_bringup.graph import ALL_NODES, make_node
    ctx = Context()
    rclpy.init(context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    rclpy.logging.set_logger_level('sim', LoggingSeverity.WARN)
    overrides = {'imu.noise': False, 'lockstep': False}
    overrides.update({'scenario': 'ground'} if released else
                     {'scenario': 'drop', 'release_on_arm': True})
    sim = make_node(ALL_NODES['sim'], ctx, use_sim_time=False, overrides=overrides)
    ex.add_node(sim)
    try:
        _spin(ex, 0.3)
        n0, t0 = sim.sample_count, time.monotonic()
        _spin(ex, seconds)
        return (sim.sample_count - n0) * sim.imu_period_ns * 1e-9 / (time.monotonic() - t0)
    finally:
        sim.destroy_node()
        ex.shutdown()
        ctx.try_shutdown()


def bare_free_run(seconds: float) -> float:
    """Publish the same messages per IMU sample as the sim node, with no simulation.

    The messages are clock, Imu, Odometry, two JointStates every other sample, from the
    same 0.1 ms timer: the real-time factor this would give at 5 ms per sample.
    """
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock as ClockMsg
    from sensor_msgs.msg import Imu, JointState

    from agro_common import interfaces as io
    from agro_control.msg_conv import time_from_ns
    ctx = Context()
    rclpy.init(context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    node = rclpy.create_node('bench_bare', context=ctx)
    pubs = [node.create_publisher(ClockMsg, '/bench/clock', 10),
            node.create_publisher(Imu, '/bench/imu', io.SENSOR_QOS),
            node.create_publisher(Odometry, '/bench/odom', io.SENSOR_QOS)]
    joints = [node.create_publisher(JointState, f'/bench/j{i}', io.SENSOR_QOS) for i in (0, 1)]
    msgs = [ClockMsg(), Imu(), Odometry()]
    jmsg = JointState(name=['a', 'b', 'c', 'd'])
    count = [0]

    def tick() -> None:
        count[0] += 1
        stamp = time_from_ns(count[0] * 5_000_000)
        msgs[0].clock = stamp
        msgs[1].header.stamp = stamp
        msgs[2].header.stamp = stamp
        for p, m in zip(pubs, msgs):
            p.publish(m)
        if count[0] % 2 == 0:
            jmsg.header.stamp = stamp
            jmsg.position = [0.0] * 4
            for p in joints:
                p.publish(jmsg)

    node.create_timer(1e-4, tick)
    ex.add_node(node)
    try:
        _spin(ex, 0.3)
        n0, t0 = count[0], time.monotonic()
        _spin(ex, seconds)
        return (count[0] - n0) * 0.005 / (time.monotonic() - t0)
    finally:
        node.destroy_node()
        ex.shutdown()
        ctx.try_shutdown()


def jitter(instants: list[float], period_s: float = PERIOD_S) -> dict[str, float]:
    """Rate and |period - period_s| p50/p99 [ms] of a series of instants [s]."""
    t = np.array(instants)
    if len(t) < 3:
        return {'hz': 0.0, 'p50_ms': float('nan'), 'p99_ms': float('nan')}
    dev = np.abs(np.diff(t) - period_s) * 1e3
    return {'hz': (len(t) - 1) / (t[-1] - t[0]), 'p50_ms': float(np.percentile(dev, 50)),
            'p99_ms': float(np.percentile(dev, 99))}


def deadline_loop_instants(seconds: float) -> dict[str, float]:
    """Time a bare Python loop on absolute 5 ms deadlines (sleep to 0.3 ms before, then spin)."""
    got: list[float] = []
    deadline = time.monotonic()
    end = deadline + seconds
    while deadline < end:
        deadline += PERIOD_S
        time.sleep(max(deadline - time.monotonic() - 3e-4, 0.0))
        while time.monotonic() < deadline:
            pass
        got.append(time.perf_counter())
    return jitter(got)


def _instants_jitter(ctx, ex, node, got: list[float], seconds: float) -> dict[str, float]:
    """Spin ``node`` 0.5 s to settle, then ``seconds`` recording into ``got``; tear down."""
    ex.add_node(node)
    try:
        _spin(ex, 0.5)
        got.clear()
        _spin(ex, seconds)
        return jitter(got)
    finally:
        node.destroy_node()
        ex.shutdown()
        ctx.try_shutdown()


def bare_timer_instants(seconds: float) -> dict[str, float]:
    """Time the publishes of a bare rclpy node publishing Imu from a 5 ms timer."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import Imu

    from agro_common import interfaces as io
    ctx = Context()
    rclpy.init(context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    node = rclpy.create_node('bench_bare_instants', context=ctx)
    pub = node.create_publisher(Imu, '/bench/imu', io.SENSOR_QOS)
    msg = Imu()
    got: list[float] = []

    def tick() -> None:
        got.append(time.perf_counter())
        pub.publish(msg)

    node.create_timer(PERIOD_S, tick)
    return _instants_jitter(ctx, ex, node, got, seconds)


def paced_sim_instants(seconds: float, priority: int = 0) -> dict[str, float]:
    """Time the /imu/data publishes of the sim node with ``real_time_factor: 1`` here.

    ``priority``: the sim's ``pacing_priority`` (SCHED_FIFO of its pacing thread).

    Its executor spins here as ``agro_sim.sim_node`` spins it.
    """
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.logging import LoggingSeverity

    from agro_bringup.graph import ALL_NODES, make_node
    ctx = Context()
    rclpy.init(context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    rclpy.logging.set_logger_level('sim', LoggingSeverity.WARN)
    sim = make_node(ALL_NODES['sim'], ctx, use_sim_time=False, overrides={
        'imu.noise': False, 'lockstep': False, 'scenario': 'ground', 'real_time_factor': 1.0,
        'pacing_priority': priority})
    got: list[float] = []
    publish = sim.pub_imu.publish

    def timed(msg) -> None:
        got.append(time.perf_counter())
        publish(msg)

    sim.pub_imu.publish = timed
    return _instants_jitter(ctx, ex, sim, got, seconds)


def imu_periods(cmd: list[str], seconds: float) -> dict[str, float]:
    """Start ``cmd`` as a process, subscribe /imu/data here, return its rate and period jitter.

    Over ``seconds`` after a 1 s warm-up.
    """
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import Imu

    from agro_common import interfaces as io
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ctx = Context()
    rclpy.init(context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    node = rclpy.create_node('bench_imu_listener', context=ctx)
    got: list[float] = []
    node.create_subscription(Imu, io.IMU_TOPIC, lambda m: got.append(time.perf_counter()),
                             io.SENSOR_QOS)
    ex.add_node(node)
    try:
        _spin(ex, 15.0, lambda: len(got) > 0)
        _spin(ex, 1.0)
        got.clear()
        _spin(ex, seconds)
        return jitter(got)
    finally:
        stop_processes([proc], timeout_s=10.0)
        node.destroy_node()
        ex.shutdown()
        ctx.try_shutdown()


def lockstep_graph(seconds: float, executor: str) -> tuple[float, int]:
    """Real-time factor of sim + mode manager + attitude controller in one process."""
    from rclpy.logging import LoggingSeverity
    import rclpy

    from agro_bringup.graph import GraphRunner
    for name in ('sim', 'mode_manager', 'attitude_controller'):
        rclpy.logging.set_logger_level(name, LoggingSeverity.WARN)
    with GraphRunner(['sim', 'mode_manager', 'attitude_controller'], use_sim_time=True,
                     overrides={'sim': {'scenario': 'ground', 'imu.noise': False},
                                'mode_manager': {'armed_on_start': True}},
                     executor=executor) as runner:
        sim = runner.nodes['sim']
        runner.spin_for(0.5)
        n0, t0, k0 = sim.sample_count, time.monotonic(), sim.timeouts
        runner.spin_for(seconds)
        rtf = (sim.sample_count - n0) * sim.imu_period_ns * 1e-9 / (time.monotonic() - t0)
        return rtf, sim.timeouts - k0


def agro_throw() -> float:
    """Wall time of ``agro throw`` with no arguments (results in a temporary folder)."""
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.monotonic()
        r = subprocess.run([sys.executable, '-m', 'agro_bringup.cli', 'throw', '--results',
                            tmp], capture_output=True, text=True, cwd=tmp)
        wall = time.monotonic() - t0
        if r.returncode != 0:
            raise RuntimeError(r.stderr[-2000:])
        return wall


PRIORITY = 10
"""The sim's ``pacing_priority`` of the second paced figures (SCHED_FIFO; needs root)."""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--seconds', type=float, default=3.0, help='wall time per figure')
    ap.add_argument('--skip-throw', action='store_true', help='skip the agro throw timing')
    args = ap.parse_args()
    s = args.seconds
    rows = []
    bare = bare_free_run(s)
    held = free_run(s, released=False)
    released = free_run(s, released=True)
    rows.append(('bare rclpy, same messages per sample: RTF', f'{bare:.2f}', 'baseline'))
    rows.append(('sim node free-run, on the fixture: RTF', f'{held:.2f}',
                 f'{held / bare:.2f} of the baseline; target >= 5'))
    rows.append(('sim node free-run, released (physics): RTF', f'{released:.2f}',
                 f'{released / bare:.2f} of the baseline; target >= 5'))
    from agro_bringup.param_files import config_path

    def row(name: str, j: dict[str, float], note: str) -> None:
        rows.append((name, f"{j['hz']:.1f}",
                     f"jitter p50 {j['p50_ms']:.3f} ms, p99 {j['p99_ms']:.3f} ms{note}"))

    loop = deadline_loop_instants(s)
    timer = bare_timer_instants(s)
    mine = paced_sim_instants(s)
    row('bare Python deadline loop: instants Hz', loop, ' (baseline)')
    row('bare rclpy 5 ms timer: publish instants Hz', timer, ' (baseline)')
    row('sim node real_time_factor 1: publish instants Hz', mine,
        f" ({mine['p99_ms'] / timer['p99_ms']:.2f}x the timer's p99); target 200 Hz, "
        'p99 < 1 ms')
    fifo = paced_sim_instants(s, priority=PRIORITY)
    row(f'  the same, pacing_priority {PRIORITY}: publish instants Hz', fifo,
        f" ({fifo['p99_ms'] / timer['p99_ms']:.2f}x the timer's p99)")
    deadline = imu_periods([sys.executable, '-c', DEADLINE_PUBLISHER], s)
    base = imu_periods([sys.executable, '-c', BARE_PUBLISHER], s)
    sim_cmd = [sys.executable, '-m', 'agro_sim.sim_node', '--ros-args',
               '--params-file', config_path('robot.yaml'), '-p', 'real_time_factor:=1.0',
               '-p', 'lockstep:=false', '-p', 'scenario:=ground', '-p', 'imu.noise:=false']
    paced = imu_periods(sim_cmd, s)
    row('bare deadline-loop process: /imu/data received Hz', deadline, ' (baseline)')
    row('bare 200 Hz timer process: /imu/data received Hz', base, ' (baseline)')
    row('sim node real_time_factor 1: /imu/data received Hz', paced,
        f" ({paced['p99_ms'] / base['p99_ms']:.2f}x the timer's p99); target 200 Hz, "
        'p99 < 1 ms')
    paced_fifo = imu_periods(sim_cmd + ['-p', f'pacing_priority:={PRIORITY}'], s)
    row(f'  the same, pacing_priority {PRIORITY}: /imu/data received Hz', paced_fifo,
        f" ({paced_fifo['p99_ms'] / base['p99_ms']:.2f}x the timer's p99)")
    single, single_timeouts = lockstep_graph(s, 'single')
    events, timeouts = lockstep_graph(s, 'events')
    rows.append(('lockstep graph, SingleThreadedExecutor: RTF', f'{single:.2f}',
                 f'{single_timeouts} lockstep timeouts (baseline)'))
    rows.append(('lockstep graph, EventsExecutor: RTF', f'{events:.2f}',
                 f'{events / single:.2f}x the SingleThreadedExecutor; {timeouts} lockstep '
                 'timeouts; target >= 2'))
    if not args.skip_throw:
        rows.append(('agro throw (no arguments): wall s', f'{agro_throw():.1f}',
                     'two throws, two bags, the plot; target <= 10 s'))
    load = os.getloadavg()[0]
    print(f'AGRO sim node benchmark: {os.cpu_count()} CPUs, load average {load:.1f} at the end')
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(r[1]) for r in rows)
    for name, value, note in rows:
        print(f'{name:<{w0}}  {value:>{w1}}  {note}')


if __name__ == '__main__':
    from results import run_recorded
    sys.exit(run_recorded('bench_sim_node', main))
