"""Landings.

The compiled kernel against the numpy reference, the foam pad (energy, rest,
softness), the foam law, and the IMU's full-scale range.
"""
import dataclasses

import numpy as np
import pytest

from agro_common.robot_model import STANDARD_GRAVITY_M_S2
from agro_bringup.param_files import robot_params
from agro_sim.dynamics import MODE_TORQUE, MODE_VELOCITY
from agro_sim.imu_model import ImuModel, ImuNoise
from agro_sim.scenarios import get_scenario
from agro_sim.simulation import Simulation
from agro_sim.terrain import PadParams

ROBOT = robot_params()


def _run(sc, engine, steps, terrain=None, command=None, steer=None):
    sim = Simulation(ROBOT, [sc], engine=engine, terrain=terrain)
    if command is not None:
        sim.set_wheel_command(*command)
    if steer is not None:
        sim.set_steering_command(steer)
    sim.step(steps)
    return sim


CASES = {
    # name: scenario, steps, terrain, wheel command, steering command
    'drop, torques, steering swing': (
        dataclasses.replace(get_scenario('drop'), hold_time_s=0.05), 520, None,
        (MODE_TORQUE, np.array([[2.0, -1.0, 1.5, 0.0]])), np.array([[0.3, -0.2, 0.1, 0.0]])),
    'ledge corner contacts': (dataclasses.replace(get_scenario('drive-off'), start_x_m=-0.45),
                              1000, None, (MODE_VELOCITY, np.full((1, 4), 30.0)), None),
    'bumps': (dataclasses.replace(get_scenario('bumps'), start_x_m=0.6,
                                  velocity_m_s=(1.5, 0.0, 0.0)), 400, None,
              (MODE_VELOCITY, np.full((1, 4), 1.5 / ROBOT.wheel_radius_m)), None),
    'pad drop': (dataclasses.replace(get_scenario('pad-drop'), hold_time_s=0.0,
                                     height_m=0.3), 450, None, None, None),
    # the body: tail pillar and wheel tops (upside down), the wheel discs lying flat (on
    # its side), the chassis box's side faces and the pillar on the pad
    'upside down': (dataclasses.replace(get_scenario('flat-drop'), hold_time_s=0.0,
                                        height_m=0.2, roll_rad=3.0, pitch_rad=0.2),
                    600, None, None, None),
    'on its side': (dataclasses.replace(get_scenario('flat-drop'), hold_time_s=0.0,
                                        height_m=0.2, roll_rad=1.5707963267948966,
                                        steering_rad=(0.0, 0.0, 0.0, 0.0)),
                    500, None, (MODE_VELOCITY, np.zeros((1, 4))), None),
    'upside down on the pad': (dataclasses.replace(get_scenario('pad-drop'), hold_time_s=0.0,
                                                   height_m=0.2, roll_rad=2.0,
                                                   pitch_rad=0.3), 500, None, None, None),
}


@pytest.mark.parametrize('case', list(CASES))
def test_compiled_kernel_matches_the_numpy_reference(case):
    """Every contact path, the servo, the motors and the touchdown bookkeeping agree to rounding.

    The contact paths: wheels on floor, ledge edge and bumps, chassis, foam pad.
    """
    sc, steps, terrain, command, steer = CASES[case]
    fast = _run(sc, 'numba', steps, terrain, command, steer)
    ref = _run(sc, 'numpy', steps, terrain, command, steer)
    assert np.allclose(fast._y, ref._y, rtol=0.0, atol=1e-9)
    a, b = fast.touchdown(), ref.touchdown()
    if case != 'bumps':                             # it rolls over them
        assert a is not None and b is not None
        assert a.first_wheel == b.first_wheel
        assert a.touchdown_time_s == b.touchdown_time_s
        assert a.peak_accel_g == pytest.approx(b.peak_accel_g, rel=1e-9)
        assert np.array_equal(np.isnan(a.contact_time_s), np.isnan(b.contact_time_s))
        assert np.allclose(a.peak_wheel_force_n, b.peak_wheel_force_n, rtol=1e-7, atol=1e-6)
        assert np.allclose(a.peak_part_force_n, b.peak_part_force_n, rtol=1e-7, atol=1e-6)
    assert np.array_equal(fast.in_contact, ref.in_contact)
    assert np.array_equal(fast.chassis_contact, ref.chassis_contact)
    for x, y in zip(fast.imu_truth(), ref.imu_truth()):
        assert np.allclose(x, y, atol=1e-7)


@pytest.mark.parametrize('sc', [
    get_scenario('pad-drop'),
    # a gentle level drop: the foam's own hysteresis is nearly the only loss
    dataclasses.replace(get_scenario('flat-drop'), height_m=0.1, terrain='pad')],
    ids=['pad-drop', 'gentle level drop'])
def test_drop_onto_the_pad_dissipates_energy_and_comes_to_rest(sc):
    """Kinetic plus gravitational energy never exceeds what the robot was released with.

    The tyre and foam only store and lose energy; it is lower after every bounce than
    before it, and the robot ends at rest on the pad.
    """
    sim = Simulation(ROBOT, [sc])
    sim.step(int(round(sc.hold_time_s / sim.dt_s)))
    e0 = sim.mechanical_energy_j()[0]
    airborne_e = [e0]
    was_touching = False
    energies = []
    for _ in range(400):                            # 4 s
        sim.step(10)
        e = sim.mechanical_energy_j()[0]
        energies.append(e)
        touching = bool(sim.in_contact[0].any() or sim.chassis_contact[0])
        if was_touching and not touching:
            airborne_e.append(e)                    # a bounce: the contact has let go
        was_touching = touching
    assert sim.touchdown() is not None
    assert max(energies) <= e0 + 1e-6 * abs(e0)
    assert all(b <= a + 1e-6 * abs(e0) for a, b in zip(airborne_e, airborne_e[1:]))
    _, vel = sim.base_pose()
    assert np.linalg.norm(vel[0]) < 0.005
    assert np.linalg.norm(sim.kin.omega_b[0]) < 0.005
    drop_j = ROBOT.total_mass_kg * STANDARD_GRAVITY_M_S2 * sc.height_m
    assert e0 - energies[-1] > 0.9 * drop_j           # the drop's energy is gone


def test_pad_takes_the_hardness_out_of_a_landing():
    """The same level drop.

    On the pad the peak deceleration is lower and the wheels go much deeper (into
    the foam) than on the rigid floor, where only the tyre gives.
    """
    sc = get_scenario('flat-drop')
    rigid = Simulation(ROBOT, [sc], terrain='rigid')
    pad = Simulation(ROBOT, [sc], terrain='pad')
    for sim in (rigid, pad):
        sim.step(1500)
    r, p = rigid.touchdown(), pad.touchdown()
    assert p.peak_accel_g < 0.8 * r.peak_accel_g
    assert p.max_penetration_m > 5.0 * r.max_penetration_m


def test_foam_law_stiffens_as_it_compresses_and_unloads_lower():
    pad = PadParams.from_config()
    strain = np.linspace(0.3, 0.94, 50)
    sig, slope = pad.stress_pa(strain)
    assert np.all(np.diff(sig) > 0)
    assert np.all(np.diff(slope) > 0)                 # densification: ever stiffer
    assert slope[-1] > 20 * slope[0]
    sim = Simulation(ROBOT, [get_scenario('pad-drop')])
    d = np.full(3, 0.05)
    loading = sim.dyn.pad_wheel_force(d, np.full(3, 0.1))
    unloading = sim.dyn.pad_wheel_force(d, np.full(3, -0.1))
    assert unloading == pytest.approx(pad.unloading_ratio * loading, rel=0.02)


def _imu(noise=False):
    return ImuNoise.from_mapping({**{f'imu.{k}': v for k, v in {
        'noise': noise, 'accel_stddev_m_s2': 0.0392, 'gyro_stddev_rad_s': 0.00105,
        'orientation_stddev_rad': 0.00087, 'accel_bias_m_s2': [0.0] * 3,
        'gyro_bias_rad_s': [0.0] * 3, 'latency_s': 0.0}.items()}})


def test_imu_saturates_at_its_full_scale_range_and_says_so():
    """A drop on the rigid floor peaks far above the UM7's range.

    The readings stop at the range, the model says it clipped, and the simulator's true
    peak stays above it.
    """
    noise = _imu(noise=True)
    assert noise.accel_range_m_s2 == pytest.approx(8 * STANDARD_GRAVITY_M_S2, rel=1e-4)
    sim = Simulation(ROBOT, [get_scenario('drop')])
    imu = ImuModel(noise, sim.dt_s, seed=1)
    peak_read = 0.0
    for _ in range(1100):
        sim.step()
        imu.record(*[a[0] for a in sim.imu_truth()])
        peak_read = max(peak_read, float(np.max(np.abs(imu.read().linear_acceleration))))
    true_peak_g = sim.touchdown().peak_accel_g
    assert true_peak_g * STANDARD_GRAVITY_M_S2 > 2 * noise.accel_range_m_s2
    assert peak_read == pytest.approx(noise.accel_range_m_s2)
    assert imu.accel_clipped and imu.clipped


def test_imu_does_not_report_clipping_within_its_range():
    sim = Simulation(ROBOT, [get_scenario('ground')])
    imu = ImuModel(_imu(noise=True), sim.dt_s, seed=1)
    for _ in range(200):
        sim.step()
        imu.record(*[a[0] for a in sim.imu_truth()])
        s = imu.read()
    assert s.linear_acceleration[2] == pytest.approx(STANDARD_GRAVITY_M_S2, abs=0.2)
    assert not imu.clipped


def test_step_traced_returns_the_truth_of_every_step():
    sc = dataclasses.replace(get_scenario('drop'), hold_time_s=0.0)
    one, many = Simulation(ROBOT, [sc]), Simulation(ROBOT, [sc])
    f, w, q = many.step_traced(5)
    for k in range(5):
        one.step()
        f1, w1, q1 = one.imu_truth()
        assert np.allclose(f[k], f1) and np.allclose(w[k], w1) and np.allclose(q[k], q1)


def test_kernel_servo_law_is_the_dynamics_one():
    """The compiled servo (kernel._servo) is Dynamics.servo_acceleration.

    Change one, the other must follow (random states, targets beyond the limits
    included).
    """
    from agro_sim import kernel as K
    from agro_sim.simulation import kernel_params
    sim = Simulation(ROBOT, [get_scenario('drop')])
    rp = kernel_params(sim.dyn, sim.dt_s)[0]
    rng = np.random.default_rng(3)
    for _ in range(50):
        delta, ddot = rng.uniform(-1.5, 1.5, 4), rng.uniform(-6.0, 6.0, 4)
        target = rng.uniform(-2.0, 2.0, 4)
        out = np.empty(4)
        K._servo(delta, ddot, target, sim.dt_s, rp, out)
        ref = sim.dyn.servo_acceleration(delta[None], ddot[None], target[None], sim.dt_s)[0]
        assert np.allclose(out, ref, rtol=1e-12, atol=1e-9)


SPLITS = {
    'one call each side of the command change': [300, 300],
    'one step per call (the sim node)': [1] * 600,
    'uneven calls over threads': [7, 1, 50, 2, 140, 100, 300],
}


# 89 s at load 15 here (a whole flight stepped several ways), near the suite's 120 s
@pytest.mark.timeout(400)
@pytest.mark.parametrize('name', ['drop', 'ledge', 'pad-drop'])
def test_kernel_results_do_not_depend_on_how_the_steps_are_split(name):
    """600 steps give the same bits in two calls, one step per call and threaded.

    Within a call the kernel takes each step's first RK4 stage from the rates and contact
    forces the last step's bookkeeping computed for the same state; a new call computes
    them afresh. Two robots, held on the fixture at first, a wheel and steering command
    change at step 300, through the landing.
    """
    sc = dataclasses.replace(get_scenario(name), hold_time_s=0.02)
    scs = [sc, dataclasses.replace(sc, roll_rad=sc.roll_rad + 0.2, hold_time_s=0.0)]
    runs = []
    for split, counts in SPLITS.items():
        sim = Simulation(ROBOT, scs, parallel=split.endswith('threads'))
        trace, done = [], 0
        for count in counts:
            if done == 300:
                sim.set_wheel_command(MODE_VELOCITY, np.full((2, 4), 20.0))
                sim.set_steering_command(np.full((2, 4), 0.4))
            trace.append(np.concatenate(sim.step_traced(count), axis=-1))
            done += count
        assert done == 600 and sim.touchdown(0) is not None and sim.touchdown(1) is not None
        runs.append((sim._y.copy(), sim._bk.copy(), np.concatenate(trace)))
    for other in runs[1:]:
        for a, b in zip(runs[0], other):
            assert np.array_equal(a, b, equal_nan=True)


@pytest.mark.parametrize('engine', ['numba', 'numpy'])
def test_overlapping_bumps_add_up_and_carry_the_robot(engine):
    """Two equal bumps on top of each other are the ground one bump of twice the height is.

    The contact search skips points above the highest the ground can be; with overlapping
    bumps that is their sum, not the highest single bump.
    """
    sc = dataclasses.replace(get_scenario('flat-drop'), height_m=0.05, hold_time_s=0.0)
    bump = (-1.0, 2.0, 0.05)
    twice = _run(dataclasses.replace(sc, bumps=(bump, bump)), engine, 400)
    single = _run(dataclasses.replace(sc, bumps=((-1.0, 2.0, 0.1),)), engine, 400)
    assert np.allclose(twice._y, single._y, rtol=0.0, atol=1e-9)
    assert twice.touchdown() is not None
