#!/usr/bin/env python3
"""Throughput of the UM7 stream parser (agro_drivers.um7.codec).

Builds a long byte stream of realistic UM7 broadcasts, one sample = a batch of all
processed data (12 registers from 97, 55 bytes), a quaternion batch (3 registers from 109,
19 bytes) and an Euler batch (5 registers from 112, 27 bytes), and times with
time.perf_counter:

* ``parse``: Um7Parser.feed over the stream in serial-read-sized chunks (framing,
  checksums, packet objects);
* ``parse+decode``: the same plus decode_data of every packet (floats and scales), i.e.
  what the driver's worker thread does per packet;
* ``+core``: the same plus Um7Core.update (frames, finite checks, orientation freshness),
  what the node's executor adds before building messages (the count is IMU samples);
* baselines measured in the same run over the same stream: ``find snp`` (a bare
  bytes.find loop that only locates each 'snp', the cost of looking at the stream at all),
  and ``struct floor`` (struct.unpack_from of each packet's payload at known offsets, with
  no searching or checking).

Prints packets/s for each and the ratios against the baselines, and the margin over the
sensor's 255 Hz maximum broadcast rate (3 packets per sample). No asserts.

    eval "$(./agro env)" && . install/local_setup.bash    # from the repository root
    python bench/bench_um7_parser.py [--samples 100000] [--chunk 512] [--repeat 3]
"""
from __future__ import annotations

import argparse
import math
import random
import struct
import sys
import time
from typing import Callable

from agro_common import rotations as rot

from agro_drivers.um7 import codec
from agro_drivers.um7.core import AccelUnitCheck, Um7Core

SENSOR_MAX_RATE_HZ = codec.MAX_RATE_HZ   # COM_RATES fields are uint8 Hz (DS p52)
PACKETS_PER_SAMPLE = 3


def build_stream(samples: int, seed: int = 1) -> tuple[bytes, list[tuple[int, int, int]]]:
    """Return the stream and (offset, address, length) of every packet in it."""
    rng = random.Random(seed)
    parts: list[bytes] = []
    index: list[tuple[int, int, int]] = []
    pos = 0
    for k in range(samples):
        t = k / 200.0
        gyro = [rng.gauss(0.0, 20.0) for _ in range(3)]
        accel = [rng.gauss(0.0, 0.05), rng.gauss(0.0, 0.05), -1.0 + rng.gauss(0.0, 0.05)]
        mag = [rng.gauss(0.0, 0.3) for _ in range(3)]
        proc = struct.pack('>12f', *gyro, t, *accel, t, *mag, t)
        q = rot.quat_wxyz_from_xyzw(rot.quat_xyzw_from_rpy(0.1 * math.sin(t), 0.2 * math.cos(t),
                                                           t % math.pi))   # wire order A..D
        quat = struct.pack('>4hf', *(int(c * codec.QUATERNION_LSB) for c in q), t)
        k = codec.EULER_ANGLE_LSB_PER_DEG
        r = codec.EULER_RATE_LSB_PER_DEG_S_DATASHEET
        eul = struct.pack('>hhhhhhhhf', int(10 * k), int(-5 * k), int(170 * k), 0,
                          int(r * gyro[0]), int(r * gyro[1]), int(r * gyro[2]), 0, t)
        for address, data in ((97, proc), (109, quat), (112, eul)):
            pkt = codec.encode_packet(address, data, batch=True)
            parts.append(pkt)
            index.append((pos, address, len(pkt)))
            pos += len(pkt)
    return b''.join(parts), index


def best_of(repeat: int, fn: Callable[[], int]) -> tuple[float, int]:
    """Fastest wall time [s] of ``repeat`` runs and the count the function returned."""
    best = math.inf
    count = 0
    for _ in range(repeat):
        t0 = time.perf_counter()
        count = fn()
        best = min(best, time.perf_counter() - t0)
    return best, count


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--samples', type=int, default=100000, help='sensor samples (x3 packets)')
    ap.add_argument('--chunk', type=int, default=512, help='bytes per feed() (one read)')
    ap.add_argument('--repeat', type=int, default=3, help='runs per measurement (best kept)')
    args = ap.parse_args()
    stream, index = build_stream(args.samples)
    chunks = [stream[i:i + args.chunk] for i in range(0, len(stream), args.chunk)]
    n_packets = len(index)

    def parse() -> int:
        parser = codec.Um7Parser()
        return sum(len(parser.feed(c)) for c in chunks)

    def parse_decode() -> int:
        parser = codec.Um7Parser()
        decode = codec.decode_data
        n = 0
        for c in chunks:
            for pkt in parser.feed(c):
                if decode(pkt) is not None:
                    n += 1
        return n

    def parse_decode_core() -> int:
        parser = codec.Um7Parser()
        decode = codec.decode_data
        core = Um7Core(codec.FrameConverter(), 'g', 0.1, AccelUnitCheck(0.0, 1.5, 'g'))
        n = 0
        t = 0.0
        for c in chunks:
            for pkt in parser.feed(c):
                data = decode(pkt)
                if data is not None:
                    t += 1.0 / (3 * 200.0)
                    if core.update(t, data).imu is not None:
                        n += 1
        return n

    def find_snp() -> int:
        find = stream.find
        n = 0
        i = find(codec.SYNC)
        while i >= 0:
            n += 1
            i = find(codec.SYNC, i + 3)
        return n

    proc_s = struct.Struct('>12f')
    quat_s = struct.Struct('>4hf')
    eul_s = struct.Struct('>hhhhhhhhf')
    layouts = {97: proc_s, 109: quat_s, 112: eul_s}

    def struct_floor() -> int:
        n = 0
        for off, address, _length in index:
            layouts[address].unpack_from(stream, off + codec.HEADER_LEN)
            n += 1
        return n

    results = {}
    for name, fn in (('find snp', find_snp), ('struct floor', struct_floor),
                     ('parse', parse), ('parse+decode', parse_decode),
                     ('+core', parse_decode_core)):
        seconds, count = best_of(args.repeat, fn)
        results[name] = (seconds, count)

    print(f'UM7 parser benchmark: {args.samples} samples, {n_packets} packets, '
          f'{len(stream) / 1e6:.2f} MB, {args.chunk}-byte reads, best of {args.repeat}')
    print(f'{"measurement":<14} {"packets":>9} {"seconds":>9} {"packets/s":>12} '
          f'{"x find snp":>11} {"x struct":>9}')
    base_find = n_packets / results['find snp'][0]
    base_struct = n_packets / results['struct floor'][0]
    for name, (seconds, count) in results.items():
        rate = n_packets / seconds
        print(f'{name:<14} {count:>9} {seconds:>9.4f} {rate:>12,.0f} '
              f'{rate / base_find:>11.3f} {rate / base_struct:>9.3f}')
    sensor_pps = SENSOR_MAX_RATE_HZ * PACKETS_PER_SAMPLE
    full = n_packets / results['+core'][0]
    print(f'sensor maximum: {sensor_pps} packets/s ({SENSOR_MAX_RATE_HZ} Hz x '
          f'{PACKETS_PER_SAMPLE}); parse+decode+core margin x{full / sensor_pps:,.0f}, '
          f'CPU share at that rate {100.0 * sensor_pps / full:.3f} %')


if __name__ == '__main__':
    from results import run_recorded
    sys.exit(run_recorded('bench_um7_parser', main))
