"""Small message helpers shared by the AGRO control nodes (ROS glue, no logic)."""
from __future__ import annotations

from typing import Optional, Sequence

import numpy as np
from builtin_interfaces.msg import Time
from agro_msgs.msg import SteeringCommand, WheelCommand

from agro_control.robot_model import WHEEL_NAMES


def stamp_ns(stamp) -> int:
    """A builtin_interfaces/Time as integer nanoseconds (exact, orderable)."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def time_from_ns(t_ns: int) -> Time:
    """Integer nanoseconds as a builtin_interfaces/Time."""
    return Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


def stamp_s(stamp) -> float:
    """A builtin_interfaces/Time in seconds [s]."""
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def wheel_command(stamp, mode: int, setpoint: Sequence[float]) -> WheelCommand:
    """A WheelCommand (MODE_TORQUE [N m] or MODE_VELOCITY [rad/s]) with this stamp."""
    msg = WheelCommand()
    msg.header.stamp = stamp
    msg.mode = mode
    msg.setpoint = np.asarray(setpoint, dtype=float)
    return msg


def steering_command(stamp, angle_rad: Sequence[float]) -> SteeringCommand:
    """A SteeringCommand [rad] with this stamp."""
    msg = SteeringCommand()
    msg.header.stamp = stamp
    msg.angle = np.asarray(angle_rad, dtype=float)
    return msg


class JointReader:
    """Picks the four wheel values out of a sensor_msgs/JointState in WHEEL_NAMES order
    (the joint order in the message may be anything; the index map is cached)."""

    def __init__(self) -> None:
        self._names: Optional[tuple[str, ...]] = None
        self._index: Optional[list[int]] = None

    def read(self, names: Sequence[str], values: Sequence[float]) -> Optional[np.ndarray]:
        """The four values, or None when a wheel is missing or the lengths disagree."""
        key = tuple(names)
        if key != self._names:
            self._names = key
            try:
                self._index = [key.index(n) for n in WHEEL_NAMES]
            except ValueError:
                self._index = None
        if self._index is None or len(values) != len(key):
            return None
        out = np.array([values[i] for i in self._index], dtype=float)
        return out if np.all(np.isfinite(out)) else None
