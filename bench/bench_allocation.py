"""Wheel-torque allocation cost per call, beside baselines measured in the same run.

Prints the median and p99 time of TorqueAllocator.allocate (bounded least squares with the
back-EMF bounds and the wheel-speed objective) on random saturated and unsaturated cases,
next to the unbounded minimum-norm solution (numpy pinv of the 2x4 map) and the clip-each
baseline, and the ratio to the IMU period at 200 and 500 Hz. Prints numbers, asserts nothing.

    python bench/bench_allocation.py [--cases N]
"""
import argparse
import math
import sys
import time

import numpy as np

from agro_control import kinematics as k
from agro_control.allocation import TorqueAllocator, clip_allocation
from agro_bringup.param_files import node_values, robot_params


def timed(fn, cases):
    out = []
    for args in cases:
        t0 = time.perf_counter()
        fn(*args)
        out.append(time.perf_counter() - t0)
    return np.array(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--cases', type=int, default=3000)
    args = ap.parse_args()
    params = robot_params()
    c = node_values('attitude_controller')
    alloc = TorqueAllocator.from_mapping(params, c)
    rng = np.random.default_rng(3)
    cases = []
    for _ in range(args.cases):
        alpha = rng.uniform(0.02, math.pi / 2 - 0.02)
        d = k.steering_from_alpha_beta(alpha, rng.uniform(-0.3, 0.3))
        cases.append((rng.uniform(-60, 60, 2), d, rng.uniform(-120, 120, 4)))
    for t, d, w in cases[:50]:       # warm up
        alloc.allocate(t, d, w)

    def pinv(t, d, w):
        return np.linalg.pinv(k.reaction_matrix(d)) @ t

    rows = [('bounded least squares (ours)', timed(alloc.allocate, cases)),
            ('unbounded min-norm (np.linalg.pinv)', timed(pinv, cases))]
    rows.append(('clip each wheel (baseline)', timed(
        lambda t, d, w: clip_allocation(params, t, d, w, c['allocation_damping_nm']), cases)))
    base = float(np.median(rows[1][1]))
    print(f'allocation benchmark: {args.cases} random cases (alpha 1-89 deg, |tau| <= 60 N m,'
          ' |w| <= 120 rad/s)')
    print(f"{'method':38s} {'p50 us':>8s} {'p99 us':>8s} {'p50/pinv':>9s} "
          f"{'p50/5 ms':>9s} {'p50/2 ms':>9s}")
    for name, t in rows:
        p50, p99 = float(np.median(t)), float(np.percentile(t, 99))
        print(f'{name:38s} {p50 * 1e6:8.1f} {p99 * 1e6:8.1f} {p50 / base:9.2f} '
              f'{p50 / 5e-3:9.4f} {p50 / 2e-3:9.4f}')


if __name__ == '__main__':
    from results import run_recorded
    sys.exit(run_recorded('bench_allocation', main))
