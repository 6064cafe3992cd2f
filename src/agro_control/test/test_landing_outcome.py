"""The landing verdicts: outcome, at rest, ready time, survival (agro_control.landing_outcome)."""
import math

import numpy as np
import pytest

from agro_control.landing_outcome import (classify_outcome, imu_at_rest, ready_time_s,
                                          survived)
from agro_common.robot_model import STANDARD_GRAVITY_M_S2 as G
from agro_common.rotations import quat_from_euler


def _q(roll_deg, pitch_deg=0.0):
    return quat_from_euler(math.radians(roll_deg), math.radians(pitch_deg), 0.3)


@pytest.mark.parametrize('roll, pitch, expected', [
    (0.0, 0.0, 'upright'), (20.0, -15.0, 'upright'), (90.0, 0.0, 'side'),
    (0.0, 80.0, 'side'), (-95.0, 0.0, 'side'), (180.0, 16.6, 'upside_down'),
    (-170.0, 0.0, 'upside_down')])
def test_outcome_follows_where_the_base_z_axis_points(roll, pitch, expected):
    assert classify_outcome(_q(roll, pitch), at_rest=True) == expected
    assert classify_outcome(_q(roll, pitch), at_rest=False) == 'moving'


def _still(n=200, dt=0.005, gyro=0.0):
    t = np.arange(n) * dt
    return t, np.full((n, 3), gyro), np.tile([0.0, 0.0, G], (n, 1))


def test_imu_at_rest_needs_the_last_window_still():
    t, w, a = _still()
    assert imu_at_rest(t, w, a)
    w[-3] = [0.0, 0.3, 0.0]                           # a rock 15 ms before the end
    assert not imu_at_rest(t, w, a)
    t, w, a = _still()
    a[-10] = [0.0, 0.0, 2 * G]                        # a bump
    assert not imu_at_rest(t, w, a)
    assert not imu_at_rest(t[:10], w[:10], a[:10])    # too short a record


def test_ready_time_counts_from_touchdown_to_ground_and_still():
    t, w, a = _still(400)
    w[:150] = 1.0                                    # still rocking until 0.75 s
    modes = [(0.0, 'FREEFALL'), (0.2, 'LANDING'), (1.0, 'GROUND')]
    assert ready_time_s(t, w, a, modes, 0.2) == pytest.approx(0.8)
    modes = [(0.0, 'FREEFALL'), (0.2, 'LANDING'), (0.5, 'GROUND')]
    assert ready_time_s(t, w, a, modes, 0.2) == pytest.approx(0.55)
    assert ready_time_s(t, w, a, [(0.0, 'FREEFALL'), (0.2, 'LANDING')], 0.2) is None
    w[-1] = 1.0
    assert ready_time_s(t, w, a, modes, 0.2) is None


def test_survival_is_upright_unstruck_and_every_wheel_within_its_rating():
    ok = [900.0, 1200.0, 1000.0, 1500.0]
    assert survived('upright', None, ok, 1800.0)
    assert survived('upright', 0.0, ok, 1800.0)
    assert not survived('side', None, ok, 1800.0)
    assert not survived('moving', None, ok, 1800.0)
    assert not survived('upright', 350.0, ok, 1800.0)           # the chassis struck
    assert not survived('upright', None, ok[:3] + [1800.0], 1800.0)
    assert not survived('upright', None, None, 1800.0)          # unknown forces
    assert not survived('upright', None, ok[:3] + [math.nan], 1800.0)
