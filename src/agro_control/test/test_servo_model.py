"""The shared steering servo model: limits respected, arrival exact, time carried."""
from __future__ import annotations

import numpy as np
import pytest

from agro_common import servo_model
from agro_common.servo_model import ServoLimits, ServoModel

LIMITS = ServoLimits(rate_limit_rad_s=5.0, accel_limit_rad_s2=200.0, min_rad=-1.5,
                     max_rad=1.5, position_gain_1_s=200.0)


def test_step_response_respects_rate_and_acceleration_then_holds_target():
    model = ServoModel(LIMITS, n=4)
    model.set_target(np.array([1.0, -1.0, 0.0, 0.3]))
    prev_rate = model.delta_dot.copy()
    rates = []
    for _ in range(1000):                      # 1 s at the 1 ms step
        model.advance(model.step_s)
        acc = (model.delta_dot - prev_rate) / model.step_s
        prev_rate = model.delta_dot.copy()
        rates.append(model.delta_dot.copy())
        assert np.all(np.abs(model.delta_dot) <= LIMITS.rate_limit_rad_s + 1e-12)
        assert np.all(np.abs(acc) <= LIMITS.accel_limit_rad_s2 * (1 + 1e-9))
    assert np.max(np.abs(np.array(rates)[:, 0])) == pytest.approx(5.0)   # reached top speed
    assert list(model.delta) == [1.0, -1.0, 0.0, 0.3]                     # exactly there
    assert model.at_rest
    # 1 rad at 5 rad/s takes at least 0.2 s: still moving after 0.15 s
    slow = ServoModel(LIMITS, n=1)
    slow.set_target(np.array([1.0]))
    slow.advance(0.15)
    assert 0.5 < slow.delta[0] < 0.75 and slow.delta_dot[0] > 0


def test_target_outside_range_stops_at_the_end():
    model = ServoModel(LIMITS, n=1, initial_rad=1.4)
    model.set_target(np.array([3.0]))
    model.advance(0.5)
    assert model.delta[0] == 1.5 and model.delta_dot[0] == 0.0 and model.at_rest


def test_advance_carries_partial_steps():
    a = ServoModel(LIMITS, n=1)
    b = ServoModel(LIMITS, n=1)
    a.set_target(np.array([0.8]))
    b.set_target(np.array([0.8]))
    for _ in range(250):                        # 0.1 s in pieces of 0.4 steps
        a.advance(0.0004)
    b.advance(0.1)
    assert 0.2 < b.delta[0] < 0.8
    # the same 100 steps (give or take the rounding of the last one: 5 mrad)
    assert a.delta[0] == pytest.approx(b.delta[0], abs=LIMITS.rate_limit_rad_s * 0.001)


def test_bad_inputs_refused():
    with pytest.raises(ValueError):
        ServoLimits(0.0, 200.0, -1.0, 1.0)
    with pytest.raises(ValueError):
        ServoLimits(5.0, 200.0, 1.0, -1.0)
    model = ServoModel(LIMITS, n=4)
    with pytest.raises(ValueError):
        model.set_target(np.array([0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError):
        model.set_target(np.array([0.0, 0.0, 0.0]))


def test_from_robot_reads_the_steering_limits():
    class Robot:
        steering_rate_limit_rad_s = 5.2
        steering_accel_limit_rad_s2 = 150.0
        steering_min_rad = -1.0
        steering_max_rad = 1.2
    lim = ServoLimits.from_robot(Robot(), 50.0)
    assert (lim.rate_limit_rad_s, lim.accel_limit_rad_s2, lim.min_rad, lim.max_rad,
            lim.position_gain_1_s) == (5.2, 150.0, -1.0, 1.2, 50.0)
    assert servo_model.DEFAULT_POSITION_GAIN_1_S == ServoLimits(1.0, 1.0, -1.0, 1.0)\
        .position_gain_1_s
