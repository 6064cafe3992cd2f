#!/usr/bin/env python3
"""T* for every cell of a tumble sweep, beside what the laws did: which cells leave time.

Issue 13 asks that tumbling throws land within 2 deg wherever the floor T* (independent
steering, the cell's own detection delay) comes before touchdown, and that where it does
not, ``min-time`` still lands closer to level than ``pd``. This tool reads a sweep
(``agro envelope tumble --json``), solves T* for each cell with tools/min_time_floor.py
(its cache, results/min_time_floor; a cell not in it takes about a minute) and prints the
verdict per cell and the counts::

    ./agro envelope tumble --rates=-90,-45,45,90 --json > tumble.json
    python tools/tumble_floor.py tumble.json [--json]

A cell leaves time when its T* is before touchdown (the floor tool's free fall: release
to first contact with the controller off, which the attitude does not change). A cell
whose floor did not solve or replay is reported as such, not judged.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Any, Optional, Sequence

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import min_time_floor as floor  # noqa: E402

from agro_bringup.envelope import (EQUAL_ERROR_DEG, TARGET_ERROR_DEG, error_deg,  # noqa: E402
                                   scenario_of)
from agro_bringup.param_files import robot_params  # noqa: E402

INPUT_KEYS = ('scenario', 'from_driving', 'roll_rate_deg_s', 'pitch_rate_deg_s',
              'yaw_rate_deg_s')


def _key(cell: dict[str, Any]) -> tuple:
    return tuple(cell.get(k) for k in INPUT_KEYS)


def _label(cell: dict[str, Any]) -> str:
    axis = next((k.split('_')[0] for k in INPUT_KEYS[2:] if cell.get(k) is not None), '-')
    rate = next((cell[k] for k in INPUT_KEYS[2:] if cell.get(k) is not None), 0.0)
    case = cell['scenario'] + (', from driving' if cell.get('from_driving') else '')
    return f'{case}, {axis} {rate:+.0f} deg/s'


def _scenario(cell: dict[str, Any]):
    return scenario_of({k: v for k, v in cell.items() if k in INPUT_KEYS and v is not None})


def t_star_s(robot, cell: dict[str, Any], delay_s: float,
             cache: floor.Cache) -> Optional[float]:
    """T* [s from release] of one cell (independent steering), None when it did not solve."""
    return floor.replayed_t_star_s(robot, _scenario(cell), delay_s, cache=cache)


def judge(cells: Sequence[dict[str, Any]], robot=None,
          cache: Optional[floor.Cache] = None) -> list[dict[str, Any]]:
    """One row per min-time cell: T*, fall, whether T* leaves time and the verdict."""
    robot = robot or robot_params()
    cache = cache or floor.Cache(floor.DEFAULT_CACHE_DIR)
    pd = {_key(c): c for c in cells if c.get('law') == 'pd'}
    rows = []
    for c in cells:
        if c.get('law') != 'min-time':
            continue
        other = pd.get(_key(c))
        if other is None:
            raise ValueError(f'no pd cell for {_label(c)}: run the sweep with --laws pd,min-time')
        delay = round(float(c['detection_delay_s']), 3)
        t_star = t_star_s(robot, c, delay, cache)
        fall = floor.free_fall_s(_scenario(c))
        mine, theirs = error_deg(c), error_deg(other)
        leaves = None if t_star is None else bool(t_star < fall)
        if leaves is None:
            verdict = 'no floor'
        elif leaves:
            verdict = 'within 2 deg' if mine <= TARGET_ERROR_DEG else 'MISSES 2 deg'
        elif mine <= TARGET_ERROR_DEG:
            verdict = 'within 2 deg'
        elif mine < theirs - EQUAL_ERROR_DEG:
            verdict = 'beats pd'
        elif abs(mine - theirs) <= EQUAL_ERROR_DEG:
            verdict = 'equal to pd'
        else:
            verdict = 'WORSE than pd'
        rows.append({'cell': _label(c), **{k: c.get(k) for k in INPUT_KEYS},
                     'detection_delay_s': delay, 't_star_s': t_star, 'fall_s': fall,
                     'leaves_time': leaves, 'min_time_error_deg': mine, 'pd_error_deg': theirs,
                     'verdict': verdict})
    return rows


def summary(rows: Sequence[dict[str, Any]]) -> dict[str, int]:
    out: dict[str, int] = {}
    for r in rows:
        key = ('time: ' if r['leaves_time'] else 'no time: ' if r['leaves_time'] is False
               else '') + r['verdict']
        out[key] = out.get(key, 0) + 1
    return dict(sorted(out.items()))


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('sweep', help="agro envelope tumble --json's output")
    ap.add_argument('--json', action='store_true', help='one JSON document on stdout')
    ap.add_argument('--cache', default=floor.DEFAULT_CACHE_DIR,
                    help='the floor tool cache (default results/min_time_floor)')
    args = ap.parse_args(argv)
    try:
        with open(args.sweep, encoding='utf-8') as fh:
            cells = json.load(fh)['cells']
        rows = judge(cells, cache=floor.Cache(args.cache))
    except (OSError, ValueError, KeyError, TypeError) as exc:
        print(f'tumble_floor: {args.sweep}: {exc}', file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps({'cells': rows, 'summary': summary(rows)}, indent=1))
        return 0
    print(f'{"cell":<36}{"T*":>7}{"fall":>7}  {"min-time":>8}{"pd":>7}  verdict')
    for r in rows:
        ts = '-' if r['t_star_s'] is None else f'{r["t_star_s"]:.3f}'
        print(f'{r["cell"]:<36}{ts:>7}{r["fall_s"]:7.3f}  {r["min_time_error_deg"]:8.2f}'
              f'{r["pd_error_deg"]:7.2f}  {r["verdict"]}')
    for k, n in summary(rows).items():
        print(f'{n:3d}  {k}')
    return 0


if __name__ == '__main__':
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'bench'))
    from results import run_recorded
    sys.exit(run_recorded('tumble_floor', main))
