"""The steering servo model shared by the simulator and the servo driver (no ROS imports).

One law for a hobby servo tracking a target angle: the commanded rate is limited by the
servo's speed, by braking to arrive at the target within the acceleration limit, and by a
position gain near the target; the acceleration towards that rate is limited too. Over one
step of ``dt_s`` the acceleration is held, so angle and rate are integrated exactly; the
angle stops at the steering range; a servo that has arrived holds its target exactly.

The simulator (``agro_sim.dynamics``) uses :func:`acceleration` inside its physics step, and
its compiled kernel repeats the law in scalar form (``agro_sim.kernel._servo``, held equal
by ``test_kernel_servo_law_is_the_dynamics_one``: change both); the servo driver runs
:class:`ServoModel` to publish ``steering/state`` as an *estimate* (the Maestro and the
HS-1000SGT report no position), so the consumers see the same meaning in both worlds. Every
array has the wheels on its last axis (any leading batch shape).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Sequence

import numpy as np

DEFAULT_POSITION_GAIN_1_S = 200.0
"""Servo position loop gain near the target [1/s] (an estimate: no HS-1000SGT data)."""

DEFAULT_STEP_S = 0.001
"""The integration step [s]: the simulator's physics step at its default 1 kHz."""

ARRIVED_ANGLE_RAD = 1e-6
"""Closer than this to the target and slower than :data:`ARRIVED_RATE_RAD_S`: arrived."""

ARRIVED_RATE_RAD_S = 1e-4


@dataclasses.dataclass(frozen=True)
class ServoLimits:
    """What the law needs: speed and acceleration limits, steering range, position gain."""

    rate_limit_rad_s: float
    accel_limit_rad_s2: float
    min_rad: float
    max_rad: float
    position_gain_1_s: float = DEFAULT_POSITION_GAIN_1_S

    def __post_init__(self) -> None:
        for name in ('rate_limit_rad_s', 'accel_limit_rad_s2'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f'servo {name} must be finite and > 0, got {v}')
        if not (math.isfinite(self.position_gain_1_s) and self.position_gain_1_s >= 0.0):
            raise ValueError(f'servo position_gain_1_s must be finite and >= 0, got '
                             f'{self.position_gain_1_s}')
        if not (math.isfinite(self.min_rad) and math.isfinite(self.max_rad)
                and self.min_rad < self.max_rad):
            raise ValueError(f'servo range [{self.min_rad}, {self.max_rad}] is empty')

    @classmethod
    def from_robot(cls, robot: Any,
                   position_gain_1_s: float = DEFAULT_POSITION_GAIN_1_S) -> 'ServoLimits':
        """Build from the robot parameters.

        ``steering_rate_limit_rad_s``, ``steering_accel_limit_rad_s2``,
        ``steering_min_rad``, ``steering_max_rad``.
        """
        return cls(robot.steering_rate_limit_rad_s, robot.steering_accel_limit_rad_s2,
                   robot.steering_min_rad, robot.steering_max_rad, position_gain_1_s)


def acceleration(limits: ServoLimits, delta: np.ndarray, delta_dot: np.ndarray,
                 target: np.ndarray, dt_s: float) -> np.ndarray:
    """Steering acceleration [rad/s^2] held over the next ``dt_s`` towards ``target``."""
    target = np.clip(target, limits.min_rad, limits.max_rad)
    err = target - delta
    brake = np.sqrt(2.0 * limits.accel_limit_rad_s2 * np.abs(err))
    rate = np.sign(err) * np.minimum(np.minimum(brake, limits.rate_limit_rad_s),
                                     limits.position_gain_1_s * np.abs(err))
    acc = (rate - delta_dot) / dt_s
    return np.clip(acc, -limits.accel_limit_rad_s2, limits.accel_limit_rad_s2)


def finish_step(limits: ServoLimits, delta: np.ndarray, delta_dot: np.ndarray,
                target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """After integrating a step: stop at the steering range, and hold an arrived target exactly.

    Returns the new (delta, delta_dot).
    """
    delta = np.clip(delta, limits.min_rad, limits.max_rad)
    at_stop = (delta <= limits.min_rad) | (delta >= limits.max_rad)
    delta_dot = np.where(at_stop, 0.0, delta_dot)
    target = np.clip(target, limits.min_rad, limits.max_rad)
    arrived = (np.abs(delta - target) < ARRIVED_ANGLE_RAD) & \
        (np.abs(delta_dot) < ARRIVED_RATE_RAD_S)
    return np.where(arrived, target, delta), np.where(arrived, 0.0, delta_dot)


def step(limits: ServoLimits, delta: np.ndarray, delta_dot: np.ndarray, target: np.ndarray,
         dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """One step of ``dt_s``: the acceleration held, integrated exactly, then :func:`finish_step`.

    Returns the new (delta, delta_dot).
    """
    acc = acceleration(limits, delta, delta_dot, target, dt_s)
    new_delta = delta + delta_dot * dt_s + 0.5 * acc * dt_s ** 2
    new_rate = delta_dot + acc * dt_s
    return finish_step(limits, new_delta, new_rate, target)


class ServoModel:
    """The state of ``n`` servos advanced in fixed steps of ``step_s`` (the driver's estimate).

    Time given to :meth:`advance` that does not fill a step is carried over, so the
    estimate never drifts from the time it was given.

    :param initial_rad: the angle assumed before anything is known (0: centred).
    """

    def __init__(self, limits: ServoLimits, n: int = 4, step_s: float = DEFAULT_STEP_S,
                 initial_rad: float | Sequence[float] = 0.0) -> None:
        if not (math.isfinite(step_s) and step_s > 0.0):
            raise ValueError(f'servo model step must be > 0, got {step_s}')
        self.limits = limits
        self.step_s = step_s
        self.delta = np.broadcast_to(np.asarray(initial_rad, dtype=float), (n,)).copy()
        self.delta_dot = np.zeros(n)
        self.target = self.delta.copy()
        self._carry_s = 0.0

    def set_target(self, target_rad: np.ndarray) -> None:
        """Return the angles the servos were just commanded to [rad]."""
        target = np.asarray(target_rad, dtype=float)
        if target.shape != self.delta.shape or not np.all(np.isfinite(target)):
            raise ValueError(f'servo targets must be {self.delta.size} finite angles')
        self.target = target.copy()

    @property
    def at_rest(self) -> bool:
        """True when every servo holds its (range-limited) target."""
        target = np.clip(self.target, self.limits.min_rad, self.limits.max_rad)
        return bool(np.all(self.delta == target) and np.all(self.delta_dot == 0.0))

    def advance(self, duration_s: float) -> None:
        """Advance the estimate by ``duration_s`` (whole steps; the rest is carried)."""
        if not math.isfinite(duration_s) or duration_s <= 0.0:
            return
        total = self._carry_s + duration_s
        steps = int(total // self.step_s)
        self._carry_s = total - steps * self.step_s
        for _ in range(steps):
            if self.at_rest:
                return
            self.delta, self.delta_dot = step(self.limits, self.delta, self.delta_dot,
                                              self.target, self.step_s)
