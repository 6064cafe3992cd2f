"""Small message helpers shared by the AGRO control nodes (ROS glue, no logic)."""
from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np
from builtin_interfaces.msg import Time
from agro_msgs.msg import SteeringCommand, WheelCommand

from agro_common.robot_model import WHEEL_NAMES


def stamp_ns(stamp) -> int:
    """Return a builtin_interfaces/Time as integer nanoseconds (exact, orderable)."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def time_from_ns(t_ns: int) -> Time:
    """Integer nanoseconds as a builtin_interfaces/Time."""
    return Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


def stamp_s(stamp) -> float:
    """Return a builtin_interfaces/Time in seconds [s]."""
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def imu_finite(msg) -> bool:
    """Tell whether every value of a sensor_msgs/Imu the controllers use is finite.

    The values are orientation, angular velocity, linear acceleration.
    """
    q, w, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
    return all(math.isfinite(v) for v in (q.x, q.y, q.z, q.w, w.x, w.y, w.z, a.x, a.y, a.z))


def wheel_command(stamp, mode: int, setpoint: Sequence[float]) -> WheelCommand:
    """Return a WheelCommand (MODE_TORQUE [N m] or MODE_VELOCITY [rad/s]) with this stamp."""
    msg = WheelCommand()
    msg.header.stamp = stamp
    msg.mode = mode
    msg.setpoint = np.asarray(setpoint, dtype=float)
    return msg


def steering_command(stamp, angle_rad: Sequence[float]) -> SteeringCommand:
    """Return a SteeringCommand [rad] with this stamp."""
    msg = SteeringCommand()
    msg.header.stamp = stamp
    msg.angle = np.asarray(angle_rad, dtype=float)
    return msg


class JointReader:
    """Keeps the latest value of each wheel from sensor_msgs/JointState messages.

    Gives the four in WHEEL_NAMES order.

    A message may carry any subset of the wheels in any order: on the robot each ODrive
    board publishes its own two wheels, the simulator all four in one message. Other joint
    names are ignored. The index map of a name list is cached.
    """

    def __init__(self) -> None:
        self._names: Optional[tuple[str, ...]] = None
        self._pairs: list[tuple[int, int]] = []          # (wheel index, message index)
        self._values = np.full(len(WHEEL_NAMES), np.nan)

    def read(self, names: Sequence[str], values: Sequence[float]) -> Optional[np.ndarray]:
        """Take in one message; the four latest values, or None until every wheel has been seen.

        A message whose lengths disagree or whose values are not finite is ignored.
        """
        key = tuple(names)
        if key != self._names:
            self._names = key
            self._pairs = [(w, key.index(n)) for w, n in enumerate(WHEEL_NAMES) if n in key]
        if len(values) == len(key) and self._pairs:
            new = [float(values[i]) for _, i in self._pairs]
            if all(np.isfinite(new)):
                for (w, _), v in zip(self._pairs, new):
                    self._values[w] = v
        return None if np.isnan(self._values).any() else self._values.copy()
