#!/usr/bin/env python3
"""Memory of reading a long bag: BagReader.messages() streams, against holding every row.

Writes a bag of ``--minutes`` of 200 Hz IMU plus 200 Hz wheel commands (a long robot
session, not a throw) into a temporary directory, then measures the peak Python heap
(tracemalloc) of two ways through it, in the same run:

- ``stream``: iterate ``BagReader.messages()`` and count (what ``agro report`` and
  ``decoded()`` do);
- ``hold all``: the same messages kept in a list, the floor of any reader that sorts the
  whole bag in memory (what BagReader did before it streamed).

The bag is split into 10 s files as the recorder writes it.

Prints the bag size, both peaks, their ratio, and messages/s of the streaming pass. No
asserts.

    eval "$(./agro env)" && . install/local_setup.bash   # from the repository root
    python bench/bench_bag_read.py [--minutes 10]
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import tracemalloc

IMU_RATE_HZ = 200.0


def write_bag(path: str, minutes: float) -> int:
    """Write a bag of IMU and wheel-command messages; return the message count."""
    from agro_msgs.msg import WheelCommand
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu

    from agro_bringup.bag import BagWriter
    from agro_common.interfaces import COMMAND_QOS, SENSOR_QOS
    from agro_control.msg_conv import time_from_ns

    n = int(minutes * 60.0 * IMU_RATE_HZ)
    period_ns = int(1e9 / IMU_RATE_HZ)
    imu, cmd = Imu(), WheelCommand()
    imu.header.frame_id = 'imu_link'
    with BagWriter(path, max_file_duration_s=10.0) as bag:
        bag.add_topic('/imu/data', 'sensor_msgs/msg/Imu', [SENSOR_QOS])
        bag.add_topic('/wheels/command', 'agro_msgs/msg/WheelCommand', [COMMAND_QOS])
        for k in range(n):
            t_ns = 1_000_000_000 + k * period_ns
            imu.header.stamp = time_from_ns(t_ns)
            imu.linear_acceleration.z = 9.8 + 1e-3 * (k % 100)
            bag.write('/imu/data', serialize_message(imu), t_ns)
            cmd.header.stamp = imu.header.stamp
            cmd.setpoint[0] = float(k % 7)
            bag.write('/wheels/command', serialize_message(cmd), t_ns + 300_000)
            if k % 2000 == 0:
                bag.flush()
    return 2 * n


def peak_mib(fn) -> tuple[float, float, int]:
    """(peak heap MiB above the start, seconds, result) of ``fn()``."""
    tracemalloc.start()
    base, _ = tracemalloc.get_traced_memory()
    t0 = time.perf_counter()
    result = fn()
    seconds = time.perf_counter() - t0
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return (peak - base) / 2 ** 20, seconds, result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--minutes', type=float, default=10.0, help='length of the session')
    args = ap.parse_args()
    from agro_bringup.bag import BagReader

    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, 'session')
        count = write_bag(path, args.minutes)
        size_mib = sum(os.path.getsize(os.path.join(path, f))
                       for f in os.listdir(path)) / 2 ** 20
        reader = BagReader(path)

        def stream() -> int:
            return sum(1 for _ in reader.messages())

        def hold_all() -> int:
            return len(list(reader.messages()))

        stream_mib, stream_s, n_stream = peak_mib(stream)
        hold_mib, _, n_hold = peak_mib(hold_all)
    assert n_stream == n_hold == count, (n_stream, n_hold, count)
    print(f'bag: {args.minutes:g} min at {IMU_RATE_HZ:.0f} Hz, {count} messages, '
          f'{size_mib:.1f} MiB on disk')
    print(f'{"way":<10} {"peak heap MiB":>14}')
    print(f'{"stream":<10} {stream_mib:>14.1f}')
    print(f'{"hold all":<10} {hold_mib:>14.1f}')
    print(f'stream / hold all: {stream_mib / hold_mib:.4f}   '
          f'streaming pass: {count / stream_s:,.0f} messages/s (under tracemalloc)')


if __name__ == '__main__':
    from results import run_recorded
    sys.exit(run_recorded('bench_bag_read', main))
