"""Teleop mapping: staleness, limits, slow-down while steering, holding the steering."""
import math

import numpy as np
import pytest

from agro_control.ground_drive import GroundDrive, GroundDriveConfig


@pytest.fixture
def drive(params, mode_defaults):
    return GroundDrive(params, GroundDriveConfig.from_mapping(mode_defaults))


def test_fresh_command_drives(drive, params):
    drive.set_cmd_vel(0.0, 1.0, 0.0, 0.0)
    c = drive.command(0.1)
    assert not c.stale
    np.testing.assert_allclose(c.wheel_speed_rad_s, 1.0 / params.wheel_radius_m)


def test_stale_command_stops_and_holds_steering(drive):
    drive.set_cmd_vel(0.0, 0.0, 1.0, 0.0)
    moving = drive.command(0.1)
    t_stale = drive.config.cmd_vel_timeout_s + 0.01
    c = drive.command(t_stale)
    assert c.stale
    np.testing.assert_allclose(c.wheel_speed_rad_s, 0.0)
    np.testing.assert_allclose(c.steering_rad, moving.steering_rad)


def test_no_command_yet_is_stale(drive):
    assert drive.command(0.0).stale


def test_speed_limit_keeps_the_path(drive, params):
    drive.set_cmd_vel(0.0, 50.0, 0.0, 5.0)
    c = drive.command(0.0)
    limit = min(drive.config.max_speed_m_s / params.wheel_radius_m,
                params.motor_no_load_speed_rad_s)
    assert np.max(np.abs(c.wheel_speed_rad_s)) == pytest.approx(limit)
    drive2 = GroundDrive(params, drive.config)
    drive2.set_cmd_vel(0.0, 0.5, 0.0, 0.05)
    np.testing.assert_allclose(drive2.command(0.0).steering_rad, c.steering_rad)


def test_slows_while_steering_is_far_from_target(drive, params):
    drive.set_cmd_vel(0.0, 0.0, 1.0, 0.0)   # sideways: target pi/2
    full = 1.0 / params.wheel_radius_m
    half = drive.command(0.0, measured_steering_rad=[math.pi / 2 - 0.5 *
                                                    drive.config.steering_slowdown_rad] * 4)
    np.testing.assert_allclose(half.wheel_speed_rad_s, 0.5 * full)
    stopped = drive.command(0.0, measured_steering_rad=[0.0] * 4)
    np.testing.assert_allclose(stopped.wheel_speed_rad_s, 0.0)
    there = drive.command(0.0, measured_steering_rad=[math.pi / 2] * 4)
    np.testing.assert_allclose(there.wheel_speed_rad_s, full)


def test_clear_forgets_the_command_and_hold_sets_the_rest_angles(drive):
    drive.set_cmd_vel(0.0, 1.0, 0.0, 0.0)
    drive.clear()
    assert drive.command(0.0).stale
    drive.hold_steering([0.7, -0.7, 0.7, -0.7])
    np.testing.assert_allclose(drive.command(0.0).steering_rad, [0.7, -0.7, 0.7, -0.7])


def test_non_finite_command_is_ignored(drive):
    drive.set_cmd_vel(0.0, float('nan'), 0.0, 0.0)
    assert drive.command(0.0).stale


@pytest.mark.parametrize('twist', [(1e308, 0.0, 0.0), (1e308, -1e308, 1e308),
                                   (0.0, 0.0, 1e308), (-1e300, 1e-300, -1e300)])
def test_huge_commands_are_scaled_to_the_limits_before_any_arithmetic(drive, twist):
    assert drive.set_cmd_vel(0.0, *twist)
    c = drive.command(0.1)
    assert np.all(np.isfinite(c.wheel_speed_rad_s)) and np.all(np.isfinite(c.steering_rad))
    assert np.max(np.abs(c.wheel_speed_rad_s)) <= drive.max_wheel_speed_rad_s + 1e-9
    vx, vy, wz = drive.clamp(*twist)
    assert math.hypot(vx, vy) <= drive.max_linear_m_s * (1 + 1e-12)
    assert abs(wz) <= drive.max_yaw_rate_rad_s * (1 + 1e-12)


@pytest.mark.parametrize('twist', [(math.inf, 0.0, 0.0), (0.0, -math.inf, 0.0),
                                   (0.0, 0.0, math.nan)])
def test_infinite_or_nan_commands_are_refused(drive, twist):
    assert drive.set_cmd_vel(0.0, 1.0, 0.0, 0.0)
    assert not drive.set_cmd_vel(0.05, *twist)
    c = drive.command(0.1)   # the last good command stands
    assert np.all(np.isfinite(c.wheel_speed_rad_s)) and np.all(c.wheel_speed_rad_s > 0)


# --- StickCheck: arming only with neutral sticks -------------------------------------------
def test_arming_allowed_without_any_cmd_vel_or_with_a_fresh_zero():
    from agro_control.ground_drive import StickCheck
    s = StickCheck(timeout_s=0.5)
    assert s.refusal(10.0) is None
    s.heard(10.0, 0.0, 0.0, 0.0)
    assert s.refusal(10.2) is None


@pytest.mark.parametrize('twist,word', [((0.3, 0.0, 0.0), 'neutral'),
                                        ((0.0, 0.0, -0.1), 'neutral'),
                                        ((math.nan, 0.0, 0.0), 'neutral')])
def test_arming_refused_with_sticks_off_centre(twist, word):
    from agro_control.ground_drive import StickCheck
    s = StickCheck(timeout_s=0.5)
    s.heard(1.0, *twist)
    assert word in s.refusal(1.1)


def test_arming_refused_when_the_teleop_went_silent():
    from agro_control.ground_drive import StickCheck
    s = StickCheck(timeout_s=0.5)
    s.heard(1.0, 0.0, 0.0, 0.0)
    assert 'stale' in s.refusal(2.0)


# --- ModeCommander: what the mode manager sends in each mode ------------------------------
def test_wheel_modes_are_the_message_constants():
    from agro_control import wheel_mode
    from agro_msgs.msg import WheelCommand
    assert wheel_mode.WheelMode.TORQUE == WheelCommand.MODE_TORQUE
    assert wheel_mode.WheelMode.VELOCITY == WheelCommand.MODE_VELOCITY


def test_commander_through_a_flight_and_back_to_teleop(drive):
    from agro_control.ground_drive import ModeCommander
    from agro_control.wheel_mode import WheelMode
    from agro_control.mode_machine import ModeState as S
    c = ModeCommander(drive)
    # armed on the ground, operator driving forward
    c.on_transition(S.GROUND, S.GROUND, True)
    drive.set_cmd_vel(0.0, 1.0, 0.0, 0.0)
    cmd = c.command(S.GROUND, True, 0.01)
    assert cmd.wheel_mode == WheelMode.VELOCITY and np.all(cmd.wheel_setpoint > 0)
    assert not cmd.hold_steering
    # in the air: zero torque, steering held (the controller answers with the law anyway)
    c.on_transition(S.GROUND, S.FREEFALL, True)
    cmd = c.command(S.FREEFALL, True, 0.2)
    assert cmd.wheel_mode == WheelMode.TORQUE and not cmd.wheel_setpoint.any()
    assert cmd.hold_steering
    # landing holds the controller's angles with the wheels stopped
    c.on_transition(S.FREEFALL, S.LANDING, True)
    cmd = c.command(S.LANDING, True, 0.40)
    assert cmd.wheel_mode == WheelMode.VELOCITY and not cmd.wheel_setpoint.any()
    assert cmd.hold_steering
    # back on the ground: steering back for driving, and the pre-flight /cmd_vel is gone
    c.on_transition(S.LANDING, S.GROUND, True)
    cmd = c.command(S.GROUND, True, 0.50)
    assert np.allclose(cmd.steering_rad, 0.0) and not cmd.wheel_setpoint.any()
    assert not cmd.hold_steering
    drive.set_cmd_vel(0.6, 0.5, 0.0, 0.0)
    assert np.all(c.command(S.GROUND, True, 0.61).wheel_setpoint > 0)


def test_commander_unarmed_or_fault_is_zero_torque_holding_the_steering(drive):
    from agro_control.ground_drive import ModeCommander
    from agro_control.wheel_mode import WheelMode
    from agro_control.mode_machine import ModeState as S
    c = ModeCommander(drive)
    c.measured_steering_rad = np.array([0.1, 0.2, 0.3, 0.4])
    cmd = c.command(S.GROUND, False, 0.0)                  # never armed: where it stands
    assert cmd.wheel_mode == WheelMode.TORQUE and not cmd.wheel_setpoint.any()
    assert cmd.hold_steering
    c.on_transition(S.GROUND, S.GROUND, True)               # armed: teleop starts from there
    assert np.allclose(c.command(S.GROUND, True, 0.1).steering_rad, [0.1, 0.2, 0.3, 0.4])
    c.on_transition(S.GROUND, S.FAULT, True)
    cmd = c.command(S.FAULT, True, 0.2)
    assert cmd.wheel_mode == WheelMode.TORQUE and not cmd.wheel_setpoint.any()
    assert cmd.hold_steering


@pytest.mark.parametrize('twist', [(0.0, 0.0, 1.0), (0.0, 0.0, -1.0), (0.6, 0.0, 1.0),
                                   (0.3, -0.4, -0.7)])
def test_wheel_speeds_roll_the_wheel_centres_at_the_commanded_twist(drive, params, twist):
    """Issue 21, finding 7: the wheels roll at their centres, c out along the axle.

    Turning in place at 1 rad/s the ground drive commanded the steering axes' speed (0.671
    turns/s for the robot.yaml geometry): 17 % too slow. Each wheel's commanded rolling
    velocity must be the rigid-body velocity of its wheel centre (docs/MODEL.md: steering
    point + side c n_i), with nothing across the wheel.
    """
    from agro_control.kinematics import axle_directions
    vx, vy, wz = twist
    assert drive.clamp(vx, vy, wz) == pytest.approx(twist)   # within the limits as given
    drive.set_cmd_vel(0.0, vx, vy, wz)
    c = drive.command(0.0, measured_steering_rad=None)
    assert not c.stale
    axle = axle_directions(c.steering_rad)[:, :2]
    centres = params.steering_positions_m[:, :2] + \
        (params.axle_side * params.steering_offset_m)[:, None] * axle
    rigid = np.column_stack([vx - wz * centres[:, 1], vy + wz * centres[:, 0]])
    rolling = np.column_stack([np.cos(c.steering_rad), np.sin(c.steering_rad)]) * \
        (c.wheel_speed_rad_s * params.wheel_radius_m)[:, None]
    np.testing.assert_allclose(rolling, rigid, atol=1e-12)
    if (vx, vy) == (0.0, 0.0):   # in place: every wheel at (reach + c) |wz| / r
        reach = math.hypot(params.wheelbase_m / 2, params.track_m / 2)
        np.testing.assert_allclose(np.abs(c.wheel_speed_rad_s),
                                   (reach + params.steering_offset_m) * abs(wz)
                                   / params.wheel_radius_m)
