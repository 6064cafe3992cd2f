"""Physics checks of the simulator core.

What nature conserves, the reaction-torque map, actuator limits, drops, contact and
driving.
"""
import dataclasses
import math

import numpy as np
import pytest

from agro_common.robot_model import STANDARD_GRAVITY_M_S2
from agro_bringup.param_files import robot_params
from agro_common.rotations import euler_from_quat
from agro_sim.dynamics import MODE_TORQUE, MODE_VELOCITY
from agro_sim.scenarios import FREEFALL_STEERING_RAD, get_scenario
from agro_sim.simulation import Simulation

ROBOT = robot_params()


def airborne(height_m=5.0, **changes):
    """Return a robot released at once, high above the floor."""
    sc = dataclasses.replace(get_scenario('flat-drop'), height_m=height_m, hold_time_s=0.0,
                             **changes)
    return Simulation(ROBOT, [sc])


def test_random_torques_and_steering_conserve_angular_momentum():
    rng = np.random.default_rng(7)
    sim = airborne(height_m=20.0, rate_rad_s=(0.3, -0.2, 0.1))
    h0 = sim.total_angular_momentum_w()[0].copy()
    q0 = sim.state.q.copy()
    for k in range(1000):                       # 1 s at 1 kHz
        if k % 50 == 0:
            sim.set_wheel_command(MODE_TORQUE, rng.uniform(-12.0, 12.0, (1, 4)))
            sim.set_steering_command(rng.uniform(-1.2, 1.2, (1, 4)))
        sim.step()
    assert sim.touchdown() is None
    h1 = sim.total_angular_momentum_w()[0]
    assert np.linalg.norm(h1 - h0) <= 1e-6 * np.linalg.norm(h0)
    # the wheels really did something: wheel speeds built up and the base turned
    assert np.max(np.abs(sim.kin.wheel_speed)) > 20.0
    assert np.degrees(np.max(np.abs(euler_from_quat(sim.state.q) - euler_from_quat(q0)))) > 5.0


def test_reaction_torque_map_at_rest_matches_model():
    """Zero wheel speed, alpha = 45 deg held, small rates.

    The base angular acceleration is the docs/MODEL.md map tau_x = sum tau_i
    sin(delta_i), tau_y = -sum tau_i cos(delta_i) through the whole system's effective
    inertia.
    """
    sim = airborne(height_m=20.0)
    tau = np.array([3.0, -1.0, 2.0, 0.5])
    sim.set_wheel_command(MODE_TORQUE, tau[None])
    sim.set_steering_command(np.array(FREEFALL_STEERING_RAD)[None])
    w0 = sim.kin.omega_b[0].copy()
    dt = 1e-3
    sim.step()
    measured = (sim.kin.omega_b[0] - w0) / dt
    delta = np.array(FREEFALL_STEERING_RAD)
    torque = np.array([np.sum(tau * np.sin(delta)), -np.sum(tau * np.cos(delta)), 0.0])
    # effective inertia by hand: base + four point masses at the wheel centres (parallel
    # axis about the system CoM, which is the base CoM for this symmetric pose) + each
    # module's diametral inertia about axes other than its axle
    a2, b2, c = ROBOT.wheelbase_m / 2, ROBOT.track_m / 2, ROBOT.steering_offset_m
    j = np.diag(ROBOT.base_inertia_kg_m2).astype(float)
    side = [-1, 1, 1, -1]
    for i, (x, y) in enumerate([(a2, -b2), (a2, b2), (-a2, b2), (-a2, -b2)]):
        n = np.array([-math.sin(delta[i]), math.cos(delta[i]), 0.0])
        r = np.array([x, y, 0.0]) + side[i] * c * n
        j += ROBOT.wheel_module_mass_kg * (r @ r * np.eye(3) - np.outer(r, r))
        j += ROBOT.wheel_diametral_inertia_kg_m2 * (np.eye(3) - np.outer(n, n))
    expected = np.linalg.solve(j, torque)
    assert np.allclose(measured[:2], expected[:2], rtol=0.01)
    assert abs(measured[2]) < 0.01 * np.linalg.norm(expected)


def test_wheel_at_no_load_speed_gets_no_more_torque_that_way():
    sim = airborne(height_m=50.0)
    sim.set_wheel_command(MODE_TORQUE, np.full((1, 4), 12.0))
    sim.step(1500)
    speed = sim.kin.wheel_speed[0]
    assert np.all(speed <= ROBOT.motor_no_load_speed_rad_s + 1e-6)
    assert np.all(speed > 0.95 * ROBOT.motor_no_load_speed_rad_s)
    tau = sim.dyn.motor_torque_nm(np.array([MODE_TORQUE]), np.full((1, 4), 12.0),
                                  np.full((1, 4), ROBOT.motor_no_load_speed_rad_s))
    assert np.all(tau == 0.0)
    braking = sim.dyn.motor_torque_nm(np.array([MODE_TORQUE]), np.full((1, 4), -12.0),
                                      np.full((1, 4), ROBOT.motor_no_load_speed_rad_s))
    assert np.all(braking == -12.0)


def test_steering_servo_is_rate_limited():
    sim = airborne(height_m=20.0, steering_rad=(0.0, 0.0, 0.0, 0.0))
    sim.set_steering_command(np.array(FREEFALL_STEERING_RAD)[None])
    sim.step(100)
    assert np.all(np.abs(sim.state.delta_dot) <= ROBOT.steering_rate_limit_rad_s + 1e-9)
    assert np.all(np.abs(sim.state.delta[0]) < math.pi / 4)
    sim.step(200)
    assert np.allclose(sim.state.delta[0], FREEFALL_STEERING_RAD, atol=1e-6)


@pytest.mark.parametrize('height_m, expected_s', [(1.2, 0.495), (0.85, 0.416)])
def test_uncontrolled_drop_touches_down_at_free_fall_time(height_m, expected_s):
    sc = dataclasses.replace(get_scenario('drop'), height_m=height_m)
    sim = Simulation(ROBOT, [sc])
    while sim.touchdown() is None:
        sim.step()
    td = sim.touchdown()
    assert td.release_time_s == pytest.approx(sc.hold_time_s, abs=1e-9)
    assert td.touchdown_time_s - td.release_time_s == pytest.approx(expected_s, abs=0.002)
    # nothing acted on the base in the air: the attitude is unchanged
    assert math.degrees(td.roll_rad) == pytest.approx(16.0, abs=0.01)
    assert math.degrees(td.pitch_rad) == pytest.approx(-23.0, abs=0.01)


def test_flat_drop_lands_on_all_wheels_penetrates_little_and_comes_to_rest():
    sim = Simulation(ROBOT, [get_scenario('flat-drop')])
    while sim.touchdown() is None:
        sim.step()
    t_touch = sim.time_s

    def at_rest():
        _, vel = sim.base_pose()
        return np.linalg.norm(vel) < 0.01 and np.linalg.norm(sim.kin.omega_b) < 0.01

    while not at_rest() and sim.time_s - t_touch < 2.0:
        sim.step(10)
    assert sim.time_s - t_touch <= 1.0                  # at rest within 1 s of touchdown
    td = sim.touchdown()
    assert td.peak_accel_g > 3.0
    assert td.max_penetration_m < 0.02
    assert td.contact_spread_s < 0.002
    sim.step(200)
    assert at_rest()                                    # and stays there


def test_drop_onto_one_wheel_reports_that_wheel_first():
    # rolled right and pitched nose-down: the front-right wheel is lowest
    sc = dataclasses.replace(get_scenario('drop'), roll_rad=math.radians(10.0),
                             pitch_rad=math.radians(12.0))
    sim = Simulation(ROBOT, [sc])
    while sim.touchdown() is None:
        sim.step()
    assert sim.touchdown().first_wheel_name == 'front_right'


def test_imu_reads_one_g_up_and_no_rate_at_rest():
    sim = Simulation(ROBOT, [get_scenario('ground')])
    sim.step(300)
    f_b, w_b, _ = sim.imu_truth()
    assert f_b[0] == pytest.approx([0.0, 0.0, STANDARD_GRAVITY_M_S2], abs=1e-3)
    assert np.allclose(w_b[0], 0.0, atol=1e-4)


def test_imu_reads_zero_in_free_fall():
    sim = airborne(height_m=5.0)
    sim.step(50)
    f_b, _, _ = sim.imu_truth()
    assert np.linalg.norm(f_b[0]) < 1e-6


def test_velocity_commands_drive_at_the_commanded_speed():
    sim = Simulation(ROBOT, [get_scenario('ground')])
    speed_m_s = 1.5
    sim.set_wheel_command(MODE_VELOCITY, np.full((1, 4), speed_m_s / ROBOT.wheel_radius_m))
    sim.step(2000)
    _, vel = sim.base_pose()
    assert vel[0, 0] == pytest.approx(speed_m_s, rel=0.02)
    assert abs(vel[0, 1]) < 0.01


def test_drive_off_the_ledge_leaves_it_ballistic():
    """Driving off at 2.5 m/s.

    The front wheels go over, the robot tips nose-down about its rear wheels on the
    edge, then leaves the ledge in free fall and lands beyond it.
    """
    sc = get_scenario('drive-off')
    sim = Simulation(ROBOT, [sc])
    sim.set_wheel_command(MODE_VELOCITY, np.full((1, 4), 2.5 / ROBOT.wheel_radius_m))
    while sim.in_contact[0].any() and sim.time_s < 3.0:
        sim.step()
    sim.step(5)
    f_b, _, q = sim.imu_truth()
    assert np.linalg.norm(f_b[0]) < 0.05            # ballistic: the IMU reads ~0
    _, vel = sim.base_pose()
    assert vel[0, 0] == pytest.approx(2.5, abs=0.1)
    pitch = euler_from_quat(q)[0, 1]
    assert math.radians(10.0) < pitch < math.radians(45.0)  # tipped nose down on the edge
    while sim.touchdown() is None and sim.time_s < 4.0:
        sim.step()
    td = sim.touchdown()
    assert td is not None and 0.2 < td.touchdown_time_s - td.release_time_s < 0.6
    pos, _ = sim.base_pose()
    assert pos[0, 0] > sc.ledge_edge_x_m


def test_batch_matches_single_throws():
    """20 throws in one batch through landing and rolling, against three of them stepped alone.

    Past _SMALL, so the arithmetic takes the large-batch paths.
    """
    scs = [dataclasses.replace(get_scenario('drop'), hold_time_s=0.0, height_m=0.1,
                               roll_rad=0.01 * i) for i in range(20)]
    batch = Simulation(ROBOT, scs)
    batch.set_wheel_command(MODE_TORQUE, np.array([[2.0, -1.0, 1.5, 0.0]] * len(scs)))
    batch.step(300)
    assert np.isfinite(batch.touchdown_time_s).all()       # every robot has landed
    for i in (0, 7, 19):
        one = Simulation(ROBOT, [scs[i]])
        one.set_wheel_command(MODE_TORQUE, np.array([[2.0, -1.0, 1.5, 0.0]]))
        one.step(300)
        assert np.allclose(one.state.q[0], batch.state.q[i], atol=1e-12)
        assert np.allclose(one.state.x_c[0], batch.state.x_c[i], atol=1e-12)
        assert np.allclose(one.kin.wheel_speed[0], batch.kin.wheel_speed[i], atol=1e-9)


