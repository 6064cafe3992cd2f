"""Pololu Maestro compact protocol and the steering angle <-> pulse mapping (no ROS imports).

Facts (docs/HARDWARE.md; source: the Pololu Maestro User's Guide, pololu.com/docs/0J40,
section 5.e):
Compact Set Target is ``0x84, channel, target & 0x7F, (target >> 7) & 0x7F`` with the
target in quarter-microseconds; target 0 turns the pulses off. Example: 1500 us on
channel 2 is ``84 02 70 2E``.
"""
from __future__ import annotations

import dataclasses
import math

SET_TARGET = 0x84                  # compact Set Target (0J40/5.e)
DATA_MASK = 0x7F                   # data bytes carry 7 bits
DATA_BITS = 7
QUARTER_US_PER_US = 4              # targets are in 0.25 us
MAX_CHANNEL = 23                   # Mini Maestro 24 has channels 0..23
MAX_TARGET = (1 << (2 * DATA_BITS)) - 1   # 14 bits
PULSES_OFF = 0                     # target 0: no pulses
MIN_PULSE_US = 1.0 / QUARTER_US_PER_US          # the shortest target the protocol carries
MAX_PULSE_US = MAX_TARGET / QUARTER_US_PER_US   # the longest (4095.75 us)


def set_target(channel: int, target_quarter_us: int) -> bytes:
    """Return the 4 bytes of Set Target for ``channel`` (target in quarter-us, 0 = off)."""
    if not 0 <= channel <= MAX_CHANNEL:
        raise ValueError(f'Maestro channel must be 0..{MAX_CHANNEL}, got {channel}')
    if not 0 <= target_quarter_us <= MAX_TARGET:
        raise ValueError(f'Maestro target must be 0..{MAX_TARGET} quarter-us, '
                         f'got {target_quarter_us}')
    return bytes((SET_TARGET, channel, target_quarter_us & DATA_MASK,
                  (target_quarter_us >> DATA_BITS) & DATA_MASK))


def us_to_quarter_us(pulse_us: float) -> int:
    """Pulse width [us] -> Maestro target [quarter-us], rounded."""
    return int(round(pulse_us * QUARTER_US_PER_US))


def decode_set_targets(data: bytes) -> list[tuple[int, int]]:
    """(channel, target quarter-us) of every complete Set Target in ``data`` (emulators)."""
    out: list[tuple[int, int]] = []
    i = 0
    while i + 4 <= len(data):
        if data[i] != SET_TARGET:
            i += 1
            continue
        out.append((data[i + 1], data[i + 2] | (data[i + 3] << DATA_BITS)))
        i += 4
    return out


@dataclasses.dataclass(frozen=True, slots=True)
class ServoCalibration:
    """One steering servo: pulse = center_us + us_per_rad * angle, within [min_us, max_us].

    ``us_per_rad`` carries the sign (servo mounted mirrored -> negative).
    """

    center_us: float
    us_per_rad: float
    min_us: float
    max_us: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.us_per_rad) and self.us_per_rad != 0.0):
            raise ValueError('us_per_rad must be finite and non-zero')
        if not self.min_us < self.max_us:
            raise ValueError(f'min_us {self.min_us} must be below max_us {self.max_us}')
        if not self.min_us <= self.center_us <= self.max_us:
            raise ValueError(f'center_us {self.center_us} outside [{self.min_us}, '
                             f'{self.max_us}]')

    def pulse_us(self, angle_rad: float) -> tuple[float, bool]:
        """Pulse width for ``angle_rad`` and whether it was clamped to the range."""
        if not math.isfinite(angle_rad):
            raise ValueError(f'steering angle must be finite, got {angle_rad}')
        us = self.center_us + self.us_per_rad * angle_rad
        clamped = us < self.min_us or us > self.max_us
        return min(self.max_us, max(self.min_us, us)), clamped

    def angle_rad(self, pulse_us: float) -> float:
        """Steering angle for a pulse width (inverse of :meth:`pulse_us`)."""
        return (pulse_us - self.center_us) / self.us_per_rad
