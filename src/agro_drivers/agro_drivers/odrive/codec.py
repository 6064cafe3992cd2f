r"""ODrive v3.6 firmware 0.5.x ASCII protocol (no ROS imports).

Facts (docs/HARDWARE.md; sources: odriverobotics/ODrive at tag fw-v0.5.6,
``docs/ascii-protocol.rst``, ``Firmware/communication/ascii_protocol.cpp``,
``tools/odrive/enums.py``):

* A line is a command ended by ``\n`` (an empty line gets "unknown command" in
  0.5.2-0.5.6, so never ``\r\n``); replies end with ``\r\n``; no echo; at most 256 chars.
* ``c m torque_Nm`` torque setpoint, ``v m turns_per_s`` velocity setpoint (both feed the
  watchdog and set control_mode), ``u m`` feeds the watchdog only, ``f m`` answers
  ``"pos vel"`` in turns and turns/s, ``r path`` answers the value (cut to 9 characters),
  ``w path value`` answers only on error.
"""
from __future__ import annotations

import dataclasses
import math

LINE_END = '\n'                    # not '\r\n': an empty line is "unknown command"
MAX_LINE_LEN = 256                 # ascii_protocol.cpp
REPLY_VALUE_MAX_CHARS = 9          # 'r' replies are cut to 9 characters (char[10] buffer)
AXIS_STATE_IDLE = 1                # AXIS_STATE (enums.py)
AXIS_STATE_CLOSED_LOOP_CONTROL = 8
CONTROL_MODE_TORQUE = 1            # CONTROL_MODE (enums.py)
CONTROL_MODE_VELOCITY = 2
WATCHDOG_TIMER_EXPIRED = 0x800     # axis error bit
NUM_AXES = 2
ERROR_PATHS: tuple[str, ...] = ('error', 'motor.error', 'encoder.error', 'controller.error')
"""Error words read per axis: ``axisN.<path>``."""
WRITE_ERROR_REPLIES: tuple[str, ...] = ('invalid property', 'not implemented',
                                        'invalid command format', 'invalid motor',
                                        'unknown command')
RAD_PER_TURN = 2.0 * math.pi


def _axis(axis: int) -> int:
    if axis not in range(NUM_AXES):
        raise ValueError(f'ODrive axis must be 0 or 1, got {axis}')
    return axis


def _num(value: float) -> str:
    if not math.isfinite(value):
        raise ValueError(f'ODrive setpoint must be finite, got {value}')
    return f'{value:.6f}'


def torque_command(axis: int, torque_nm: float) -> str:
    """``c <axis> <N m>``: torque setpoint (control mode TORQUE)."""
    return f'c {_axis(axis)} {_num(torque_nm)}{LINE_END}'


def zero_torque_line(axis: int) -> str:
    """``c <axis> 0``: the safe setpoint of one axis (the one place it is built)."""
    return torque_command(axis, 0.0)


def zero_torque_lines() -> list[str]:
    """Return the safe setpoint of every axis, one line each, axis 0 first."""
    return [zero_torque_line(a) for a in range(NUM_AXES)]


def is_zero_torque(lines: list[str]) -> bool:
    """Whether ``lines`` are exactly :func:`zero_torque_lines`."""
    return lines == zero_torque_lines()


def velocity_command(axis: int, velocity_turns_s: float) -> str:
    """``v <axis> <turns/s>``: velocity setpoint (control mode VELOCITY)."""
    return f'v {_axis(axis)} {_num(velocity_turns_s)}{LINE_END}'


def watchdog_feed(axis: int) -> str:
    """``u <axis>``: feed the watchdog only."""
    return f'u {_axis(axis)}{LINE_END}'


def feedback_request(axis: int) -> str:
    """``f <axis>``: ask for position [turns] and velocity [turns/s]."""
    return f'f {_axis(axis)}{LINE_END}'


def read_request(path: str) -> str:
    """``r <path>``: read a property."""
    return f'r {path}{LINE_END}'


def write_request(path: str, value: float | int | bool) -> str:
    """``w <path> <value>``: write a property (bools as 0/1)."""
    if isinstance(value, bool):
        text = '1' if value else '0'
    elif isinstance(value, int):
        text = str(value)
    else:
        text = _num(float(value))
    return f'w {path} {text}{LINE_END}'


def axis_path(axis: int, path: str) -> str:
    """``axisN.<path>``."""
    return f'axis{_axis(axis)}.{path}'


def parse_feedback(line: str) -> tuple[float, float]:
    """Parse an ``f`` reply ``"pos vel"`` -> (turns, turns/s); ValueError if malformed."""
    parts = line.strip().split()
    if len(parts) != 2:
        raise ValueError(f'bad ODrive feedback reply {line!r}')
    pos, vel = float(parts[0]), float(parts[1])
    if not (math.isfinite(pos) and math.isfinite(vel)):
        raise ValueError(f'non-finite ODrive feedback {line!r}')
    return pos, vel


def parse_int_reply(line: str) -> int:
    """Parse an ``r`` reply holding an integer (error words); ValueError if not one."""
    text = line.strip()
    if not text or len(text) > REPLY_VALUE_MAX_CHARS:
        raise ValueError(f'bad ODrive integer reply {line!r}')
    return int(text)


def is_error_reply(line: str) -> bool:
    """Return True for the error texts the ASCII protocol answers to a bad command."""
    text = line.strip().lower()
    return any(text.startswith(e) for e in WRITE_ERROR_REPLIES)


def rad_to_turns(value_rad: float) -> float:
    """Rad (or rad/s) -> turns (or turns/s)."""
    return value_rad / RAD_PER_TURN


def turns_to_rad(value_turns: float) -> float:
    """Convert turns (or turns/s) -> rad (or rad/s)."""
    return value_turns * RAD_PER_TURN


@dataclasses.dataclass(frozen=True, slots=True)
class Setpoint:
    """One axis setpoint after checking: the wire line and what happened to the value."""

    line: str
    wheel_value: float           # the value applied, wheel convention [N m or rad/s]
    torque_nm: float             # torque command for JointState effort (NaN in velocity mode)
    clamped: bool = False
    rejected: bool = False       # NaN/inf: replaced by zero torque


def make_setpoint(axis: int, velocity_mode: bool, value: float, direction: int,
                  torque_limit_nm: float, velocity_limit_rad_s: float) -> Setpoint:
    """Check, clamp and convert one wheel setpoint into the ASCII line for its axis.

    ``value`` is in the drive-forward wheel convention (N m, or rad/s in velocity mode);
    ``direction`` (+1/-1) maps it onto the motor. NaN or infinite values give zero torque.
    """
    if direction not in (1, -1):
        raise ValueError(f'direction must be +1 or -1, got {direction}')
    if not math.isfinite(value):
        return Setpoint(zero_torque_line(axis), 0.0, 0.0, rejected=True)
    limit = velocity_limit_rad_s if velocity_mode else torque_limit_nm
    clamped = abs(value) > limit
    v = max(-limit, min(limit, value))
    if velocity_mode:
        return Setpoint(velocity_command(axis, direction * rad_to_turns(v)), v, math.nan,
                        clamped)
    return Setpoint(torque_command(axis, direction * v), v, v, clamped)


class LineBuffer:
    r"""Splits a byte stream into text lines (``\r\n`` or ``\n``); bounded in length."""

    def __init__(self) -> None:
        self._buf = bytearray()
        self.overflows = 0

    def clear(self) -> None:
        """Forget partial input."""
        self._buf.clear()

    def feed(self, data: bytes) -> list[str]:
        """Append bytes; return complete lines without their endings."""
        self._buf += data
        lines: list[str] = []
        while True:
            i = self._buf.find(b'\n')
            if i < 0:
                break
            raw = bytes(self._buf[:i]).rstrip(b'\r')
            del self._buf[:i + 1]
            lines.append(raw.decode('ascii', errors='replace'))
        if len(self._buf) > MAX_LINE_LEN:
            self.overflows += 1
            self._buf.clear()
        return lines
