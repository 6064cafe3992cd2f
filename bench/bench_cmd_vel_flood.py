#!/usr/bin/env python3
"""A /cmd_vel flood against the IMU path, with the graph in separate processes.

The mode manager and the attitude controller run as their own processes, started like the
launch file starts them (their executables, ``--params-file`` robot.yaml and their own
file). This process is the IMU (sensor_msgs/Imu at ``--rate`` Hz, at rest, so the robot is
on the ground and every sample goes IMU -> mode manager -> set-point -> controller -> wheel
command) and arms the robot through ``arm``; a third process floods ``cmd_vel`` at
``--flood-hz`` (1 kHz). Two runs of ``--seconds`` each, in this order: without the flood
(the baseline) and with it. Prints, per run, the IMU-to-wheel-command latency p50/p99 [us],
samples without an answer, the FAULTs seen on ``mode`` (target 0: a FAULT is spurious
unless this process itself left a gap longer than the IMU timeout, so the largest gap
between two published samples is printed beside it), then the p99 ratio flood / baseline
(target <= 2). No asserts.

    eval "$(./agro env)" && . install/local_setup.bash
    ROS_DOMAIN_ID=<free id> python bench/bench_cmd_vel_flood.py [--seconds 60]
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

import numpy as np

from bench_util import stop_processes

DISCOVERY_S = 15.0
GRACE_S = 0.3


def flood_main(rate_hz: float) -> None:
    """Return the flooding process: Twist (vx 0.5 m/s) at ``rate_hz`` until terminated."""
    import rclpy
    from geometry_msgs.msg import Twist
    from agro_common import interfaces as ifc
    rclpy.init()
    node = rclpy.create_node('bench_flood')
    pub = node.create_publisher(Twist, ifc.CMD_VEL_TOPIC, ifc.LATEST_QOS)
    msg = Twist()
    msg.linear.x = 0.5
    period = 1.0 / rate_hz
    nxt = time.perf_counter()
    try:
        while rclpy.ok():
            pub.publish(msg)
            nxt += period
            delay = nxt - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            else:
                nxt = time.perf_counter()
    except (KeyboardInterrupt, Exception):   # noqa: BLE001 - terminated by the parent
        pass
    finally:
        rclpy.try_shutdown()


def node_command(name: str) -> list[str]:
    """Return the command line the launch file uses for one control node."""
    from ament_index_python.packages import get_package_prefix
    from agro_bringup.graph import ALL_NODES, config_files
    spec = ALL_NODES[name]
    exe = os.path.join(get_package_prefix(spec.package), 'lib', spec.package, spec.executable)
    args = [exe, '--ros-args', '-r', f'__node:={spec.name}']
    for path in config_files(spec):
        args += ['--params-file', path]
    if name == 'mode_manager':   # the simulator graph's plain arm service
        args += ['-p', 'allow_unsigned_arm:=true']
    return args + ['--log-level', 'warn']


def run(seconds: float, rate_hz: float, flood_hz: float) -> dict:
    import rclpy
    import rclpy.context
    from agro_msgs.msg import Mode, WheelCommand
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import Imu
    from std_srvs.srv import SetBool

    from agro_common import interfaces as ifc
    from agro_control.msg_conv import stamp_ns, time_from_ns
    from agro_common.robot_model import STANDARD_GRAVITY_M_S2

    children = [subprocess.Popen(node_command(n), stdout=subprocess.DEVNULL,
                                 stderr=subprocess.DEVNULL)
                for n in ('mode_manager', 'attitude_controller')]
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('bench_imu', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    imu_pub = node.create_publisher(Imu, ifc.IMU_TOPIC, ifc.SENSOR_QOS)
    sent: dict[int, int] = {}
    latency: dict[int, int] = {}
    faults: list[str] = []
    modes: list[Mode] = []

    def on_wheels(msg: WheelCommand) -> None:
        now = time.perf_counter_ns()
        key = stamp_ns(msg.header.stamp)
        if key in sent and key not in latency:
            latency[key] = now - sent[key]

    def on_mode(msg: Mode) -> None:
        if msg.state == Mode.FAULT and (not modes or modes[-1].state != Mode.FAULT):
            faults.append(msg.reason)
        modes.append(msg)

    node.create_subscription(WheelCommand, ifc.WHEEL_COMMAND_TOPIC, on_wheels, ifc.COMMAND_QOS)
    node.create_subscription(Mode, ifc.MODE_TOPIC, on_mode, ifc.LATCHED_QOS)
    arm = node.create_client(SetBool, ifc.ARM_SERVICE)
    msg = Imu()
    msg.header.frame_id = ifc.IMU_FRAME
    msg.orientation.w = 1.0
    msg.linear_acceleration.z = STANDARD_GRAVITY_M_S2
    period_ns = int(round(1e9 / rate_hz))
    k = [0]
    measuring = [False]
    last_pub = [None]
    gaps: list[float] = []

    def tick() -> None:
        now = time.perf_counter()
        if measuring[0] and last_pub[0] is not None:
            gaps.append(now - last_pub[0])
        last_pub[0] = now
        k[0] += 1
        ns = 1_000_000_000 + k[0] * period_ns
        msg.header.stamp = time_from_ns(ns)
        if measuring[0]:
            sent[ns] = time.perf_counter_ns()
        imu_pub.publish(msg)

    node.create_timer(period_ns * 1e-9, tick)
    deadline = time.monotonic() + DISCOVERY_S
    while time.monotonic() < deadline and not (
            imu_pub.get_subscription_count() >= 2 and arm.service_is_ready()
            and node.count_publishers(ifc.WHEEL_COMMAND_TOPIC) >= 1 and modes):
        ex.spin_once(timeout_sec=0.05)
    future = arm.call_async(SetBool.Request(data=True))
    ex.spin_until_future_complete(future, timeout_sec=5.0)
    armed = future.done() and future.result().success
    flood = None
    if flood_hz > 0:
        flood = subprocess.Popen([sys.executable, os.path.abspath(__file__), '--flood-child',
                                  str(flood_hz)], stdout=subprocess.DEVNULL,
                                 stderr=subprocess.DEVNULL)
    t_warm = time.monotonic() + 1.0   # the flood process discovered, the graph warm
    while time.monotonic() < t_warm:
        ex.spin_once(timeout_sec=0.01)
    faults.clear()
    measuring[0] = True
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        ex.spin_once(timeout_sec=0.01)
    measuring[0] = False
    t_grace = time.monotonic() + GRACE_S
    while time.monotonic() < t_grace:
        ex.spin_once(timeout_sec=0.01)
    stop_processes([flood] + children)
    ex.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)
    lat = np.array([latency[s] for s in sent if s in latency], dtype=float) / 1e3
    return {'armed': armed, 'sent': len(sent), 'answered': lat.size, 'latency_us': lat,
            'faults': list(faults), 'max_gap_ms': 1e3 * max(gaps, default=float('nan'))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--seconds', type=float, default=60.0, help='measured seconds per run')
    ap.add_argument('--rate', type=float, default=200.0, help='IMU rate [Hz]')
    ap.add_argument('--flood-hz', type=float, default=1000.0, help='cmd_vel rate [Hz]')
    ap.add_argument('--flood-child', type=float, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.flood_child:
        flood_main(args.flood_child)
        return
    results = {}
    print(f'{"run":<16} {"armed":>5} {"sent":>6} {"no answer":>9} {"p50 us":>8} '
          f'{"p99 us":>8} {"FAULTs":>6} {"IMU gap ms":>10}')
    for name, flood_hz in (('no flood', 0.0), (f'flood {args.flood_hz:.0f} Hz', args.flood_hz)):
        r = run(args.seconds, args.rate, flood_hz)
        lat = r['latency_us']
        p50, p99 = (np.percentile(lat, 50), np.percentile(lat, 99)) if lat.size else \
            (float('nan'),) * 2
        results[name] = p99
        print(f'{name:<16} {str(r["armed"]):>5} {r["sent"]:>6} {r["sent"] - r["answered"]:>9} '
              f'{p50:>8.0f} {p99:>8.0f} {len(r["faults"]):>6} {r["max_gap_ms"]:>10.1f}',
              flush=True)
        for reason in r['faults']:
            print(f'    FAULT: {reason}')
    base, flood = results.values()
    print(f'p99 ratio flood / no flood: {flood / base:.2f} (target <= 2)')


if __name__ == '__main__':
    from results import run_recorded
    sys.exit(run_recorded('bench_cmd_vel_flood', main, skip_if=('--flood-child',)))
