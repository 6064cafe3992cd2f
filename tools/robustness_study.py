#!/usr/bin/env python3
"""The attitude laws over what is uncertain on the robot, and on tumbling releases.

Two ``agro envelope`` sweeps, printed as ``agro envelope`` prints them, so that their
figures land in a results file (docs/results/robustness_study.md) with the date, the load
and the command:

- ``monte-carlo --paper``: the paper's four cases on the same drawn robots (inertias,
  motor and servo limits, IMU noise, bias and latency; docs/LAWS.md, "Robustness") for
  ``pd`` and ``min-time``: the 95th percentile of the touchdown error and body rate per case
  and law with its 95 % interval, whether it meets 2 deg and 0.3 rad/s, and the drawn
  parameters that drive it;
- ``tumble``: the four cases and the garden-wall throw with an initial rate about one axis
  at a time, both laws (skipped with ``--no-tumble``).

    eval "$(./agro env)" && . install/local_setup.bash   # from the repository root
    python tools/robustness_study.py [--samples 200] [--detection 0.04] [--workers 2]
        [--rates=-90,-45,45,90] [--no-tumble]
"""
from __future__ import annotations

import argparse
import os
import sys
from typing import Optional, Sequence

from agro_bringup import envelope


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--samples', type=int, default=200, help='draws per case (200)')
    ap.add_argument('--detection', type=float,
                    help='fixed detection delay of every fall [s] (default: drawn, 30-50 ms)')
    ap.add_argument('--workers', type=int, default=os.cpu_count() or 1)
    ap.add_argument('--rates', default='-90,-45,45,90', help='tumble: initial rates [deg/s]')
    ap.add_argument('--no-tumble', action='store_true', help='only the Monte Carlo')
    args = ap.parse_args(argv)
    common = ['--laws', 'pd,min-time', '--workers', str(args.workers)]
    if args.detection is not None:
        common += ['--detection', str(args.detection)]
    print(f'monte-carlo --paper, {args.samples} draws per case:', flush=True)
    rc = envelope.main(['monte-carlo', '--paper', '--samples', str(args.samples), *common])
    if rc or args.no_tumble:
        return rc
    print(f'\ntumble, rates {args.rates} deg/s:', flush=True)
    return envelope.main(['tumble', f'--rates={args.rates}', *common])


if __name__ == '__main__':
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'bench'))
    from results import run_recorded
    sys.exit(run_recorded('robustness_study', main))
