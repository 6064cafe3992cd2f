"""Teleop on the ground: /cmd_vel to four steering angles and wheel speeds (no ROS imports).

Four-wheel independent steering (kinematics.inverse_kinematics): per wheel
``v_i = (vx - wz y_i, vy + wz x_i)``, angle ``atan2``, speed ``|v_i| / wheel radius``, the
shorter way round (turn by less than 90 deg and reverse the wheel) inside the steering range.
On top of that:

- speed limit: if any wheel would exceed ``min(max_speed_m_s, no-load speed x radius)``,
  all wheel speeds are scaled by the same factor (the path is kept, only slower);
- slow-down while steering: with the measured steering angles, every wheel speed is scaled
  by ``max(0, 1 - e / steering_slowdown_rad)``, ``e`` the largest steering error of the
  four (one common factor, so the wheels never fight each other while the modules swing);
- stale command: no /cmd_vel for ``cmd_vel_timeout_s`` -> all wheel speeds 0, steering held;
- a stop (zero twist) keeps the steering where it is.
"""
from __future__ import annotations

import dataclasses
import enum
import math
from typing import Any, Mapping, Optional, Sequence

import numpy as np

from agro_control.kinematics import inverse_kinematics
from agro_control.mode_machine import ModeState
from agro_control.robot_model import RobotParams, as_array


@dataclasses.dataclass(frozen=True)
class GroundDriveConfig:
    """Teleop limits (units in the names)."""

    cmd_vel_timeout_s: float
    max_speed_m_s: float
    steering_slowdown_rad: float

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f'ground drive parameter {f.name} must be > 0, got {v!r}')

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> 'GroundDriveConfig':
        """From a mapping holding (at least) every field name."""
        return cls(**{f.name: float(values[f.name]) for f in dataclasses.fields(cls)})


@dataclasses.dataclass(frozen=True)
class GroundCommand:
    """Setpoints for one step."""

    steering_rad: np.ndarray       # (4,) FR, FL, RL, RR [rad]
    wheel_speed_rad_s: np.ndarray  # (4,) drive-forward convention [rad/s]
    stale: bool                    # True: no fresh /cmd_vel, wheels stopped


class GroundDrive:
    """The teleop mapping with its small amount of state (last command, steering held)."""

    def __init__(self, params: RobotParams, config: GroundDriveConfig,
                 steering_rad: Optional[Sequence[float]] = None) -> None:
        self.params = params
        self.config = config
        self.max_wheel_speed_rad_s = min(config.max_speed_m_s / params.wheel_radius_m,
                                         params.motor_no_load_speed_rad_s)
        self.steering_rad = np.zeros(4) if steering_rad is None else as_array(steering_rad)
        self._twist: Optional[tuple[float, float, float]] = None
        self._twist_time_s = -math.inf

    def set_cmd_vel(self, time_s: float, vx_m_s: float, vy_m_s: float, wz_rad_s: float) -> None:
        """A new /cmd_vel at time ``time_s`` [s] (any clock, the same as :meth:`command`)."""
        twist = (float(vx_m_s), float(vy_m_s), float(wz_rad_s))
        if all(math.isfinite(v) for v in twist):
            self._twist = twist
            self._twist_time_s = float(time_s)

    def clear(self) -> None:
        """Forget the last /cmd_vel (entering FREEFALL: an old command must not drive off
        after landing)."""
        self._twist = None
        self._twist_time_s = -math.inf

    def hold_steering(self, steering_rad: Sequence[float]) -> None:
        """Steering to hold while stopped, e.g. zeros ("back for driving") after landing."""
        self.steering_rad = as_array(steering_rad).copy()

    def is_stale(self, time_s: float) -> bool:
        """No /cmd_vel within ``cmd_vel_timeout_s`` of ``time_s`` [s]."""
        return self._twist is None or time_s - self._twist_time_s > self.config.cmd_vel_timeout_s

    def command(self, time_s: float,
                measured_steering_rad: Optional[Sequence[float]] = None) -> GroundCommand:
        """Setpoints at time ``time_s`` [s], given the measured steering angles [rad] (None:
        assume the steering is where it was commanded)."""
        if self.is_stale(time_s):
            return GroundCommand(self.steering_rad.copy(), np.zeros(4), True)
        assert self._twist is not None
        angles, speeds = inverse_kinematics(self.params, *self._twist, self.steering_rad)
        fastest = float(np.max(np.abs(speeds)))
        if fastest > self.max_wheel_speed_rad_s:
            speeds = speeds * (self.max_wheel_speed_rad_s / fastest)
        if measured_steering_rad is not None:
            error = float(np.max(np.abs(angles - as_array(measured_steering_rad))))
            speeds = speeds * max(0.0, 1.0 - error / self.config.steering_slowdown_rad)
        self.steering_rad = angles
        return GroundCommand(angles.copy(), speeds, False)


class WheelMode(enum.IntEnum):
    """Wheel command modes; values are agro_msgs/WheelCommand's MODE_* constants."""

    TORQUE = 0
    VELOCITY = 1


@dataclasses.dataclass(frozen=True)
class ModeCommand:
    """The mode manager's wheel and steering command for one sample."""

    wheel_mode: WheelMode
    wheel_setpoint: np.ndarray     # (4,) N m (TORQUE) or rad/s (VELOCITY)
    steering_rad: np.ndarray       # (4,) FR, FL, RL, RR [rad]


class ModeCommander:
    """What the mode manager commands in each mode (it answers every sample outside
    FREEFALL; the attitude controller answers those in it):

    - unarmed or FAULT: zero torque, steering held where it is;
    - LANDING: wheels held at zero speed, steering held (the freefall angles);
    - GROUND: teleop through :class:`GroundDrive`.

    "Held" steering is latched the first time it is needed after a transition, from the
    last steering command (this one's, or another writer's passed to
    :meth:`steering_commanded`: the attitude controller's in FREEFALL), else the measured
    angles, else zero. On LANDING -> GROUND the steering goes back to 0 for driving; on (re-)arming in
    GROUND teleop starts from the held angles; entering FREEFALL forgets the last /cmd_vel.
    """

    def __init__(self, drive: GroundDrive) -> None:
        self.drive = drive
        self.measured_steering_rad: Optional[np.ndarray] = None
        self._last_steering: Optional[np.ndarray] = None
        self._held: Optional[np.ndarray] = None

    def steering_commanded(self, angles_rad: Sequence[float]) -> None:
        """A steering command by another writer (the node passes the attitude controller's)."""
        self._last_steering = np.array(angles_rad, dtype=float)

    def _hold(self) -> np.ndarray:
        if self._held is None:
            for src in (self._last_steering, self.measured_steering_rad):
                if src is not None:
                    self._held = src.copy()
                    break
            else:
                self._held = np.zeros(4)
        return self._held

    def on_transition(self, previous: ModeState, state: ModeState, armed: bool) -> None:
        """Side effects of a mode or arming change."""
        if state != previous or not armed:
            self._held = None   # re-latch from the latest steering at need
        if state == ModeState.FREEFALL:
            self.drive.clear()
        if previous == ModeState.LANDING and state == ModeState.GROUND:
            self.drive.clear()
            self.drive.hold_steering(np.zeros(4))   # steering back for driving
        if armed and state == ModeState.GROUND and previous != ModeState.LANDING:
            self.drive.clear()
            self.drive.hold_steering(self._hold())   # (re-)armed: start from where it is

    def command(self, state: ModeState, armed: bool, time_s: float) -> ModeCommand:
        """The command for one sample at ``time_s`` [s] (not called in FREEFALL)."""
        if not armed or state == ModeState.FAULT:
            cmd = ModeCommand(WheelMode.TORQUE, np.zeros(4), self._hold())
        elif state == ModeState.LANDING:
            cmd = ModeCommand(WheelMode.VELOCITY, np.zeros(4), self._hold())
        else:
            g = self.drive.command(time_s, self.measured_steering_rad)
            cmd = ModeCommand(WheelMode.VELOCITY, g.wheel_speed_rad_s, g.steering_rad)
        self._last_steering = np.array(cmd.steering_rad, dtype=float)
        return cmd
