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


# --- ModeCommander: what the mode manager sends in each mode ------------------------------
def test_wheel_modes_are_the_message_constants():
    from agro_control.ground_drive import WheelMode
    from agro_msgs.msg import WheelCommand
    assert WheelMode.TORQUE == WheelCommand.MODE_TORQUE
    assert WheelMode.VELOCITY == WheelCommand.MODE_VELOCITY


def test_commander_through_a_flight_and_back_to_teleop(drive):
    from agro_control.ground_drive import ModeCommander, WheelMode
    from agro_control.mode_machine import ModeState as S
    c = ModeCommander(drive)
    flight = np.array([0.785, -0.785, 0.785, -0.785])
    # armed on the ground, operator driving forward
    c.on_transition(S.GROUND, S.GROUND, True)
    drive.set_cmd_vel(0.0, 1.0, 0.0, 0.0)
    cmd = c.command(S.GROUND, True, 0.01)
    assert cmd.wheel_mode == WheelMode.VELOCITY and np.all(cmd.wheel_setpoint > 0)
    # in the air the controller steers; landing holds its angles with the wheels stopped
    c.on_transition(S.GROUND, S.FREEFALL, True)
    c.steering_commanded(flight)
    c.on_transition(S.FREEFALL, S.LANDING, True)
    cmd = c.command(S.LANDING, True, 0.40)
    assert cmd.wheel_mode == WheelMode.VELOCITY and not cmd.wheel_setpoint.any()
    assert np.allclose(cmd.steering_rad, flight)
    # back on the ground: steering back for driving, and the pre-flight /cmd_vel is gone
    c.on_transition(S.LANDING, S.GROUND, True)
    cmd = c.command(S.GROUND, True, 0.50)
    assert np.allclose(cmd.steering_rad, 0.0) and not cmd.wheel_setpoint.any()
    drive.set_cmd_vel(0.6, 0.5, 0.0, 0.0)
    assert np.all(c.command(S.GROUND, True, 0.61).wheel_setpoint > 0)


def test_commander_unarmed_or_fault_is_zero_torque_holding_the_steering(drive):
    from agro_control.ground_drive import ModeCommander, WheelMode
    from agro_control.mode_machine import ModeState as S
    c = ModeCommander(drive)
    c.measured_steering_rad = np.array([0.1, 0.2, 0.3, 0.4])
    cmd = c.command(S.GROUND, False, 0.0)                  # never armed: where it stands
    assert cmd.wheel_mode == WheelMode.TORQUE and not cmd.wheel_setpoint.any()
    assert np.allclose(cmd.steering_rad, [0.1, 0.2, 0.3, 0.4])
    c.on_transition(S.GROUND, S.GROUND, True)               # armed: teleop starts from there
    assert np.allclose(c.command(S.GROUND, True, 0.1).steering_rad, [0.1, 0.2, 0.3, 0.4])
    c.on_transition(S.GROUND, S.FAULT, True)
    cmd = c.command(S.FAULT, True, 0.2)
    assert cmd.wheel_mode == WheelMode.TORQUE and not cmd.wheel_setpoint.any()
