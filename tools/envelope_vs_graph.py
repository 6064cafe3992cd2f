#!/usr/bin/env python3
"""Re-run random envelope cells through the ROS graph (``agro throw``'s core) and compare.

Issue 12's check that the envelope is faithful to the graph: N random cells (throws with
random height, angles and rates, and drive-offs with random speed and ledge height), each
run by the batch closed loop and by ``agro throw`` (the real nodes in one process, sim in
the loop); prints the largest differences of the touchdown attitude [deg] and of the
release, touchdown and detection times [s] against 0.2 deg and 5 ms. About 5 s per cell
on a quiet machine.

    eval "$(./agro env)" && . install/local_setup.bash
    python tools/envelope_vs_graph.py [--cells 20] [--seed 1] [--law pd|min-time]
"""
from __future__ import annotations

import argparse
import os
import sys

import numpy as np

from agro_bringup.closed_loop import LoopConfig, run_batch
from agro_bringup.envelope import default_setting, scenario_of
from agro_bringup.throw import ThrowOptions, run_throw
from agro_common.robot_model import RobotParams

ANGLES = ('roll_deg_at_touchdown', 'pitch_deg_at_touchdown')
TIMES = ('release_time_s', 'touchdown_time_s', 'detection_delay_s')


def random_cells(n: int, rng: np.random.Generator) -> list[tuple[dict, dict]]:
    """(envelope cell, agro throw options) pairs: two thirds throws, a third drive-offs."""
    out = []
    for k in range(n):
        if k % 3 == 2:
            v, h = float(rng.uniform(0.5, 4.0)), float(rng.uniform(0.3, 1.5))
            cell = {'scenario': 'drive-off', 'forward_speed_m_s': round(v, 2),
                    'ledge_height_m': round(h, 2)}
            opts = {'scenario': 'drive-off', 'forward_speed_m_s': round(v, 2),
                    'height_m': round(h, 2)}
        else:
            o = {'height_m': round(float(rng.uniform(0.5, 2.0)), 2),
                 'roll_deg': round(float(rng.uniform(-30, 30)), 1),
                 'pitch_deg': round(float(rng.uniform(-30, 30)), 1),
                 'roll_rate_deg_s': round(float(rng.uniform(-45, 45)), 1),
                 'pitch_rate_deg_s': round(float(rng.uniform(-45, 45)), 1)}
            cell = {'scenario': 'drop', **o}
            opts = {'scenario': 'drop', **o}
        out.append((cell, opts))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--cells', type=int, default=20)
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('--law', choices=('pd', 'min-time'), default='min-time',
                    help="the attitude law of both (default min-time, the controller's)")
    args = ap.parse_args()
    s = default_setting()
    cfg = LoopConfig(robot=RobotParams.from_mapping(s.robot),
                     control={**s.control, 'law': args.law}, mode=s.mode, sim=s.sim, seed=0)
    worst_angle, worst_time, worst_cells = 0.0, 0.0, []
    for cell, opts in random_cells(args.cells, np.random.default_rng(args.seed)):
        core = run_batch(cfg, [scenario_of(cell)])[0]
        scenario = opts.pop('scenario')
        graph = run_throw(ThrowOptions.of(scenario, law=args.law, **opts)).figures
        da = max(abs(core[k] - graph[k]) for k in ANGLES)
        dt = max(abs(core[k] - graph[k]) for k in TIMES)
        worst_angle, worst_time = max(worst_angle, da), max(worst_time, dt)
        ok = da <= 0.2 and dt <= 0.005 + 1e-9
        if not ok:
            worst_cells.append(cell)
        print(f'{"ok " if ok else "BAD"} {cell}: attitude {da:.4f} deg, times {dt * 1e3:.1f} ms',
              flush=True)
    print(f'{args.cells} cells: largest attitude difference {worst_angle:.4f} deg (limit 0.2), '
          f'largest time difference {worst_time * 1e3:.1f} ms (limit 5); '
          f'{len(worst_cells)} outside the limits')


if __name__ == '__main__':
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'bench'))
    from results import run_recorded
    sys.exit(run_recorded('envelope_vs_graph', main))
