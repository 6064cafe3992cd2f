#!/usr/bin/env python3
"""Peak memory of ``agro report`` against the length of the bag.

A 30 min bag vs a 3 min one.

Writes two bags as the recorder does (200 Hz IMU and 200 Hz wheel commands, files split
every 10 s; chunks of 1 MiB, larger than the recorder's 0.5 s flushes make them), each a
robot session at rest with one throw at its very end (so the report streams through the
whole bag), then runs ``agro report BAG --json`` on each
in a fresh Python process and prints that process's peak resident memory (ru_maxrss), the
wall time, and the ratio of the long bag's peak to the short one's. Memory that does not
grow with the bag gives a ratio near 1. No asserts.

    eval "$(./agro env)" && . install/local_setup.bash   # in the repository
    python bench/bench_report_memory.py [--short-min 3] [--long-min 30]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

IMU_RATE_HZ = 200.0
G = 9.80665

CHILD = r"""
import resource, sys
from agro_bringup.cli import main
rc = main(['report', sys.argv[1], '--json'])
print('MAXRSS_KIB', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr)
sys.exit(rc)
"""


def write_session(path: str, minutes: float) -> tuple[int, float]:
    """Return a session bag with a throw in its last 2 s.

    As (messages, release time from start [s]).
    """
    from agro_msgs.msg import WheelCommand
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu

    from agro_bringup.bag import BagWriter
    from agro_common.interfaces import COMMAND_QOS, SENSOR_QOS
    from agro_control.msg_conv import time_from_ns

    n = int(minutes * 60.0 * IMU_RATE_HZ)
    period_ns = int(1e9 / IMU_RATE_HZ)
    release_k = n - int(2.0 * IMU_RATE_HZ)
    touchdown_k = release_k + int(0.4 * IMU_RATE_HZ)
    imu, cmd = Imu(), WheelCommand()
    imu.header.frame_id = 'imu_link'
    imu.orientation.w = 1.0
    start_ns = 1_700_000_000_000_000_000          # a robot's clock: epoch time
    with BagWriter(path, max_file_duration_s=10.0) as bag:
        bag.add_topic('/imu/data', 'sensor_msgs/msg/Imu', [SENSOR_QOS])
        bag.add_topic('/wheels/command', 'agro_msgs/msg/WheelCommand', [COMMAND_QOS])
        for k in range(n):
            t_ns = start_ns + k * period_ns
            imu.header.stamp = time_from_ns(t_ns)
            if release_k <= k < touchdown_k:
                imu.linear_acceleration.z = 0.02 * G
            elif touchdown_k <= k < touchdown_k + 3:
                imu.linear_acceleration.z = 8.0 * G
            else:
                imu.linear_acceleration.z = G + 1e-3 * (k % 100)
            bag.write('/imu/data', serialize_message(imu), t_ns)
            cmd.header.stamp = imu.header.stamp
            cmd.setpoint[0] = float(k % 7)
            bag.write('/wheels/command', serialize_message(cmd), t_ns + 300_000)
    return 2 * n, release_k / IMU_RATE_HZ


def report(path: str) -> tuple[float, float, dict]:
    """(peak RSS MiB, wall s, figures) of `agro report path --json` in its own process."""
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, '-c', CHILD, path], capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f'agro report failed: {r.stderr.strip()}')
    kib = next(int(line.split()[1]) for line in r.stderr.splitlines()
               if line.startswith('MAXRSS_KIB'))
    return kib / 1024.0, seconds, json.loads(r.stdout)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--short-min', type=float, default=3.0, help='the baseline bag [min]')
    ap.add_argument('--long-min', type=float, default=30.0, help='the long bag [min]')
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for minutes in (args.short_min, args.long_min):
            path = os.path.join(tmp, f'session_{minutes:g}min')
            count, release_s = write_session(path, minutes)
            size_mib = sum(os.path.getsize(os.path.join(path, f))
                           for f in os.listdir(path)) / 2 ** 20
            files = sum(1 for f in os.listdir(path) if f.endswith('.mcap'))
            peak, seconds, figs = report(path)
            assert abs(figs['release_time_s'] - release_s) < 0.01, (figs, release_s)
            rows.append((minutes, count, size_mib, files, peak, seconds))
    print(f'{"bag":>8} {"messages":>10} {"MiB on disk":>12} {"files":>6} '
          f'{"peak RSS MiB":>13} {"wall s":>8}')
    for minutes, count, size_mib, files, peak, seconds in rows:
        print(f'{minutes:>6g} m {count:>10} {size_mib:>12.1f} {files:>6} {peak:>13.1f} '
              f'{seconds:>8.1f}')
    ratio = rows[1][4] / rows[0][4]
    print(f'peak memory {args.long_min:g} min / {args.short_min:g} min: {ratio:.3f} '
          f'(bag {rows[1][2] / rows[0][2]:.1f} x longer on disk)')


if __name__ == '__main__':
    from results import run_recorded
    sys.exit(run_recorded('bench_report_memory', main))
