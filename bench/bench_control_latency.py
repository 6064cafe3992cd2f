#!/usr/bin/env python3
"""Latency of the controller path: IMU message in -> wheel command out.

For each executor (rclpy SingleThreadedExecutor, rclpy.experimental.EventsExecutor), each
layout (all nodes in one process; each node in its own process) and each IMU rate, a source
node publishes sensor_msgs/Imu samples at the rate (zero specific force, so the mode manager
detects a fall and the attitude controller answers every sample) and timestamps each one;
the latency of a sample is the time until the wheel command stamped with it comes back.
Beside it, in the same run and layout, the floor: a bare node whose IMU callback publishes a
WheelCommand at once (the same publish -> callback -> publish -> callback round trip with no
work in the middle). Prints p50/p99 [us], dropped samples (no answer) and the ratios to the
floor. The path 'signed' is the controller with a robot key (agro_common.signing: /mode and
every command signed, the mode manager's /mode verified by the controller); its ratio to the
unsigned controller of the same run is the cost of signing. No asserts.

    eval "$(./agro env)" && . install/local_setup.bash
    python bench/bench_control_latency.py [--seconds 3] [--rates 200 500]

Run it under ``./agro`` conventions (its own ROS_DOMAIN_ID if other runs share the machine).
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from typing import Optional

import numpy as np

from bench_util import stop_processes

WARMUP_S = 0.5       # samples before measuring (discovery, FREEFALL detection, JIT-ish warm-up)
GRACE_S = 0.3        # wait for late answers after the last sample
DISCOVERY_S = 10.0   # give up waiting for the graph after this long


def make_executor(kind: str, context):
    import rclpy.executors
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    return rclpy.executors.SingleThreadedExecutor(context=context)


def make_nodes(path: str, context, names: Optional[list[str]] = None) -> list:
    """Return the nodes under test.

    'floor' (echo), 'controller' (mode_manager + controller) or 'signed' (the same with the
    robot key of ``$AGRO_KEY_FILE``).
    """
    if path == 'floor':
        return [Echo(context)]
    from rclpy.parameter import Parameter

    from agro_bringup.param_files import robot_overrides
    from agro_common import signing
    from agro_control.attitude_controller import AttitudeController
    from agro_control.mode_manager import ModeManager
    key = [Parameter('key_file', value=signing.default_key_path())] if path == 'signed' \
        else []
    nodes = []
    if names is None or 'mode_manager' in names:
        # armed through the arm service
        nodes.append(ModeManager(context=context, parameter_overrides=robot_overrides() + [
            Parameter('allow_unsigned_arm', value=True)] + key))
    if names is None or 'attitude_controller' in names:
        nodes.append(AttitudeController(context=context,
                                        parameter_overrides=robot_overrides() + key))
    from rclpy.logging import LoggingSeverity
    for n in nodes:   # the end of each run is an IMU silence: keep the table readable
        n.get_logger().set_level(LoggingSeverity.ERROR)
    return nodes


class Echo:
    """The floor: IMU in, WheelCommand with the same stamp out, nothing in between."""

    def __new__(cls, context):
        from agro_msgs.msg import WheelCommand
        from rclpy.node import Node
        from sensor_msgs.msg import Imu

        from agro_common import interfaces as ifc
        node = Node('bench_echo', context=context)
        pub = node.create_publisher(WheelCommand, ifc.WHEEL_COMMAND_TOPIC, ifc.COMMAND_QOS)

        def on_imu(msg):
            out = WheelCommand()
            out.header.stamp = msg.header.stamp
            pub.publish(out)

        node.create_subscription(Imu, ifc.IMU_TOPIC, on_imu, ifc.SENSOR_QOS)
        return node


def child_main(path: str, names: list[str], executor_kind: str) -> None:
    """Return a separate process running some of the nodes under test until terminated."""
    import rclpy
    import rclpy.context
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    nodes = make_nodes(path, ctx, names)
    ex = make_executor(executor_kind, ctx)
    for n in nodes:
        ex.add_node(n)
    try:
        while ctx.ok():   # (EventsExecutor.spin() delivered nothing in a child process)
            ex.spin_once(timeout_sec=0.1)
    except Exception:  # noqa: BLE001 - terminated by the parent
        pass
    finally:
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)


def arm(source, ex) -> None:
    """Arm the mode manager through its service.

    One sample at rest first: arming needs a live IMU.
    """
    from sensor_msgs.msg import Imu
    from std_srvs.srv import SetBool

    from agro_common import interfaces as ifc
    from agro_common.robot_model import STANDARD_GRAVITY_M_S2
    client = source.create_client(SetBool, ifc.ARM_SERVICE)
    pub = source.create_publisher(Imu, ifc.IMU_TOPIC, ifc.SENSOR_QOS)
    rest = Imu()
    rest.orientation.w = 1.0
    rest.linear_acceleration.z = STANDARD_GRAVITY_M_S2
    deadline = time.monotonic() + DISCOVERY_S
    while not client.service_is_ready() and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
    pub.publish(rest)
    future = client.call_async(SetBool.Request(data=True))
    while not future.done() and time.monotonic() < deadline:
        pub.publish(rest)
        ex.spin_once(timeout_sec=0.005)


def measure(path: str, layout: str, executor_kind: str, rate_hz: float,
            seconds: float) -> tuple[np.ndarray, int, int]:
    """Run one configuration. Returns (latencies [us], samples sent, dropped)."""
    import rclpy
    import rclpy.context
    from agro_msgs.msg import WheelCommand
    from sensor_msgs.msg import Imu

    from agro_common import interfaces as ifc
    from agro_control.msg_conv import stamp_ns, time_from_ns

    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    children: list[subprocess.Popen] = []
    nodes = []
    if layout == 'one process':
        nodes = make_nodes(path, ctx)
    else:
        names = ['echo'] if path == 'floor' else ['mode_manager', 'attitude_controller']
        # (children inherit $AGRO_KEY_FILE)
        for name in names:
            children.append(subprocess.Popen(
                [sys.executable, os.path.abspath(__file__), '--child', path, name,
                 '--executor', executor_kind], stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL))
    source = rclpy.create_node('bench_source', context=ctx)
    imu_pub = source.create_publisher(Imu, ifc.IMU_TOPIC, ifc.SENSOR_QOS)
    sent: dict[int, int] = {}
    latency_ns: dict[int, int] = {}

    def on_wheels(msg: WheelCommand) -> None:
        now = time.perf_counter_ns()
        key = stamp_ns(msg.header.stamp)
        if key in sent and key not in latency_ns:
            latency_ns[key] = now - sent[key]

    source.create_subscription(WheelCommand, ifc.WHEEL_COMMAND_TOPIC, on_wheels,
                               ifc.COMMAND_QOS)
    ex = make_executor(executor_kind, ctx)
    for n in nodes + [source]:
        ex.add_node(n)

    expected_subs = 1 if path == 'floor' else 2
    deadline = time.monotonic() + DISCOVERY_S
    while time.monotonic() < deadline and (
            imu_pub.get_subscription_count() < expected_subs
            or source.count_publishers(ifc.WHEEL_COMMAND_TOPIC) < 1):
        ex.spin_once(timeout_sec=0.05)

    if path != 'floor':
        arm(source, ex)
    period_ns = int(round(1e9 / rate_hz))
    n_warm = int(WARMUP_S * rate_hz)
    n_total = n_warm + int(seconds * rate_hz)
    count = [0]
    msg = Imu()
    msg.header.frame_id = ifc.IMU_FRAME
    msg.orientation.w = 1.0
    measured: list[int] = []

    def tick() -> None:
        k = count[0]
        if k >= n_total:
            return
        count[0] += 1
        ns = 1_000_000_000 + k * period_ns
        msg.header.stamp = time_from_ns(ns)
        if k >= n_warm:
            measured.append(ns)
        sent[ns] = time.perf_counter_ns()
        imu_pub.publish(msg)

    timer = source.create_timer(period_ns * 1e-9, tick)
    end = None
    while True:
        ex.spin_once(timeout_sec=0.01)
        if count[0] >= n_total:
            end = end or time.monotonic() + GRACE_S
            if time.monotonic() > end:
                break
    source.destroy_timer(timer)
    lat = np.array([latency_ns[k] for k in measured if k in latency_ns], dtype=float) / 1e3
    dropped = sum(1 for k in measured if k not in latency_ns)
    ex.shutdown()
    for n in nodes + [source]:
        n.destroy_node()
    rclpy.try_shutdown(context=ctx)
    stop_processes(children)
    return lat, len(measured), dropped


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--seconds', type=float, default=3.0, help='measured seconds per case')
    ap.add_argument('--rates', type=float, nargs='+', default=[200.0, 500.0])
    ap.add_argument('--executors', nargs='+', default=['single', 'events'],
                    choices=['single', 'events'])
    ap.add_argument('--layouts', nargs='+', default=['one', 'multi'], choices=['one', 'multi'])
    ap.add_argument('--child', nargs=2, metavar=('PATH', 'NODE'), help=argparse.SUPPRESS)
    ap.add_argument('--executor', default='single', help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child_main(args.child[0], [args.child[1]], args.executor)
        return
    import tempfile

    from agro_common import signing
    tmp = tempfile.mkdtemp(prefix='bench_key_')
    os.environ[signing.KEY_FILE_ENV] = signing.write_key(os.path.join(tmp, 'robot.key'))

    layouts = {'one': 'one process', 'multi': 'own processes'}
    header = (f'{"layout":<14} {"executor":<9} {"rate":>5} {"path":<11} {"p50 us":>8} '
              f'{"p99 us":>8} {"sent":>6} {"dropped":>7} {"p50/floor":>9} {"p99/floor":>9}')
    print(header)
    print('-' * len(header))
    for layout in args.layouts:
        for executor in args.executors:
            for rate in args.rates:
                floor = unsigned = None
                for path in ('floor', 'controller', 'signed'):
                    lat, sent, dropped = measure(path, layouts[layout], executor, rate,
                                                 args.seconds)
                    if lat.size:
                        p50, p99 = np.percentile(lat, 50), np.percentile(lat, 99)
                    else:
                        p50 = p99 = float('nan')
                    if path == 'floor':
                        floor = (p50, p99)
                        ratio = ''
                    else:
                        ratio = f'{p50 / floor[0]:>9.2f} {p99 / floor[1]:>9.2f}'
                    if path == 'controller':
                        unsigned = (p50, p99)
                    elif path == 'signed':
                        ratio += f'  signed/unsigned p50 {p50 / unsigned[0]:.2f} p99 ' \
                            f'{p99 / unsigned[1]:.2f}'
                    print(f'{layouts[layout]:<14} {executor:<9} {rate:>5.0f} {path:<11} '
                          f'{p50:>8.0f} {p99:>8.0f} {sent:>6} {dropped:>7} {ratio}',
                          flush=True)


if __name__ == '__main__':
    from results import run_recorded
    sys.exit(run_recorded('bench_control_latency', main, skip_if=('--child',)))
