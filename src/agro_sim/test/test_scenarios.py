"""Scenarios and their one table of overrides (no ROS).

Ranges, applicability, the hand's swing, and the facts the table shares with the robot
and the controller.
"""
import dataclasses
import math

import numpy as np
import pytest

from agro_common.robot_model import STANDARD_GRAVITY_M_S2
from agro_bringup.param_files import node_values, robot_params
from agro_common.rotations import euler_from_quat, quat_conjugate, quat_multiply, \
    quat_to_matrix
from agro_sim import scenarios
from agro_sim.scenarios import (FREEFALL_ALPHA_RAD, OVERRIDES, TOP_SPEED_M_S, HandSwing,
                                apply_overrides, get_scenario)

SAMPLE = {'float': lambda o: 0.5 * (o.low + o.high) + 0.1 * (o.high - o.low),
          'bool': lambda o: True, 'choice': lambda o: o.choices[0]}


@pytest.mark.parametrize('o', OVERRIDES, ids=lambda o: o.name)
def test_every_override_changes_the_scenario_it_applies_to(o):
    sc = get_scenario('ledge')
    out = apply_overrides(sc, {o.name: SAMPLE[o.kind](o)})
    if o.name != 'terrain':               # the rigid floor is the ledge's own already
        assert out != sc, o.name


@pytest.mark.parametrize('o', [o for o in OVERRIDES if o.kind == 'float'],
                         ids=lambda o: o.name)
@pytest.mark.parametrize('bad', ['below', 'above', 'nan', 'inf'])
def test_every_number_has_a_physical_range(o, bad):
    value = {'below': o.low - 1e-6 * max(1.0, abs(o.low)) - 1e-9,
             'above': o.high * 1e6 + 1.0, 'nan': math.nan, 'inf': math.inf}[bad]
    with pytest.raises(ValueError) as err:
        apply_overrides(get_scenario('ledge'), {o.name: value}, label=lambda x: x.flag)
    msg = str(err.value)
    assert o.flag in msg and '\n' not in msg


def test_the_issues_nonsense_throws_are_refused():
    for name, values in [('ledge', {'roll_rate_deg_s': 1e6}), ('ledge', {'height_m': 1e308}),
                         ('ledge', {'forward_speed_m_s': 1e6}),
                         ('ground', {'height_m': 5.0}), ('ground', {'height_m': 1.0}),
                         ('bumps', {'roll_deg': 10.0}), ('ground', {'up_speed_m_s': 1.0})]:
        with pytest.raises(ValueError):
            apply_overrides(get_scenario(name), values)
    with pytest.raises(ValueError):
        get_scenario('')


def test_drive_off_height_is_the_ledge():
    sc = apply_overrides(get_scenario('drive-off'), {'height_m': 0.5})
    assert sc.ledge_height_m == 0.5 and sc.height_m == 0.0


def test_throw_speeds_and_rates_land_in_the_release_state():
    sc = apply_overrides(get_scenario('drop'), {
        'forward_speed_m_s': 1.0, 'side_speed_m_s': -0.5, 'up_speed_m_s': 2.0,
        'roll_rate_deg_s': 10.0, 'pitch_rate_deg_s': -20.0, 'yaw_rate_deg_s': 30.0})
    assert sc.velocity_m_s == (1.0, -0.5, 2.0)
    assert np.allclose(np.degrees(sc.rate_rad_s), (10.0, -20.0, 30.0))
    assert sc.operator_speed_m_s == 1.0


def test_unknown_override_and_pad_are_refused_with_one_line():
    with pytest.raises(ValueError, match='unknown scenario override'):
        apply_overrides(get_scenario('drop'), {'hieght_m': 1.0})
    if 'pad' not in scenarios.SUPPORTED_TERRAINS:
        with pytest.raises(ValueError, match='not in this simulator yet'):
            apply_overrides(get_scenario('drop'), {'terrain': 'pad'})


def test_the_ranges_agree_with_the_robot_and_the_controller():
    robot = robot_params()
    assert TOP_SPEED_M_S == pytest.approx(robot.motor_no_load_speed_rad_s *
                                          robot.wheel_radius_m, rel=0.01)
    alpha = node_values('attitude_controller')['freefall_alpha_rad']
    assert FREEFALL_ALPHA_RAD == pytest.approx(alpha)


def test_scenarios_do_not_open_files(monkeypatch):
    import builtins
    import importlib

    def no_open(*a, **k):
        raise AssertionError(f'scenarios opened a file: {a}')
    monkeypatch.setattr(builtins, 'open', no_open)
    importlib.reload(scenarios)


# ----------------------------------------------------------------------------- the hand
def _swing():
    return HandSwing.of(get_scenario('throw'), (0.05, -0.02, 0.03))


def test_the_swing_reaches_the_release_state_smoothly():
    h = _swing()
    sc = get_scenario('throw')
    f0, w0, q0 = h.imu_truth(-10.0)                       # on the fixture: at rest, 1 g
    assert np.linalg.norm(f0) == pytest.approx(STANDARD_GRAVITY_M_S2)
    assert np.allclose(w0, 0.0)
    f1, w1, q1 = h.imu_truth(0.0)                         # at release: the release state
    assert np.allclose(w1, sc.rate_rad_s)
    assert np.allclose(np.degrees(euler_from_quat(q1[None])[0]),
                       np.degrees([sc.roll_rad, sc.pitch_rad, sc.yaw_rad]), atol=1e-9)
    peak = max(np.linalg.norm(h.imu_truth(t)[0]) for t in np.linspace(-h.duration_s, 0, 200))
    assert peak / STANDARD_GRAVITY_M_S2 > 2.5            # several g of arm swing


def test_the_swing_rates_are_the_derivative_of_its_attitude():
    h = _swing()
    dt = 1e-6
    for t in np.linspace(-0.9 * h.duration_s, -0.05 * h.duration_s, 5):
        _, w, q0 = h.imu_truth(t)
        _, _, q1 = h.imu_truth(t + dt)
        dq = quat_multiply(quat_conjugate(q0[None]), q1[None])[0]
        assert np.allclose(2.0 * dq[:3] / dt, w, atol=1e-4)


def test_the_swing_integrates_to_the_release_velocity():
    h = dataclasses.replace(_swing(), imu_b=np.zeros(3), rate_b=np.zeros(3))
    ts = np.linspace(-h.duration_s, 0.0, 20001)
    g = np.array([0.0, 0.0, STANDARD_GRAVITY_M_S2])
    # at the CoM without rotation, specific force + gravity is the hand's acceleration
    rot = quat_to_matrix(h.q_release[None])[0]
    acc = np.array([rot @ h.imu_truth(t)[0] - g for t in ts])
    v = np.trapezoid(acc, ts, axis=0)
    assert np.allclose(v, h.velocity_w, atol=1e-6)
