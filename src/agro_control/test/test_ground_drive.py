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
