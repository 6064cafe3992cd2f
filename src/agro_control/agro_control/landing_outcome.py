"""How a landing ended, and whether the robot survived it (no ROS imports).

The one home of the verdicts ``agro throw --json``, ``agro report`` and ``agro envelope``
print: each of them calls these functions, on the IMU series of a throw (a bag, a graph
run or the closed loop) and, in simulation, the simulator's contact forces.

- :func:`classify_outcome`: ``upright`` (on its four wheels: the base's z axis within
  :data:`UPRIGHT_TILT_DEG` of the vertical), ``upside_down`` (within that of straight
  down), ``side`` (anything between: on a side, nose or tail), or ``moving`` when the
  robot is not at rest at the end of the record.
- :func:`imu_at_rest`: at rest from the IMU alone: over the last :data:`REST_WINDOW_S`
  the gyro's norm stays below :data:`REST_GYRO_RAD_S` and the specific force within
  :data:`REST_ACCEL_TOL_M_S2` of 1 g.
- :func:`ready_time_s`: from touchdown to the first instant from which the mode is GROUND
  and the IMU reads at rest, to the end (ready to drive).
- :func:`survived`: upright, no body strike, every wheel's peak force below the rating.
"""
from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np

from agro_common.robot_model import STANDARD_GRAVITY_M_S2

UPRIGHT_TILT_DEG = 45.0
"""Base z axis within this of the vertical: on its wheels (upright) or on its top."""

REST_WINDOW_S = 0.2
"""How long the IMU must read at rest at the end of a record [s]."""

REST_GYRO_RAD_S = 0.1
"""At rest: the gyro's norm below this [rad/s] (the figures' stillness bound)."""

REST_ACCEL_TOL_M_S2 = 0.5
"""At rest: |specific force| within this of 1 g [m/s^2] (the UM7 noise is 0.04)."""

TRUE_REST_SPEED_M_S = 0.01
"""The simulator's truth at rest: the IMU point slower than this [m/s] ..."""

TRUE_REST_RATE_RAD_S = 0.02
"""... and the base turning slower than this [rad/s]."""


def tilt_deg(quat_xyzw: Sequence[float]) -> float:
    """Angle between the base's z axis and the world's up [deg] (0 upright, 180 on its top)."""
    x, y, _, _ = (float(v) for v in quat_xyzw)
    n = float(np.dot(quat_xyzw, quat_xyzw))
    up_z = 1.0 - 2.0 * (x * x + y * y) / n            # R[2, 2]
    return math.degrees(math.acos(min(1.0, max(-1.0, up_z))))


def classify_outcome(quat_xyzw: Sequence[float], at_rest: bool) -> str:
    """Return how the landing ended from the final orientation and whether it is at rest.

    One of ``upright``, ``side``, ``upside_down`` (at rest) or ``moving``.
    """
    if not at_rest:
        return 'moving'
    tilt = tilt_deg(quat_xyzw)
    if tilt <= UPRIGHT_TILT_DEG:
        return 'upright'
    if tilt >= 180.0 - UPRIGHT_TILT_DEG:
        return 'upside_down'
    return 'side'


def rest_mask(gyro_rad_s: np.ndarray, accel_m_s2: np.ndarray) -> np.ndarray:
    """Per IMU sample: still (gyro and specific force within the rest bounds)."""
    gyro = np.linalg.norm(np.asarray(gyro_rad_s, dtype=float).reshape(-1, 3), axis=1)
    acc = np.linalg.norm(np.asarray(accel_m_s2, dtype=float).reshape(-1, 3), axis=1)
    return (gyro < REST_GYRO_RAD_S) & (np.abs(acc - STANDARD_GRAVITY_M_S2)
                                       < REST_ACCEL_TOL_M_S2)


def imu_at_rest(t_s: np.ndarray, gyro_rad_s: np.ndarray, accel_m_s2: np.ndarray) -> bool:
    """Whether the IMU reads at rest over the last :data:`REST_WINDOW_S` of the record."""
    t = np.asarray(t_s, dtype=float)
    if len(t) == 0 or t[-1] - t[0] < REST_WINDOW_S:
        return False
    window = t >= t[-1] - REST_WINDOW_S
    return bool(rest_mask(np.asarray(gyro_rad_s)[window], np.asarray(accel_m_s2)[window]).all())


def ready_time_s(t_s: np.ndarray, gyro_rad_s: np.ndarray, accel_m_s2: np.ndarray,
                 modes: Sequence[tuple[float, str]], touchdown_s: float) -> Optional[float]:
    """Return the time from touchdown to GROUND and at rest, held to the end (None: never).

    ``modes`` are (time, state name) of every mode message, in order.
    """
    t = np.asarray(t_s, dtype=float)
    if len(t) == 0 or not imu_at_rest(t, gyro_rad_s, accel_m_s2):
        return None
    still = rest_mask(gyro_rad_s, accel_m_s2)
    mode_t = np.array([m[0] for m in modes], dtype=float)
    names = [m[1] for m in modes]
    idx = np.searchsorted(mode_t, t, side='right') - 1          # mode in force at each sample
    ground = np.array([i >= 0 and names[i] == 'GROUND' for i in idx], dtype=bool)
    ok = still & ground & (t >= touchdown_s)
    if not ok[-1]:
        return None
    bad = np.nonzero(~ok)[0]
    first = int(bad[-1]) + 1 if bad.size else 0
    return float(t[first]) - touchdown_s


def survived(outcome: Optional[str], body_strike_n: Optional[float],
             peak_wheel_force_n: Optional[Sequence[float]], rated_force_n: float) -> bool:
    """Return the envelope's verdict: upright, no body strike, every wheel below its rating.

    ``body_strike_n`` is the peak force of any contact other than the tyres (None or 0:
    none); ``peak_wheel_force_n`` each wheel's peak (None: unknown, which fails).
    """
    if outcome != 'upright' or peak_wheel_force_n is None:
        return False
    if body_strike_n is not None and body_strike_n > 0.0:
        return False
    return all(math.isfinite(f) and f < rated_force_n for f in peak_wheel_force_n)
