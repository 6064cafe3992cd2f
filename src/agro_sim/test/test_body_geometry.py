"""The whole robot collides: upside down, on its side, and how it rests (hand-computed).

The geometry is robot.yaml's (docs/SIMULATOR.md, "Collision geometry"); every expected
time and height below is worked out from those numbers by hand, not by the simulator.
"""
import dataclasses
import math

import numpy as np
import pytest

from agro_common.robot_model import STANDARD_GRAVITY_M_S2
from agro_common.rotations import euler_from_quat
from agro_bringup.param_files import robot_params
from agro_sim.dynamics import MODE_VELOCITY, PART_NAMES
from agro_sim.scenarios import DRIVING_STEERING_RAD, FREEFALL_ALPHA_RAD, get_scenario
from agro_sim.simulation import Simulation

ROBOT = robot_params()
H_M = 0.5
G = STANDARD_GRAVITY_M_S2


def _drop(roll_rad, steering=None, steps=3000):
    kw = dict(hold_time_s=0.0, roll_rad=roll_rad, height_m=H_M)
    if steering is not None:
        kw['steering_rad'] = steering
    sim = Simulation(ROBOT, [dataclasses.replace(get_scenario('flat-drop'), **kw)])
    sim.set_wheel_command(MODE_VELOCITY, np.zeros((1, 4)))    # the wheels held, as on GROUND
    sim.step(steps)
    return sim


def _at_rest(sim):
    _, vel = sim.base_pose()
    return np.linalg.norm(vel[0]) < 1e-3 and np.linalg.norm(sim.kin.omega_b[0]) < 1e-3


def test_upside_down_lands_on_its_tail_pillar_and_rests_on_it_and_the_front_wheel_tops():
    """Dropped upside down from 0.5 m (its lowest point: the tail pillar's top).

    The pillar (0.23 m above base_link) stands higher than the wheel tops (r = 0.0826 m)
    and the handle (0.13 m), so it strikes first, after the free fall of 0.5 m. The robot
    then tips forward over the pillar's front edge (x = -0.17 m; the CoM, at x = 0, is
    ahead of it) until the front wheels' tops touch: at rest at the pitch theta where the
    pillar's front corners and the front discs' lowest rim points are level,

        0.17 sin(theta) - 0.23 cos(theta) = -x_w sin(theta) - r sqrt(1 - sin^2(delta) sin^2(theta))

    (upside down, a base point (x, z) sits at -x sin(theta) - z cos(theta) below the base
    origin; the front wheel centres at x_w = a/2 + c sin 45 deg with the steering at
    delta = +-45 deg), and the base's centre of mass at the pillar corners' depth.
    """
    r = ROBOT.wheel_radius_m
    assert ROBOT.tail_pillar_top_m > max(ROBOT.handle_top_m, r, ROBOT.chassis_top_m)
    sim = _drop(math.pi)
    td = sim.touchdown()
    assert td is not None
    t_fall = math.sqrt(2.0 * H_M / G)
    assert t_fall <= td.touchdown_time_s - td.release_time_s < t_fall + sim.dt_s + 1e-9
    assert td.peak_part_force_n[PART_NAMES.index('tail_pillar')] > 0.0
    assert td.body_strike[0] == 'tail_pillar'
    assert _at_rest(sim)
    # the hand computation of the rest
    x_p = ROBOT.tail_pillar_position_m[0] + ROBOT.tail_pillar_half_size_m    # -0.17
    z_p = ROBOT.tail_pillar_top_m
    x_w = 0.5 * ROBOT.wheelbase_m + ROBOT.steering_offset_m * math.sin(FREEFALL_ALPHA_RAD)
    s2 = math.sin(FREEFALL_ALPHA_RAD) ** 2

    def gap(th):
        pillar = -x_p * math.sin(th) - z_p * math.cos(th)
        wheel = -x_w * math.sin(th) - r * math.sqrt(1.0 - s2 * math.sin(th) ** 2)
        return pillar - wheel

    lo, hi = 0.0, 0.6
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if gap(mid) < 0.0 else (lo, mid)
    theta = 0.5 * (lo + hi)
    height = x_p * math.sin(theta) + z_p * math.cos(theta)
    roll, pitch, _ = np.degrees(euler_from_quat(sim.state.q)[0])
    assert abs(abs(roll) - 180.0) < 0.2
    assert pitch == pytest.approx(math.degrees(theta), abs=0.2)     # 16.6 deg
    pos, _ = sim.base_pose()
    # the tyres' and the pillar's springs sag by well under a millimetre
    assert pos[0, 2] == pytest.approx(height, abs=1.0e-3)           # 0.172 m
    assert list(sim.in_contact[0]) == [True, True, False, False]     # the front wheels
    assert sim.chassis_contact[0]                                    # and the pillar


def test_on_its_side_it_rests_on_its_wheel_discs():
    """Dropped on its right side, steering at 0: the wheel discs lie flat on the floor.

    The outer faces of the right wheels are the lowest part (b/2 + c = 0.29 m from the
    centre line, the steering modules' outer sides 0.25 m, the chassis side 0.15 m). It
    lands after the free fall of 0.5 m and rests there with the base's centre of mass
    b/2 + c above the floor, the base level about its roll axis at 90 deg.
    """
    sim = _drop(0.5 * math.pi, steering=DRIVING_STEERING_RAD)
    td = sim.touchdown()
    t_fall = math.sqrt(2.0 * H_M / G)
    assert t_fall <= td.touchdown_time_s - td.release_time_s < t_fall + sim.dt_s + 1e-9
    assert _at_rest(sim)
    roll, pitch, _ = np.degrees(euler_from_quat(sim.state.q)[0])
    assert roll == pytest.approx(90.0, abs=0.2) and pitch == pytest.approx(0.0, abs=0.2)
    pos, _ = sim.base_pose()
    assert pos[0, 2] == pytest.approx(0.5 * ROBOT.track_m + ROBOT.steering_offset_m,
                                      abs=1.0e-3)
    assert list(sim.in_contact[0]) == [True, False, False, True]    # front and rear right
    assert not sim.chassis_contact[0]
    assert td.body_strike is None


def test_upright_drop_is_the_wheels_alone():
    """A level drop lands on its tyres, and no body part ever touches."""
    sim = _drop(0.0, steps=1500)
    td = sim.touchdown()
    assert td.body_strike is None and all(f > 0.0 for f in td.peak_wheel_force_n)
    assert _at_rest(sim)
    pos, _ = sim.base_pose()
    assert pos[0, 2] == pytest.approx(ROBOT.wheel_radius_m, abs=1.5e-3)
