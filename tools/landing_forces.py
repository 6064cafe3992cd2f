#!/usr/bin/env python3
"""Compare the most loaded wheel's peak force controlled and uncontrolled (issue 26, 5).

The paper's argument for its controlled landing is per wheel: landing on four wheels
"imparts uneven force between the wheels, albeit not as significant as the force of
landing on one wheel". This tool throws the paper's drop and ledge cases, on the rigid
floor and on the foam pad, with the controller off and with each law, through the
envelope's closed loop (the graph's nodes' cores, the same figures as ``agro throw``), and
writes each wheel's peak contact force, the most loaded wheel's, the base's true and IMU
peak acceleration and the outcome to docs/results/landing_forces.md (with the command, the
date and the load average)::

    eval "$(./agro env)"
    python tools/landing_forces.py [--laws off,pd,min-time] [--out docs/results/landing_forces.md]
"""
from __future__ import annotations

import argparse
import datetime
import os
import sys
import time
from typing import Any, Optional, Sequence

from agro_bringup import envelope as env

CASES = (('drop', 'rigid'), ('drop', 'pad'), ('ledge', 'rigid'), ('ledge', 'pad'))
"""The paper's drop (0.85 m, roll 16, pitch -23 deg) and ledge (1.2 m at 2.5 m/s, roll -25,
pitch 25 deg), each on the rigid floor and on the foam pad."""


def run(laws: Sequence[str]) -> list[dict[str, Any]]:
    """Return one row per case and law (the envelope's cell rows)."""
    setting = env.default_setting()
    rows = []
    for scenario, terrain in CASES:
        for law in laws:
            cell = {'scenario': scenario, 'terrain': terrain}
            rows += env.run_chunk(setting, env.Chunk(sweep='throw', law=law,
                                                     cells=(cell,)))
    return rows


def _f(v: Optional[float], digits: int = 0) -> str:
    return '-' if v is None else f'{v:.{digits}f}'


def table(rows: Sequence[dict[str, Any]]) -> str:
    """Return the rows as a Markdown table."""
    head = ('| case | law | peak wheel force FR / FL / RL / RR [N] | most loaded [N] | '
            'true peak [g] | IMU peak [g] | tilt at touchdown [deg] | outcome | body strike |')
    lines = [head, '|' + '---|' * 9]
    for r in rows:
        forces = r.get('peak_wheel_force_n') or []
        most = max(forces) if forces else None
        tilt = env.error_deg(r)
        strike = (f"{r['body_strike']} {r['body_strike_force_n']:.0f} N"
                  if r.get('body_strike') else 'none')
        lines.append(f"| {r['scenario']}, {r['terrain']} | {r['law']} | "
                     f"{' / '.join(_f(f) for f in forces) or '-'} | {_f(most)} | "
                     f"{_f(r.get('true_peak_accel_g'), 1)} | {_f(r.get('peak_accel_g'), 1)} | "
                     f"{_f(tilt, 1)} | {r.get('outcome') or '-'} | {strike} |")
    return '\n'.join(lines)


def verdicts(rows: Sequence[dict[str, Any]]) -> list[str]:
    """Per case: the most loaded wheel controlled against uncontrolled."""
    out = []
    for scenario, terrain in CASES:
        mine = {r['law']: r for r in rows if r['scenario'] == scenario
                and r['terrain'] == terrain}
        off = mine.get('off')
        if not off or not off.get('peak_wheel_force_n'):
            continue
        f_off = max(off['peak_wheel_force_n'])
        for law, r in mine.items():
            if law == 'off' or not r.get('peak_wheel_force_n'):
                continue
            f = max(r['peak_wheel_force_n'])
            word = 'lower' if f < f_off else 'higher'
            out.append(f'- {scenario}, {terrain}: {law} {f:.0f} N against off {f_off:.0f} N '
                       f'({word}, {f / f_off:.2f}x)')
    return out


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--laws', default='off,pd,min-time', help='laws to compare with off')
    ap.add_argument('--out', default=os.path.join('docs', 'results', 'landing_forces.md'))
    args = ap.parse_args(argv)
    laws = env.parse_laws(args.laws)
    if 'off' not in laws:
        laws = ('off',) + tuple(laws)
    load0 = os.getloadavg()[0]
    t0 = time.monotonic()
    rows = run(laws)
    wall = time.monotonic() - t0
    load1 = os.getloadavg()[0]
    now = datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')
    text = '\n'.join([
        '# Peak wheel forces: controlled against uncontrolled landings',
        '',
        'Written by `tools/landing_forces.py` (issue 26, deliverable 5, first check): is the '
        "most loaded wheel's peak contact force lower with the controller than without, in "
        "the paper's drop and ledge cases, on the rigid floor and on the foam pad?",
        '',
        f"Command: `python tools/landing_forces.py --laws {','.join(laws)}` "
        f'({now}; {wall:.0f} s wall; load average {load0:.1f} at the start, {load1:.1f} at '
        f"the end, {os.cpu_count()} CPUs). The envelope's closed loop (IMU noise on, seed 0), "
        "run to rest; forces are the simulator's (each wheel: the magnitude of its tyre "
        'contact force, peak from touchdown to rest).',
        '',
        table(rows),
        '',
        'Most loaded wheel, controlled against off:',
        '',
        *verdicts(rows),
        ''])
    os.makedirs(os.path.dirname(args.out) or '.', exist_ok=True)
    with open(args.out, 'w', encoding='utf-8') as f:
        f.write(text)
    print(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
