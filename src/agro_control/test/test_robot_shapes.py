"""The robot's 3D shapes sit where the physics puts the wheels, and turn with the steering."""
import math

import numpy as np
import pytest

from agro_common.robot_model import WHEEL_NAMES
from agro_control.robot_shapes import box_corners, cylinder_rims, robot_shapes
from agro_common.rotations import quat_from_euler, rotate


def _wheels(shapes):
    return [s for s in shapes if s.part == 'wheel']


def test_wheels_where_the_simulator_puts_them(params):
    from agro_sim.scenarios import get_scenario
    from agro_sim.simulation import Simulation
    sim = Simulation(params, [get_scenario('drop')])
    sim.step(5)
    x_b, _ = sim.base_pose()
    _, _, q = sim.imu_truth()
    shapes = robot_shapes(params, x_b[0], q[0], sim.state.delta[0], np.zeros(4))
    truth = sim.dyn.wheel_centres_w(sim.state, sim.kin)[0]
    got = np.array([s.centre_m for s in _wheels(shapes)])
    assert np.allclose(got, truth, atol=1e-9)


def test_steering_turns_the_axle_and_spin_turns_the_spoke(params):
    level = quat_from_euler(0.0, 0.0, 0.0)
    delta = np.radians([45.0, -45.0, 45.0, -45.0])
    a = robot_shapes(params, [0, 0, 1], level, delta, np.zeros(4))
    for s, d in zip(_wheels(a), delta):
        axis = rotate(s.quat_xyzw, np.array([0.0, 0.0, 1.0]))      # cylinder axis
        assert np.allclose(np.abs(axis), np.abs([-math.sin(d), math.cos(d), 0.0]), atol=1e-12)
    b = robot_shapes(params, [0, 0, 1], level, delta, np.full(4, 0.5 * math.pi))
    for sa, sb in zip([s for s in a if s.part == 'spoke'], [s for s in b if s.part == 'spoke']):
        ua = rotate(sa.quat_xyzw, np.array([1.0, 0.0, 0.0]))
        ub = rotate(sb.quat_xyzw, np.array([1.0, 0.0, 0.0]))
        assert abs(float(ua @ ub)) < 1e-12, 'a quarter turn of the wheel turns the spoke 90 deg'


def test_level_robot_on_its_wheels_has_them_touching_the_floor(params):
    r = params.wheel_radius_m
    shapes = robot_shapes(params, [0.3, -0.2, r], quat_from_euler(0, 0, 0.4), np.zeros(4),
                          np.zeros(4))
    for s in _wheels(shapes):
        rims = cylinder_rims(s, 64)
        assert rims[..., 2].min() == pytest.approx(0.0, abs=2e-3)
    chassis = box_corners(shapes[0])
    assert chassis[:, 2].min() == pytest.approx(r - params.chassis_bottom_m)
    assert [s.name for s in _wheels(shapes)] == [f'{n}_wheel' for n in WHEEL_NAMES]


def test_bad_shapes_refused(params):
    with pytest.raises(ValueError):
        robot_shapes(params, [0, 0], [0, 0, 0, 1], np.zeros(4), np.zeros(4))
