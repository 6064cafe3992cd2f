"""Kinematics against hand-computed cases (docs/MODEL.md conventions)."""
import math

import numpy as np
import pytest

from agro_control import kinematics as k

SQRT2 = math.sqrt(2.0)


def test_reaction_torque_wheels_forward_is_pure_pitch():
    # delta = 0: axle n_i = (0, 1, 0); base gets -tau_i n_i -> tau_y = -sum(tau)
    np.testing.assert_allclose(k.base_torque([1, 2, 3, 4], [0, 0, 0, 0]), [0.0, -10.0],
                               atol=1e-12)


def test_reaction_torque_wheels_sideways_is_pure_roll():
    # delta = +90 deg: n_i = (-1, 0, 0) -> tau_x = +sum(tau)
    half_pi = math.pi / 2
    np.testing.assert_allclose(k.base_torque([1, 2, 3, 4], [half_pi] * 4), [10.0, 0.0],
                               atol=1e-12)


def test_alpha_beta_layout_and_inverse():
    d = k.steering_from_alpha_beta(0.3, -0.1)
    # FR and RL get beta + alpha, FL and RR beta - alpha
    np.testing.assert_allclose(d, [0.2, -0.4, 0.2, -0.4])
    assert k.alpha_beta_from_steering(d) == pytest.approx((0.3, -0.1))


def test_isotropic_configuration_matches_the_model():
    # alpha = pi/4, beta = 0, tau_1 = tau_3 = u1, tau_2 = tau_4 = u2:
    # tau_x = sqrt2 (u1 - u2), tau_y = -sqrt2 (u1 + u2)
    u1, u2 = 1.5, -0.5
    d = k.steering_from_alpha_beta(math.pi / 4, 0.0)
    np.testing.assert_allclose(k.base_torque([u1, u2, u1, u2], d),
                               [SQRT2 * (u1 - u2), -SQRT2 * (u1 + u2)], atol=1e-12)


@pytest.mark.parametrize('alpha,beta', [(0.2, 0.0), (math.pi / 4, 0.3), (1.2, -0.4)])
def test_j_tau_agrees_with_general_map(alpha, beta):
    u = np.array([0.7, -1.3])
    d = k.steering_from_alpha_beta(alpha, beta)
    j = k.j_tau(alpha, beta)
    np.testing.assert_allclose(j[:2, :2] @ u, k.base_torque([u[0], u[1], u[0], u[1]], d),
                               atol=1e-12)
    assert np.linalg.det(j[:2, :2]) == pytest.approx(-4.0 * math.sin(2 * alpha))


def test_j_tau_inverse_is_exact_away_from_singularities():
    inv = k.j_tau_inverse(math.pi / 4, 0.1, damping_nm=0.0)
    np.testing.assert_allclose(inv @ k.j_tau(math.pi / 4, 0.1), np.eye(3), atol=1e-12)


@pytest.mark.parametrize('alpha', [0.0, math.pi / 2, -math.pi / 2])
def test_singular_configurations_stay_finite(alpha):
    inv = k.j_tau_inverse(alpha, 0.0, damping_nm=1e-3)
    assert np.all(np.isfinite(inv))
    assert np.abs(inv).max() < 1e3
    d = k.steering_from_alpha_beta(alpha, 0.0)
    # the axis with authority is still served exactly (up to the damping)
    if alpha == 0.0:
        tau = k.damped_allocation(d, [5.0, -8.0], 1e-3)   # no roll authority at all
        np.testing.assert_allclose(tau, [2.0] * 4, atol=1e-5)
    else:
        tau = k.damped_allocation(d, [8.0, 5.0], 1e-3)    # no pitch authority
        np.testing.assert_allclose(k.base_torque(tau, d)[0], 8.0, atol=1e-5)


def test_near_singular_allocation_is_bounded_by_the_damping():
    d = k.steering_from_alpha_beta(1e-6, 0.0)
    t = np.array([5.0, 0.0])
    tau = k.damped_allocation(d, t, damping_nm=0.01)
    # damped least squares: |tau| <= |t| / (2 damping)
    assert np.linalg.norm(tau) <= np.linalg.norm(t) / (2 * 0.01) + 1e-9


def test_ik_straight_ahead(params):
    angles, speeds = k.inverse_kinematics(params, 1.0, 0.0, 0.0, [0.0] * 4)
    np.testing.assert_allclose(angles, 0.0)
    np.testing.assert_allclose(speeds, 1.0 / params.wheel_radius_m)


def test_ik_reverse_does_not_turn_the_wheels(params):
    # backwards: the wheels stay at 0 and spin backwards instead of turning by 180 deg
    angles, speeds = k.inverse_kinematics(params, -1.0, 0.0, 0.0, [0.0] * 4)
    np.testing.assert_allclose(angles, 0.0)
    np.testing.assert_allclose(speeds, -1.0 / params.wheel_radius_m)


def test_ik_picks_the_shorter_way(params):
    # ahead = atan2(1, -1) = 135 deg is outside +-90: steer to -45 deg and reverse
    angles, speeds = k.inverse_kinematics(params, -1.0, 1.0, 0.0, [0.0] * 4)
    np.testing.assert_allclose(angles, -math.pi / 4)
    np.testing.assert_allclose(speeds, -SQRT2 / params.wheel_radius_m)
    # ahead = -30 deg from a wheel at +80 deg: -30 (turn 110) or 150 (out of range) -> -30
    v = (math.cos(-math.pi / 6), math.sin(-math.pi / 6))
    angles, speeds = k.inverse_kinematics(params, v[0], v[1], 0.0, [math.radians(80)] * 4)
    np.testing.assert_allclose(angles, -math.pi / 6)
    assert np.all(speeds > 0)


def test_ik_sideways_tie_spins_forward(params):
    angles, speeds = k.inverse_kinematics(params, 0.0, 0.5, 0.0, [0.0] * 4)
    np.testing.assert_allclose(angles, math.pi / 2)
    np.testing.assert_allclose(speeds, 0.5 / params.wheel_radius_m)


def test_ik_turn_in_place_hand_computed(params):
    a2, b2 = params.wheelbase_m / 2, params.track_m / 2
    angles, speeds = k.inverse_kinematics(params, 0.0, 0.0, 1.0, [0.0] * 4)
    # FR at (a/2, -b/2): v = (b/2, a/2); FL at (a/2, b/2): v = (-b/2, a/2) -> reversed;
    # the wheel centres are c further out along the (radial) axles
    phi = math.atan2(a2, b2)
    s = (math.hypot(a2, b2) + params.steering_offset_m) / params.wheel_radius_m
    np.testing.assert_allclose(angles, [phi, -phi, phi, -phi])
    np.testing.assert_allclose(speeds, [s, -s, -s, s])
    # the motion is right: each wheel's rolling velocity equals the rigid-body velocity of
    # its centre
    roll_dir = np.column_stack([np.cos(angles), np.sin(angles)])
    centres = params.steering_positions_m[:, :2] + (params.axle_side * params.steering_offset_m
                                                    )[:, None] * k.axle_directions(angles)[:, :2]
    rigid = np.column_stack([-centres[:, 1], centres[:, 0]])   # wz = 1 about z
    np.testing.assert_allclose(roll_dir * (speeds * params.wheel_radius_m)[:, None], rigid,
                               atol=1e-12)


def test_ik_zero_speed_keeps_the_current_angle(params):
    angles, speeds = k.inverse_kinematics(params, 0.0, 0.0, 0.0, [0.1, 0.2, -0.3, 0.4])
    np.testing.assert_allclose(angles, [0.1, 0.2, -0.3, 0.4])
    np.testing.assert_allclose(speeds, 0.0)
