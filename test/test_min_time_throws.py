"""Whole-graph throws with the min-time law (attitude_controller law:=min-time).

Sim in the loop, 40 ms detection (``freefall_still_time_s`` 0: a release from the
fixture waits the full debounce too), IMU noise on, the paper's drop and ledge, preset and
from driving.

T* below is the floor printed by tools/min_time_floor.py (independent steering, the same
40 ms detection delay, exactly level and at rest, times from release):
    python tools/min_time_floor.py --modes independent --delay-s 0.04
"""
import math

import numpy as np
import pytest

from agro_common.rotations import euler_from_quat

CASES = [('drop', False), ('drop', True), ('ledge', False), ('ledge', True)]
T_STAR_S = {('drop', False): 0.337, ('drop', True): 0.278, ('ledge', False): 0.376,
            ('ledge', True): 0.323}
LEVEL_DEG, STILL_RAD_S = 0.5, 0.1
FORTY_MS = {'freefall_still_time_s': 0.0}
"""Mode manager parameters of the 40 ms detection T* was computed for."""


def level_and_still_s(result):
    """Return the first time after release from which the IMU reads level and still.

    max(|roll|, |pitch|) <= 0.5 deg and |rate| <= 0.1 rad/s until touchdown (nan: not at
    touchdown).
    """
    s = result.series
    rel, td = s.touchdown['release_time_s'], s.touchdown['touchdown_time_s']
    m = (s.imu_t_s >= rel) & (s.imu_t_s < td)
    rpy = euler_from_quat(s.imu_quat_xyzw[m])
    ok = ((np.maximum(np.abs(rpy[:, 0]), np.abs(rpy[:, 1])) <= math.radians(LEVEL_DEG))
          & (np.linalg.norm(s.imu_gyro_rad_s[m], axis=1) <= STILL_RAD_S))
    if not ok.size or not ok[-1]:
        return float('nan')
    bad = np.nonzero(~ok)[0]
    return float(s.imu_t_s[m][0 if bad.size == 0 else bad[-1] + 1] - rel)


@pytest.mark.parametrize('scenario,from_driving', CASES)
def test_min_time_lands_level_and_still_on_four_wheels(throw, scenario, from_driving):
    f = throw(scenario=scenario, from_driving=from_driving, law='min-time', mode=FORTY_MS).figures
    assert abs(f['roll_deg_at_touchdown']) <= LEVEL_DEG, f
    assert abs(f['pitch_deg_at_touchdown']) <= LEVEL_DEG, f
    assert f['rate_rad_s_at_touchdown'] <= STILL_RAD_S, f
    assert f['wheel_contact_spread_s'] <= 0.010, f
    assert f['detection_delay_s'] <= 0.050, f


def test_pd_is_still_turning_at_touchdown(throw):
    """The baseline the law is for: the paper's PD lands at ~0.8 rad/s (issue 13)."""
    f = throw(scenario='drop', law='pd', mode=FORTY_MS).figures
    assert f['rate_rad_s_at_touchdown'] > 0.5, f


@pytest.mark.parametrize('scenario,from_driving', CASES)
def test_min_time_is_level_and_still_within_1_15_t_star(throw, scenario, from_driving):
    t_star = T_STAR_S[(scenario, from_driving)]
    r = throw(scenario=scenario, from_driving=from_driving, law='min-time', mode=FORTY_MS)
    assert level_and_still_s(r) <= 1.15 * t_star, (level_and_still_s(r), t_star)


def test_the_level_and_still_figure_is_the_same_time(throw):
    """``agro throw --json``'s ``level_still_time_s`` (from the IMU's release) is this test's."""
    r = throw(scenario='drop', from_driving=True, law='min-time', mode=FORTY_MS)
    f = r.figures
    since_true_release = (f['release_time_s'] + f['level_still_time_s']
                          - r.series.touchdown['release_time_s'])
    assert since_true_release == pytest.approx(level_and_still_s(r), abs=1e-9)
    assert throw(scenario='drop', law='pd', mode=FORTY_MS).figures['level_still_time_s'] is None


@pytest.mark.parametrize('scenario,from_driving', CASES)
def test_min_time_holds_level_without_chattering(throw, scenario, from_driving):
    """Level and still with IMU noise on, the wheels do not chatter (issue 25).

    No wheel's torque set-point reverses more than 5 times a second nor moves more than
    100 N m/s over the hold (the stiff loop on the orientation noise was a 50 Hz
    bang-bang at +-5 N m: 100 reversals/s and 1,300 N m/s per wheel).
    """
    f = throw(scenario=scenario, from_driving=from_driving, law='min-time', mode=FORTY_MS).figures
    assert max(f['hold_torque_variation_nm_s']) <= 100.0, f
    assert max(f['hold_torque_reversals_per_s']) <= 5.0, f
