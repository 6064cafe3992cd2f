"""tools/tumble_floor.py: each tumble cell judged against its own floor T*.

The floor itself is tested in test_min_time_floor.py (a tumbling release there); here the
verdicts, with T* given, and the command line on bad input.
"""
import json
import os
import subprocess
import sys

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(REPO, 'tools'))
import tumble_floor  # noqa: E402

TOOL = os.path.join(REPO, 'tools', 'tumble_floor.py')


def _cell(law, roll_deg, rate, **extra):
    return {'scenario': 'drop', 'roll_rate_deg_s': rate, 'law': law,
            'detection_delay_s': 0.04, 'true_roll_deg_at_touchdown': roll_deg,
            'true_pitch_deg_at_touchdown': 0.0, **extra}


@pytest.mark.parametrize('t_star,mine,pd,verdict', [
    (0.30, 1.0, 5.0, 'within 2 deg'),
    (0.30, 3.0, 5.0, 'MISSES 2 deg'),      # there was time: beating pd is not enough
    (0.60, 3.0, 5.0, 'beats pd'),          # no time (the drop falls 0.416 s)
    (0.60, 5.0, 5.0, 'equal to pd'),
    (0.60, 6.0, 5.0, 'WORSE than pd'),
    (0.60, 1.5, 5.0, 'within 2 deg'),
    (None, 6.0, 5.0, 'no floor'),
])
def test_a_cell_is_judged_by_whether_its_floor_leaves_time(monkeypatch, t_star, mine, pd,
                                                           verdict):
    monkeypatch.setattr(tumble_floor, 't_star_s', lambda *a, **k: t_star)
    rows = tumble_floor.judge([_cell('pd', pd, 45.0), _cell('min-time', mine, 45.0)])
    assert [r['verdict'] for r in rows] == [verdict]
    assert rows[0]['leaves_time'] == (None if t_star is None else t_star < rows[0]['fall_s'])
    assert 0.41 < rows[0]['fall_s'] < 0.42


def test_a_sweep_without_pd_or_unreadable_is_one_line_and_exit_2(tmp_path):
    only = tmp_path / 'only_min_time.json'
    only.write_text(json.dumps({'cells': [_cell('min-time', 1.0, 45.0)]}))
    broken = tmp_path / 'broken.json'
    broken.write_text('{"cells": [')
    for path in (only, broken, tmp_path / 'missing.json'):
        p = subprocess.run([sys.executable, TOOL, str(path)], capture_output=True, text=True,
                           timeout=120)
        assert p.returncode == 2, (path, p.stdout, p.stderr)
        assert p.stderr.strip().count('\n') == 0 and 'tumble_floor:' in p.stderr, p.stderr
