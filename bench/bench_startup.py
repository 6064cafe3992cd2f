#!/usr/bin/env python3
r"""Each node's start-up time: from process start to its publishers up, with warm caches.

Every node of the graph table is started as the launch file starts it (its installed
executable, ``--ros-args`` from :func:`agro_bringup.graph.ros_arguments`); a probe node in
this process polls the ROS graph until the node has a publisher of its own (beyond
``/rosout`` and ``/parameter_events``; the recorder, which publishes nothing: a
subscription) and takes the time since ``Popen``. One start per node first warms the
caches (files, numba's on-disk kernels), then ``--runs`` rounds of one start per node are
timed (round robin, so a change of the machine's load hits every node). The baseline,
timed the same way in the same rounds: a bare rclpy node with one publisher (``python
-c``), so the ratio says what AGRO's imports and set-up add on this machine at its
current load. The drivers run without their devices (they publish while they look for
the port). No asserts; writes docs/results/startup.md.

    eval "$(./agro env)"
    ROS_DOMAIN_ID=<free id> ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST \
        python bench/bench_startup.py [--runs 3] [--nodes sim,attitude_controller]
"""
from __future__ import annotations

import argparse
import datetime
import os
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench_util import stop_processes

REPO = Path(__file__).resolve().parent.parent
RESULTS = REPO / 'docs' / 'results' / 'startup.md'
OWN_TOPICS_IGNORED = {'/rosout', '/parameter_events'}
SUBSCRIBE_ONLY = {'recorder'}
"""Nodes ready when their subscriptions are up (they publish nothing of their own)."""
BASELINE = ('import rclpy; from std_msgs.msg import Empty; rclpy.init(); '
            "n = rclpy.create_node('agro_startup_baseline'); "
            "n.create_publisher(Empty, 'agro_startup_baseline', 1); rclpy.spin(n)")


def time_to_ready(cmd: list[str], name: str, probe, timeout_s: float, cwd: str) -> float:
    """Seconds from starting ``cmd`` to node ``name`` having a publisher of its own.

    Or, for a node that publishes nothing of its own (the recorder), a subscription.
    """
    query = probe.get_subscriber_names_and_types_by_node if name in SUBSCRIBE_ONLY else \
        probe.get_publisher_names_and_types_by_node
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, stdin=subprocess.DEVNULL)
    try:
        while time.monotonic() - t0 < timeout_s:
            if proc.poll() is not None:
                err = proc.stderr.read().decode(errors='replace').strip().splitlines()
                raise RuntimeError(f'{name} exited {proc.returncode}: {err[-1:]}')
            try:
                topics = {t for t, _ in query(name, '/')}
            except Exception:   # noqa: BLE001 - the node is not in the graph yet
                topics = set()
            if topics - OWN_TOPICS_IGNORED:
                return time.monotonic() - t0
            time.sleep(0.005)
        raise RuntimeError(f'{name}: no publisher within {timeout_s} s')
    finally:
        stop_processes([proc], timeout_s=30.0)


def with_output(cmd: list[str], key: str, work: str, run: object) -> list[str]:
    """Return ``cmd``; the recorder's with its own bag folder per run (it refuses an old one)."""
    if key != 'recorder':
        return cmd
    return cmd + ['-p', f'output:={os.path.join(work, f"bag_{run}")}']


def main() -> int:
    import rclpy
    from rclpy.context import Context

    from agro_bringup import graph

    nodes = [n for n in graph.ALL_NODES if n != 'odrive_rear']   # the same executable twice
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--runs', type=int, default=3, help='timed starts per node (default 3)')
    ap.add_argument('--nodes', default=','.join(nodes),
                    help='comma-separated node names of the graph table (default: all)')
    ap.add_argument('--timeout', type=float, default=120.0, help='per start [s]')
    ap.add_argument('--no-write', action='store_true', help=f'do not write {RESULTS}')
    args = ap.parse_args()
    chosen = [n.strip() for n in args.nodes.split(',') if n.strip()]
    unknown = [n for n in chosen if n not in graph.ALL_NODES]
    if unknown or args.runs < 1:
        ap.error(f'unknown node(s) {unknown} (known: {", ".join(graph.ALL_NODES)})'
                 if unknown else '--runs must be at least 1')

    from ament_index_python.packages import get_package_prefix

    context = Context()
    rclpy.init(context=context)
    probe = rclpy.create_node('agro_startup_probe', context=context)
    work = tempfile.mkdtemp(prefix='agro_startup_')
    commands = {'baseline': [sys.executable, '-c', BASELINE]}
    names = {'baseline': 'agro_startup_baseline'}
    for n in chosen:
        spec = graph.ALL_NODES[n]
        exe = os.path.join(get_package_prefix(spec.package), 'lib', spec.package,
                           spec.executable)
        commands[n], names[n] = [exe] + graph.ros_arguments(spec), n
    times: dict[str, list[float]] = {}
    try:
        for key, cmd in list(commands.items()):     # warm-up, one start each
            try:
                time_to_ready(with_output(cmd, key, work, 'warm'), names[key], probe,
                              args.timeout, work)
                times[key] = []
            except RuntimeError as exc:
                print(f'{key}: {exc}', file=sys.stderr)
        for i in range(args.runs):       # round robin: a change of load hits every node
            for key in times:
                times[key].append(time_to_ready(with_output(commands[key], key, work, i),
                                                names[key], probe, args.timeout, work))
        for key, t in times.items():
            print(f'{key:22s} median {statistics.median(t):6.2f} s  '
                  f'min {min(t):6.2f}  max {max(t):6.2f}', flush=True)
    finally:
        probe.destroy_node()
        context.try_shutdown()

    base = statistics.median(times['baseline']) if times.get('baseline') else float('nan')
    load = os.getloadavg()
    rows = ['| node | median [s] | min [s] | max [s] | median / bare rclpy node |',
            '|---|---|---|---|---|']
    for key, t in times.items():
        rows.append(f'| `{key}` | {statistics.median(t):.2f} | {min(t):.2f} | {max(t):.2f} '
                    f'| {statistics.median(t) / base:.1f} |')
    print('\n'.join(rows))
    if not args.no_write:
        command = 'python bench/bench_startup.py ' + ' '.join(
            shlex.quote(a) for a in sys.argv[1:])
        now = datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')
        RESULTS.parent.mkdir(parents=True, exist_ok=True)
        RESULTS.write_text(
            '# Node start-up times\n\n'
            "From process start to the node's first own publisher in the ROS graph, warm "
            'caches, each node started as the launch file starts it; `baseline` is a bare '
            'rclpy node with one publisher, timed the same way in the same run. Written by '
            '`bench/bench_startup.py`.\n\n'
            f'- date: {now}\n- load average: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} '
            f'({os.cpu_count()} cores)\n- command: `{command.strip()}`\n'
            f'- timed starts per node: {args.runs}\n\n' + '\n'.join(rows) + '\n')
        print(f'wrote {RESULTS.relative_to(REPO)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
