#!/usr/bin/env python3
"""How many closed-loop throws per minute ``agro envelope`` runs: sweep, Monte Carlo, paper.

In one run, on the same machine and load: the throw sweep (cells of one robot in batches),
``monte-carlo`` (drawn robots, many to a batch), ``monte-carlo --paper`` (the four cases on
the same draws, laws off and pd) and the baseline the Monte Carlo replaced, one draw per
batch (``--chunk-size 1``, how it ran before). Prints throws per minute of wall time and
of CPU time for each, the ratios, the load average, and the issue's targets: 10,000
throws per minute with 2 workers, 100,000 draws of one case with one law in 10 minutes
(``--big 100000`` runs that one; else it is extrapolated from the Monte Carlo's rate and
said so). Writes docs/results/envelope.md (command, date, load average, figures).

    ./agro setup && eval "$(./agro env)"
    python bench/bench_envelope.py [--workers 2] [--samples 1000] [--big 100000]

On a shared machine the wall-time rates measure the share of the cores this run got;
the CPU-time rates (CPU seconds of this process and its workers) the work itself.
"""
from __future__ import annotations

import argparse
import datetime
import os
import sys
import time
from typing import Any, Callable

from agro_bringup import envelope as env

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, '..', 'docs', 'results', 'envelope.md')
TARGET_PER_MIN = 10000
BIG_TARGET_S = 600.0


def throw_cells(n: int) -> list[dict]:
    """N drop cells over heights and angles (the throw sweep's shape)."""
    out = []
    k = 0
    while len(out) < n:
        out.append({'scenario': 'drop', 'height_m': 0.6 + 0.1 * (k % 10),
                    'roll_deg': -30.0 + 6.0 * (k % 11), 'pitch_deg': -30.0 + 5.0 * (k % 13),
                    'roll_rate_deg_s': 0.0, 'pitch_rate_deg_s': 0.0, 'up_speed_m_s': 0.0})
        k += 1
    return out


def cpu_s() -> float:
    """CPU seconds of this process and its finished children (user + system)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def load() -> str:
    return ' '.join(f'{x:.2f}' for x in os.getloadavg())


def met(ok: bool) -> str:
    return 'met' if ok else 'not met'


def measure(label: str, run: Callable[[], Any], throws: int) -> dict[str, Any]:
    la = load()
    t0, c0 = time.perf_counter(), cpu_s()
    run()
    wall, cpu = time.perf_counter() - t0, cpu_s() - c0
    row = {'label': label, 'throws': throws, 'wall_s': wall, 'cpu_s': cpu,
           'per_min': 60.0 * throws / wall, 'per_cpu_min': 60.0 * throws / max(cpu, 1e-9),
           'load_before': la, 'load_after': load()}
    print(f'{label:<34}: {throws:>6} throws in {wall:7.1f} s = {row["per_min"]:>7,.0f} /min '
          f'({cpu:6.1f} CPU-s = {row["per_cpu_min"]:>7,.0f} per CPU-minute); load '
          f'{row["load_after"]}', flush=True)
    return row


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--workers', type=int, default=2)
    ap.add_argument('--throw-cells', type=int, default=512, help='throw sweep cells')
    ap.add_argument('--samples', type=int, default=1024,
                    help='monte-carlo draws (drop, pd)')
    ap.add_argument('--paper-samples', type=int, default=128,
                    help='draws of --paper (4 cases x off,pd)')
    ap.add_argument('--one-at-a-time', type=int, default=32,
                    help='draws of the baseline, one draw per batch')
    ap.add_argument('--big', type=int, default=0,
                    help='also run this many draws of one case with one law (100000: the '
                    "issue's 10-minute target)")
    ap.add_argument('--big-cache', metavar='DIR', help="keep the --big run's chunks there "
                    '(then `agro envelope monte-carlo --samples N --laws pd --seed 3 --cache DIR'
                    '` prints its tails from them)')
    ap.add_argument('--write', default=RESULTS, help='results file ("" for none)')
    args = ap.parse_args()
    setting = env.default_setting()
    w = args.workers
    print(f'load average {load()} on {os.cpu_count()} cores (shared: other work runs too); '
          f'{w} workers', flush=True)
    # compile / load the kernel once, outside the measurements
    env.run_chunks(setting, env.monte_carlo_chunks({'scenario': 'drop'}, 2, chunk_size=2))
    rows = []
    cells = throw_cells(args.throw_cells)
    throws = [env.Chunk('throw', 'pd', g, seed=i)
              for i, g in enumerate(env._chunked(cells, env.MC_CHUNK_SIZE))]
    rows.append(measure(f'throw sweep (pd, batches of {env.MC_CHUNK_SIZE})',
                        lambda: env.run_chunks(setting, throws, workers=w), len(cells)))
    mc = env.monte_carlo_chunks({'scenario': 'drop'}, args.samples, laws=('pd',), seed=1)
    rows.append(measure('monte-carlo drop, pd', lambda: env.run_chunks(setting, mc, workers=w),
                        args.samples))
    paper = [ch for sc, fd in env.PAPER_FOUR for ch in env.monte_carlo_chunks(
        {'scenario': sc, **({'from_driving': True} if fd else {})}, args.paper_samples,
        laws=('off', 'pd'), seed=2)]
    rows.append(measure('monte-carlo --paper, off,pd',
                        lambda: env.run_chunks(setting, paper, workers=w),
                        sum(len(c.cells) for c in paper)))
    one = env.monte_carlo_chunks({'scenario': 'drop'}, args.one_at_a_time, laws=('pd',),
                                 seed=1, chunk_size=1)
    rows.append(measure('one draw per batch (before), pd',
                        lambda: env.run_chunks(setting, one, workers=w), args.one_at_a_time))
    big = None
    if args.big:
        chunks = env.monte_carlo_chunks({'scenario': 'drop'}, args.big, laws=('pd',), seed=3)
        progress = env.Progress(args.big, 'big')
        if args.big_cache:
            os.makedirs(args.big_cache, exist_ok=True)
        big_setting = env.default_setting(seed=3)     # as agro envelope --seed 3 makes it
        big = measure(f'{args.big} draws, drop, pd',
                      lambda: env.run_chunks(big_setting, chunks, workers=w, progress=progress,
                                             cache_dir=args.big_cache), args.big)
        rows.append(big)
    mc_row, sweep_row, one_row = rows[1], rows[0], rows[3]
    lines = [
        f'monte-carlo / throw sweep       : {mc_row["per_min"] / sweep_row["per_min"]:.2f}x wall, '
        f'{mc_row["per_cpu_min"] / sweep_row["per_cpu_min"]:.2f}x CPU',
        f'monte-carlo / one draw per batch: {mc_row["per_min"] / one_row["per_min"]:.1f}x wall, '
        f'{mc_row["per_cpu_min"] / one_row["per_cpu_min"]:.1f}x CPU',
        f'--paper / throw sweep           : {rows[2]["per_min"] / sweep_row["per_min"]:.2f}x wall',
        f'target {TARGET_PER_MIN:,} throws/min with {w} workers: monte-carlo '
        f'{mc_row["per_min"]:,.0f} wall ({met(mc_row["per_min"] >= TARGET_PER_MIN)} at this '
        f'load), {w * mc_row["per_cpu_min"]:,.0f} from CPU time with {w} cores to itself '
        f'({met(w * mc_row["per_cpu_min"] >= TARGET_PER_MIN)})']
    if big:
        lines.append(f'100,000-draw target: {args.big} draws in {big["wall_s"]:.0f} s '
                     f'({met(big["wall_s"] * 100000 / args.big <= BIG_TARGET_S)})')
    else:
        est = 100000 / (w * mc_row['per_cpu_min'])
        lines.append(f'100,000 draws: not run (--big); from CPU time with {w} cores to itself '
                     f"about {est:.1f} min (target 10), at this run's wall rate "
                     f'{100000 / mc_row["per_min"]:.1f} min')
    for line in lines:
        print(line)
    if args.write:
        os.makedirs(os.path.dirname(args.write), exist_ok=True)
        with open(args.write, 'w', encoding='utf-8') as f:
            f.write('# agro envelope: closed-loop throws per minute\n\n')
            f.write(f'Written by `bench/bench_envelope.py`; command: `python '
                    f'bench/bench_envelope.py {" ".join(sys.argv[1:])}`\n\n')
            f.write(f'- date: {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} '
                    f'UTC\n- machine: {os.cpu_count()} cores, shared (load average at the end '
                    f"{load()}; wall-time rates are this run's share of the cores)\n"
                    f'- workers: {w}\n\n')
            f.write('| run | throws | wall [s] | throws/min | CPU [s] | throws per CPU-min '
                    '| load before | load after |\n|---|---:|---:|---:|---:|---:|---|---|\n')
            for r in rows:
                f.write(f'| {r["label"]} | {r["throws"]} | {r["wall_s"]:.1f} | '
                        f'{r["per_min"]:,.0f} | {r["cpu_s"]:.1f} | {r["per_cpu_min"]:,.0f} | '
                        f'{r["load_before"]} | {r["load_after"]} |\n')
            f.write('\n' + '\n'.join(f'- {line}' for line in lines) + '\n')
        print(f'wrote {os.path.relpath(args.write)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
