"""Tumbling throws with min-time: within 2 deg wherever the floor leaves time (issue 13).

The sweep is ``agro envelope tumble --rates=-90,-45,45,90`` (the batch closed loop, the
graph's loop: test_envelope_graph.py; 40 ms detection, IMU noise on), judged per cell by
tools/tumble_floor.py against the cell's floor T* (independent steering, the same delay).
Solving 60 floors takes about an hour, so T* is recorded here, as printed by::

    ./agro envelope tumble --rates=-90,-45,45,90 --json > tumble.json
    python tools/tumble_floor.py tumble.json

None: the floor did not solve or did not replay level and still (not judged; min-time must
still land closer to level than pd there). A few releases through the whole graph follow.
"""
import contextlib
import io
import json
import os
import sys

import pytest

from agro_bringup import envelope

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(REPO, 'tools'))
import tumble_floor  # noqa: E402

RATES_DEG_S = (-90, -45, 45, 90)
T_STAR_S = {
    ('drop', False): {'roll': (0.321, 0.310, 0.395, 0.483), 'pitch': (0.556, 0.395, 0.314, 0.283),
                      'yaw': (None, 0.362, 0.373, 0.358)},
    ('drop', True): {'roll': (0.306, 0.279, 0.414, None), 'pitch': (0.435, 0.331, 0.293, 0.313),
                     'yaw': (0.378, 0.414, 0.358, 0.302)},
    ('ledge', False): {'roll': (1.160, 0.436, 0.343, 0.333),
                       'pitch': (0.322, 0.359, 0.430, 0.585), 'yaw': (0.390, None, 0.376, 0.407)},
    ('ledge', True): {'roll': (None, 0.464, 0.291, 0.320), 'pitch': (0.368, 0.333, 0.358, 0.737),
                      'yaw': (0.440, 0.402, 0.412, 0.378)},
    ('throw', False): {'roll': (0.414, 0.324, 0.360, 0.432),
                       'pitch': (0.500, 0.361, 0.263, 0.229), 'yaw': (None, 0.353, 0.334, 0.337)},
}
FORTY_MS = {'freefall_still_time_s': 0.0}


def _recorded_t_star(robot, cell, delay_s, cache):
    assert delay_s == pytest.approx(0.04)
    axis = next(a for a in ('roll', 'pitch', 'yaw') if cell.get(f'{a}_rate_deg_s') is not None)
    rate = int(round(cell[f'{axis}_rate_deg_s']))
    return T_STAR_S[(cell['scenario'], bool(cell.get('from_driving')))][axis][
        RATES_DEG_S.index(rate)]


@pytest.fixture(scope='module')
def verdicts(tmp_path_factory):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = envelope.main(['tumble', '--rates=' + ','.join(map(str, RATES_DEG_S)),
                              '--laws', 'pd,min-time', '--json',
                              '--cache', str(tmp_path_factory.mktemp('envelope'))])
    assert code == 0
    cells = json.loads(out.getvalue())['cells']
    mp = pytest.MonkeyPatch()
    mp.setattr(tumble_floor, 't_star_s', _recorded_t_star)
    try:
        return tumble_floor.judge(cells)
    finally:
        mp.undo()


@pytest.mark.timeout(400)    # its fixture sweeps every cell: 58 s at load 15 here
def test_every_tumble_cell_is_judged(verdicts):
    assert len(verdicts) == 60
    assert sum(r['leaves_time'] is True for r in verdicts) == 49


def test_where_the_floor_leaves_time_min_time_lands_within_2_deg(verdicts):
    missed = [(r['cell'], round(r['min_time_error_deg'], 2)) for r in verdicts
              if r['leaves_time'] and r['verdict'] != 'within 2 deg']
    assert not missed


def test_elsewhere_min_time_lands_closer_to_level_than_pd(verdicts):
    worse = [(r['cell'], round(r['min_time_error_deg'], 2), round(r['pd_error_deg'], 2))
             for r in verdicts if not r['leaves_time']
             and r['min_time_error_deg'] > 2.0 and r['min_time_error_deg'] >= r['pd_error_deg']]
    assert not worse


@pytest.mark.parametrize('scenario,rates', [
    ('ledge', {'yaw_rate_deg_s': -90.0}),   # the feedback law alone: 15 deg (pd 7)
    ('drop', {'roll_rate_deg_s': -90.0}),   # handed over to pd before: 2.7 deg
])
def test_tumbling_releases_land_within_2_deg_through_the_graph(throw, scenario, rates):
    f = throw(scenario=scenario, law='min-time', mode=FORTY_MS, **rates).figures
    assert max(abs(f['roll_deg_at_touchdown']), abs(f['pitch_deg_at_touchdown'])) <= 2.0, f
    assert f['wheel_contact_spread_s'] <= 0.030, f
