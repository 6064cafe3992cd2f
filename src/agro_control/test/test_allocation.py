"""Bounded least-squares allocation: limits, optimality, and why not clip or scale."""
import math

import numpy as np
import pytest

from agro_control import allocation as al
from agro_control import kinematics as k


@pytest.fixture
def allocator(params, control_defaults):
    return al.TorqueAllocator.from_mapping(params, control_defaults)


def test_back_emf_bounds(params):
    tmax, w0 = params.motor_torque_limit_nm, params.motor_no_load_speed_rad_s
    lo, hi = al.wheel_torque_bounds(params, [0.0, 0.5 * w0, -0.5 * w0, 1.2 * w0])
    np.testing.assert_allclose(hi, [tmax, 0.5 * tmax, tmax, 0.0])
    np.testing.assert_allclose(lo, [-tmax, -tmax, -0.5 * tmax, -tmax])


def test_within_limits_equals_the_minimum_norm_solution(allocator):
    d = k.steering_from_alpha_beta(math.pi / 4, 0.0)
    t = np.array([4.0, -6.0])
    r = allocator.allocate(t, d, np.zeros(4))
    b = k.reaction_matrix(d)
    np.testing.assert_allclose(r.wheel_torque_nm, b.T @ np.linalg.solve(b @ b.T, t), atol=1e-5)
    np.testing.assert_allclose(r.achieved_torque_nm, t, atol=1e-5)
    assert not r.saturated
    # the paper's symmetric application: tau_1 = tau_3, tau_2 = tau_4
    assert r.wheel_torque_nm[0] == pytest.approx(r.wheel_torque_nm[2])
    assert r.wheel_torque_nm[1] == pytest.approx(r.wheel_torque_nm[3])


def test_optimal_against_a_brute_force_grid(params, allocator):
    rng = np.random.default_rng(7)
    for _ in range(40):
        d = rng.uniform(-1.5, 1.5, 4)
        t = rng.uniform(-60.0, 60.0, 2)
        w = rng.uniform(-150.0, 150.0, 4)
        r = allocator.allocate(t, d, w)
        lo, hi = al.wheel_torque_bounds(params, w)        # the motor limits, not its own
        assert np.allclose(r.lower_nm, lo) and np.allclose(r.upper_nm, hi)
        assert np.all(r.wheel_torque_nm >= r.lower_nm - 1e-9)
        assert np.all(r.wheel_torque_nm <= r.upper_nm + 1e-9)
        grid = np.array(np.meshgrid(*[np.linspace(r.lower_nm[i], r.upper_nm[i], 21)
                                      for i in range(4)])).reshape(4, -1)
        best = np.linalg.norm(k.reaction_matrix(d) @ grid - t[:, None], axis=0).min()
        assert np.linalg.norm(r.achieved_torque_nm - t) <= best + 1e-6


def test_beats_clip_and_scale_while_steering_swings(params, allocator):
    # alpha = 3 deg (steering just started its swing to 45 deg): roll authority is tiny
    d = k.steering_from_alpha_beta(math.radians(3), 0.0)
    t = np.array([20.0, -20.0])
    w = np.zeros(4)
    r = allocator.allocate(t, d, w)
    damping = allocator.damping_nm
    clipped = k.base_torque(al.clip_allocation(params, t, d, w, damping), d)
    scaled = k.base_torque(al.scale_allocation(params, t, d, w, damping), d)
    err = np.linalg.norm(r.achieved_torque_nm - t)
    assert err < np.linalg.norm(clipped - t) and err < np.linalg.norm(scaled - t)
    # the pitch the wheels can give is delivered (clip and scale lose most of it)
    assert r.achieved_torque_nm[1] == pytest.approx(-20.0, abs=1.0)
    assert abs(scaled[1]) < 5.0 and abs(clipped[1]) < 5.0


def test_null_space_slows_the_fastest_wheel(params, allocator):
    d = k.steering_from_alpha_beta(math.pi / 4, 0.0)
    t = np.array([0.0, -4.0])
    r = allocator.allocate(t, d, [100.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(r.achieved_torque_nm, t, atol=1e-4)
    # FR and RL share a column of B: the split between them favours slowing FR
    assert r.wheel_torque_nm[0] < r.wheel_torque_nm[2]


def test_saturated_flag_and_unsaturated_record(allocator):
    d = k.steering_from_alpha_beta(math.pi / 4, 0.0)
    r = allocator.allocate([200.0, 0.0], d, np.zeros(4))
    assert r.saturated
    assert np.max(np.abs(r.unsaturated_nm)) > np.max(np.abs(r.wheel_torque_nm))


@pytest.mark.parametrize('bad', ['torque', 'steering', 'speed'])
def test_non_finite_input_gives_zero_torque_not_an_exception(params, bad):
    from agro_control.allocation import TorqueAllocator
    a = TorqueAllocator(params, 1e-6, 0.5, 1e-3)
    nan = float('nan')
    torque = [nan, 1.0] if bad == 'torque' else [1.0, 1.0]
    steering = [nan, 0.7, -0.7, float('inf')] if bad == 'steering' else [0.7, -0.7, 0.7, -0.7]
    speed = [float('inf')] * 4 if bad == 'speed' else [0.0] * 4
    r = a.allocate(torque, steering, speed)
    assert list(r.wheel_torque_nm) == [0.0] * 4
    ok = a.allocate([1.0, 1.0], [0.7, -0.7, 0.7, -0.7], [0.0] * 4)   # and it goes on
    assert np.all(np.isfinite(ok.wheel_torque_nm)) and np.any(ok.wheel_torque_nm)


def test_axles_are_the_reaction_reversed_and_driving_axles_point_left():
    d = np.array([0.3, -0.7, 1.2, -1.5])
    n = k.axle_directions(d)
    np.testing.assert_allclose(n[:, :2].T, -k.reaction_matrix(d))
    np.testing.assert_allclose(n[:, 2], 0.0)
    np.testing.assert_allclose(k.axle_directions(np.zeros(4)), [[0.0, 1.0, 0.0]] * 4)
