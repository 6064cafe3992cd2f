"""Whole-graph throws: sim + mode manager + attitude controller in one process, sim time.

These are the behaviours the mission stands on: AGRO notices it falls, levels itself with
wheel reaction torque, lands on four wheels and gives control back to the operator.
"""

import numpy as np
import pytest

from agro_bringup.param_files import robot_params

ROBOT = robot_params()


def mode_at(series, t_s):
    """Return the mode in force at sim time t (None before the first /mode)."""
    current = None
    for t, name in series.modes:
        if t <= t_s + 1e-9:
            current = name
    return current


def assert_level(figures, limit_deg):
    roll, pitch = figures['roll_deg_at_touchdown'], figures['pitch_deg_at_touchdown']
    assert roll is not None and pitch is not None, figures
    assert abs(roll) <= limit_deg and abs(pitch) <= limit_deg, figures


def test_paper_drop_lands_level_on_four_wheels(throw):
    f = throw(scenario='drop').figures
    assert_level(f, 2.5)
    assert f['wheel_contact_spread_s'] <= 0.030
    assert f['mode_sequence'][:3] == ['GROUND', 'FREEFALL', 'LANDING']


def test_paper_drop_without_controller_keeps_its_attitude(throw):
    f = throw(scenario='drop', controller=False).figures
    assert abs(f['roll_deg_at_touchdown'] - 16.0) <= 1.0, f
    assert abs(f['pitch_deg_at_touchdown'] + 23.0) <= 1.0, f
    # like the paper's uncontrolled drop: down on the rear-right wheel first, not on four
    assert f['first_wheel'] == 'rear_right', f
    assert f['wheel_contact_spread_s'] > 0.030, f


def test_a_throw_does_not_depend_on_the_machine(throw):
    """Lockstep on sim time.

    The same throw (IMU noise included, same seed) run again, with the machine as busy
    or idle as it happens to be, gives the same numbers exactly.
    """
    from agro_bringup.throw import ThrowOptions, run_throw
    first = throw(scenario='drop').figures
    again = run_throw(ThrowOptions(scenario='drop')).figures
    for key in ('touchdown_time_s', 'roll_deg_at_touchdown', 'pitch_deg_at_touchdown',
                'rate_rad_s_at_touchdown', 'peak_wheel_speed_rad_s', 'detection_delay_s'):
        assert first[key] == again[key], (key, first[key], again[key])


def test_freefall_is_detected_within_50_ms_of_release(throw):
    for scenario in ('drop', 'ledge'):
        f = throw(scenario=scenario).figures
        assert f['detection_delay_s'] is not None and f['detection_delay_s'] <= 0.050, f


def test_paper_ledge_lands_level_and_hands_back_to_the_operator(throw):
    r = throw(scenario='ledge')
    f, s = r.figures, r.series
    assert_level(f, 2.0)
    touchdown = f['touchdown_time_s']
    # back in GROUND within 1 s of touchdown ...
    ground_again = [t for t, m in s.modes if m == 'GROUND' and t > touchdown]
    assert ground_again and ground_again[0] <= touchdown + 1.0, s.modes
    # ... and obeying the operator's 2.5 m/s: velocity commands at 2.5 m/s / wheel radius
    after = (s.cmd_t_s > ground_again[0] + 0.3) & (s.cmd_t_s <= touchdown + 1.0 + 0.5)
    assert after.any()
    speed = 2.5 / ROBOT.wheel_radius_m
    assert np.all(s.cmd_mode[after] == 1)
    assert np.allclose(np.abs(s.cmd_setpoint[after]), speed, rtol=0.05)


def test_cmd_vel_never_reaches_the_wheels_in_freefall(throw):
    s = throw(scenario='ledge').series
    in_freefall = np.array([mode_at(s, t) == 'FREEFALL' for t in s.cmd_t_s])
    assert in_freefall.any()
    # the operator asks 2.5 m/s the whole time; in FREEFALL only torque commands go out
    assert np.all(s.cmd_mode[in_freefall] == 0)


def test_real_drive_off_is_caught(throw):
    f = throw(scenario='drive-off').figures
    assert 'FREEFALL' in f['mode_sequence']
    assert f['detection_delay_s'] is not None and f['detection_delay_s'] <= 0.050, f


@pytest.mark.xfail(strict=True, reason=(
    'physically out of reach with robot.yaml: driving off at 2.5 m/s the robot pivots on '
    'its rear wheels for 0.2 s and leaves the edge pitched ~26 deg nose-down with ~6.4 N m s '
    'about the pitch axis, while the rotors can take up ~3.5 N m s before their no-load '
    'speed. Controllers that read the sim contacts and act the instant the front wheels '
    'leave the edge land at 50-61 deg: tools/drive_off_study.py'))
def test_real_drive_off_lands_level_on_four_wheels(throw):
    f = throw(scenario='drive-off').figures
    assert_level(f, 5.0)
    assert f['wheel_contact_spread_s'] is not None and f['wheel_contact_spread_s'] <= 0.05


def test_from_driving_the_paper_cases_still_land_within_5_deg(throw):
    for scenario in ('drop', 'ledge'):
        f = throw(scenario=scenario, from_driving=True).figures
        assert_level(f, 5.0)


def test_a_real_throw_over_a_wall_is_caught_after_the_arm_swing(throw):
    """The throw scenario: a 3 g arm swing, released at 1.8 m rising at 2 m/s and spinning.

    The swing never looks like a fall, the release does, within 50 ms.
    """
    r = throw(scenario='throw')
    f, s = r.figures, r.series
    assert f['mode_sequence'][:3] == ['GROUND', 'FREEFALL', 'LANDING'], f
    assert f['detection_delay_s'] is not None and f['detection_delay_s'] <= 0.050, f
    freefall = [t for t, m in s.modes if m == 'FREEFALL']
    # not before the release: the swing's several g are not a fall
    assert freefall and freefall[0] >= f['release_time_s'], (freefall, f)
    # rising at release from 1.8 m: a longer fall than a drop from 1.8 m
    assert f['fall_duration_s'] > (2 * 1.8 / 9.80665) ** 0.5, f
    assert_level(f, 5.0)


def test_a_clipped_imu_peak_is_flagged_and_the_true_peak_is_kept(throw):
    """The paper's drop onto the pad, uncontrolled.

    The impact exceeds the IMU's 8 g range, so the peak it reports is a clipped one
    (flagged), and the simulator's own is larger.
    """
    f = throw(scenario='pad-drop', controller=False).figures
    assert f['imu_clipped'] is True, f
    assert f['true_peak_accel_g'] > f['peak_accel_g'] > 8.0, f


def test_paper_drop_runs_to_rest_and_says_it_ended_upright(throw):
    """The run goes on until the robot is at rest; the figures say how it ended."""
    r = throw(scenario='drop')
    f = r.figures
    assert f['outcome'] == 'upright', f
    assert f['ready_s'] is not None and 0.0 < f['ready_s'] < 3.0, f
    assert f['mode_sequence'][-1] == 'GROUND'
    assert f['body_strike'] is None and f['body_strike_force_n'] is None, f
    forces = f['peak_wheel_force_n']
    assert len(forces) == 4 and min(forces) > 0.0, f
    # the record reaches the rest: the last IMU samples are still
    assert r.series.imu_t_s[-1] >= f['touchdown_time_s'] + f['ready_s']


def test_upside_down_drop_ends_upside_down_with_the_tail_pillar_struck(throw):
    """``agro throw --scenario drop --roll 175 --controller off``: it lands on its top."""
    f = throw(scenario='drop', roll_deg=175.0, controller=False).figures
    assert f['outcome'] == 'upside_down', f
    assert f['body_strike'] == 'tail_pillar' and f['body_strike_force_n'] > 1000.0, f
    assert f['first_wheel'] is None, f            # a body part touched first
    assert f['ready_s'] is None, f                 # on its top it cannot drive


def test_side_drop_comes_to_rest_on_its_side(throw):
    """``--roll 90`` (on its side) lands, settles and stays on its side."""
    f = throw(scenario='drop', roll_deg=90.0, pitch_deg=0.0, controller=False).figures
    assert f['outcome'] == 'side', f
    assert f['mode_sequence'][-1] == 'GROUND', f
