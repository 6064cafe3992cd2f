#!/usr/bin/env python3
"""How many closed-loop throws (release to settled) ``agro envelope`` runs per minute.

Runs the same cells twice in one process run: the baseline loops ``agro throw``'s core
one throw at a time (the batch loop with N = 1, the way a script of single throws would),
then the envelope's way (batches of ``--batch`` throws, in ``--workers`` processes). Prints
throws per minute for both and their ratio, and the issue's target (10,000 per minute).

    ./agro setup && eval "$(./agro env)" && . install/local_setup.bash
    python bench/bench_envelope.py [--cells 200] [--batch 100] [--workers 2]
"""
from __future__ import annotations

import argparse
import os
import sys
import time

from agro_bringup import envelope as env


def cells(n: int) -> list[dict]:
    """N drop cells over heights and angles (the throw sweep's shape)."""
    out = []
    k = 0
    while len(out) < n:
        out.append({'scenario': 'drop', 'height_m': 0.6 + 0.1 * (k % 10),
                    'roll_deg': -30.0 + 6.0 * (k % 11), 'pitch_deg': -30.0 + 5.0 * (k % 13)})
        k += 1
    return out


def cpu_s() -> float:
    """CPU seconds of this process and its finished children (user + system)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--cells', type=int, default=200)
    ap.add_argument('--batch', type=int, default=100)
    ap.add_argument('--workers', type=int, default=2)
    ap.add_argument('--baseline-cells', type=int, default=10,
                    help='throws for the one-at-a-time baseline (it is slow)')
    args = ap.parse_args()
    setting = env.default_setting()
    base = [env.Chunk('throw', 'pd', (c,)) for c in cells(args.baseline_cells)]
    t0, c0 = time.perf_counter(), cpu_s()
    env.run_chunks(setting, base, workers=1)
    one, one_cpu = time.perf_counter() - t0, cpu_s() - c0
    one_rate = 60.0 * len(base) / one
    chunks = [env.Chunk('throw', 'pd', g, seed=i)
              for i, g in enumerate(env._chunked(cells(args.cells), args.batch))]
    t0, c0 = time.perf_counter(), cpu_s()
    env.run_chunks(setting, chunks, workers=args.workers)
    batch, batch_cpu = time.perf_counter() - t0, cpu_s() - c0
    batch_rate = 60.0 * args.cells / batch
    print(f'load average  : {" ".join(f"{x:.2f}" for x in os.getloadavg())} '
          f'on {os.cpu_count()} cores (other work shares them)')
    print(f'one at a time : {len(base)} throws in {one:.1f} s = {one_rate:,.0f} throws/min '
          f'({one_cpu:.1f} CPU-s = {60.0 * len(base) / one_cpu:,.0f} per CPU-minute)')
    print(f'envelope      : {args.cells} throws in {batch:.1f} s = {batch_rate:,.0f} throws/min '
          f'(batches of {args.batch}, {args.workers} workers; {batch_cpu:.1f} CPU-s = '
          f'{60.0 * args.cells / batch_cpu:,.0f} per CPU-minute)')
    print(f'ratio {batch_rate / one_rate:.1f}x; target 10,000 throws/min: '
          f'{"met" if batch_rate >= 10000 else "not met"}')


if __name__ == '__main__':
    from results import run_recorded
    sys.exit(run_recorded('bench_envelope', main))
