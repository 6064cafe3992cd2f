"""The um7_driver's logic without ROS.

What a decoded UM7 packet becomes, which values are dropped, when an orientation is
fresh, the accelerometer-unit check and the link budget.

Times are seconds of a steady clock the caller passes in (the node uses its steady ROS
clock; tests pass numbers), so everything here is testable without a port or an executor.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Optional, Sequence

from agro_common.robot_model import STANDARD_GRAVITY_M_S2

from agro_drivers.um7 import codec
from agro_drivers.log_events import Event, RateLimit
from agro_drivers.um7.device import (ACCEL_UNITS, BITS_PER_BYTE_8N1, LINK_BUDGET_FRACTION,
                                     Um7Config)

ACCEL_SCALE = {'g': STANDARD_GRAVITY_M_S2, 'm/s2': 1.0}
"""Factor from the sensor's DREG_ACCEL_PROC unit to m/s^2."""

REPEAT_LOG_PERIOD_S = 1.0
"""A repeated warning (zero quaternion, non-finite values) at most this often."""

Vec3 = codec.Vec3
Quat = codec.Quat


def _finite(values: Sequence[float]) -> bool:
    return all(math.isfinite(v) for v in values)


@dataclasses.dataclass(frozen=True)
class ImuSample:
    """One /imu/data sample in the published frames (FLU body, ``world_frame`` world).

    ``accel_m_s2`` None: no acceleration yet; ``orientation_xyzw`` None: no fresh
    orientation (REP-145: covariance[0] = -1 for that field).
    """

    gyro_rad_s: Vec3
    accel_m_s2: Optional[Vec3]
    orientation_xyzw: Optional[Quat]


@dataclasses.dataclass
class Um7Output:
    """What one data packet turned into; None fields publish nothing; ``events`` to log."""

    imu: Optional[ImuSample] = None
    rpy_rad: Optional[Vec3] = None
    temperature_c: Optional[float] = None
    events: list[Event] = dataclasses.field(default_factory=list)


class AccelUnitCheck:
    """Once per connection: the mean |a| over the first ``duration_s`` must be about 1 g.

    The UM7's processed-accel unit is in conflict between sources (vendor register map:
    m/s^2; both ROS drivers: g), so the unit is a parameter and this check says when the
    data disagrees with it. :attr:`result` is 'pending', 'off', 'ok' or what was wrong.
    """

    def __init__(self, duration_s: float, tolerance_m_s2: float, unit: str) -> None:
        self.duration_s = duration_s
        self.tolerance_m_s2 = tolerance_m_s2
        self.unit = unit
        self.result = 'off' if duration_s <= 0.0 else 'pending'
        self._done_generation: Optional[int] = None
        self._start_s: Optional[float] = None
        self._norms: list[float] = []
        self._z: list[float] = []

    def add(self, time_s: float, accel_m_s2: Vec3, generation: int) -> Optional[str]:
        """One sample (FLU, m/s^2) of connection ``generation``.

        A warning text once the window is complete and the data disagrees, else None.
        """
        if self.duration_s <= 0.0 or self._done_generation == generation:
            return None
        if self._start_s is None:
            self._start_s = time_s
        self._norms.append(math.sqrt(sum(a * a for a in accel_m_s2)))
        self._z.append(accel_m_s2[2])
        if time_s - self._start_s < self.duration_s:
            return None
        mean = sum(self._norms) / len(self._norms)
        mean_z = sum(self._z) / len(self._z)
        self._norms, self._z, self._start_s = [], [], None
        self._done_generation = generation
        g = STANDARD_GRAVITY_M_S2
        if abs(mean - g) > self.tolerance_m_s2:
            other = 'm/s2' if self.unit == 'g' else 'g'
            self.result = f'|a| {mean:.2f} m/s^2'
            return (f"UM7: mean |accel| at start is {mean:.3f} m/s^2 with accel_unit "
                    f"'{self.unit}', expected {g:.3f} at rest: the unit is probably "
                    f"'{other}' (or the robot was moving)")
        if mean_z < 0.0:
            self.result = f'z {mean_z:.2f} m/s^2'
            return (f'UM7: z acceleration at start is {mean_z:.3f} m/s^2; REP-145 wants +g '
                    'with z up: sensor upside down or mount_* parameters wrong')
        self.result = 'ok'
        return None


@dataclasses.dataclass(frozen=True)
class LinkBudget:
    """Bytes per second the configured broadcasts need against what a line carries."""

    need_bytes_per_s: float
    line_baud: int

    @property
    def capacity_bytes_per_s(self) -> float:
        """What the line carries at 8N1 [bytes/s]."""
        return self.line_baud / BITS_PER_BYTE_8N1

    @property
    def load(self) -> float:
        """Fraction of the line the broadcasts use."""
        return self.need_bytes_per_s / self.capacity_bytes_per_s

    @property
    def ok(self) -> bool:
        """Within :data:`LINK_BUDGET_FRACTION` of the line."""
        return self.load <= LINK_BUDGET_FRACTION

    def warning(self) -> Optional[str]:
        """Return the log line when the rates need more than the line carries, else None."""
        if self.ok:
            return None
        return (f'UM7 rates need {self.need_bytes_per_s:.0f} bytes/s but {self.line_baud} '
                f'baud carries {self.capacity_bytes_per_s:.0f}: packets will be dropped. '
                'Lower rate_hz/euler_rate_hz or raise stream_baud.')


def link_budget(config: Um7Config, line_baud: int) -> LinkBudget:
    """Return the budget of ``config``'s broadcast rates on a line of ``line_baud``."""
    return LinkBudget(config.bytes_per_s(), int(line_baud))


class Um7Core:
    """Decoded packets -> the samples the node publishes, in the published frames.

    * Non-finite values in a checksum-valid packet are dropped, never published: a gyro or
      accel triple with NaN/inf drops that IMU sample, a non-finite temperature is not
      published; :attr:`nonfinite_dropped` counts the packets, and the node's diagnostics
      say WARN while the count grows.
    * The orientation is fresh only if a valid quaternion arrived within
      ``orientation_timeout_s``; an all-zero quaternion from the sensor (its EKF not
      running) or none yet makes the sample's orientation None (REP-145 "no estimate"),
      never the last good one republished as if it were new.
    """

    def __init__(self, converter: codec.FrameConverter, accel_unit: str,
                 orientation_timeout_s: float, accel_check: AccelUnitCheck) -> None:
        if accel_unit not in ACCEL_SCALE:
            raise ValueError(f'accel_unit must be one of {ACCEL_UNITS}, got {accel_unit!r}')
        self.converter = converter
        self.accel_scale = ACCEL_SCALE[accel_unit]
        self.orientation_timeout_s = orientation_timeout_s
        self.accel_check = accel_check
        self.accel_m_s2: Optional[Vec3] = None
        self.orientation_xyzw: Optional[Quat] = None
        self._orientation_time_s: Optional[float] = None
        self.health = 0
        self.temperature_c: Optional[float] = None
        self.euler_rate_deg_s: Optional[Vec3] = None
        self.last_sample_s: Optional[float] = None
        self.samples = 0
        self.nonfinite_dropped = 0
        """Packets with a NaN/inf value (those values dropped)."""
        self.zero_quaternions = 0
        """All-zero quaternions received (orientation marked not fresh)."""
        self.stale_orientations = 0
        """Samples published without an orientation (none fresh)."""
        self._reported_dropped = 0
        self._limit = RateLimit(REPEAT_LOG_PERIOD_S)

    def orientation_fresh(self, time_s: float) -> bool:
        """Whether a valid quaternion arrived within ``orientation_timeout_s``."""
        return (self._orientation_time_s is not None
                and time_s - self._orientation_time_s <= self.orientation_timeout_s)

    def update(self, time_s: float, data: codec.Um7Data, generation: int = 0) -> Um7Output:
        """Handle one decoded data packet at ``time_s`` [s], of connection ``generation``.

        The generation is for the once-per-connection accel check.
        """
        out = Um7Output()
        if data.quaternion_xyzw is not None:
            try:
                self.orientation_xyzw = self.converter.orientation(data.quaternion_xyzw)
                self._orientation_time_s = time_s
            except ValueError:          # all zero: the sensor has no attitude estimate
                self.zero_quaternions += 1
                self.orientation_xyzw = None
                self._orientation_time_s = None
                if self._limit.allow('zero_quaternion', time_s):
                    out.events.append(Event('warning', 'UM7: all-zero quaternion (no attitude '
                                            'estimate): orientation marked not fresh'))
        dropped = False
        accel = None
        if data.accel is not None:
            if _finite(data.accel):
                accel = self.converter.vector([a * self.accel_scale for a in data.accel])
                self.accel_m_s2 = accel
                warning = self.accel_check.add(time_s, accel, generation)
                if warning:
                    out.events.append(Event('warning', warning))
            else:
                dropped = True
        if data.health is not None:
            flags = codec.health_flags(data.health)
            if data.health != self.health and flags:
                out.events.append(Event('warning', f'UM7 health: {", ".join(flags)}'))
            self.health = data.health
        if data.euler_rate_deg_s is not None:
            self.euler_rate_deg_s = data.euler_rate_deg_s
        if data.temperature_c is not None:
            if math.isfinite(data.temperature_c):
                self.temperature_c = out.temperature_c = data.temperature_c
            else:
                dropped = True
        if data.euler_deg is not None:
            out.rpy_rad = self.converter.euler(data.euler_deg)
        if data.gyro_deg_s is not None:
            if not _finite(data.gyro_deg_s) or (data.accel is not None and accel is None):
                dropped = True          # never half a sample: both triples or nothing
            else:
                gyro = self.converter.vector([math.radians(g) for g in data.gyro_deg_s])
                fresh = self.orientation_fresh(time_s)
                if not fresh:
                    self.stale_orientations += 1
                out.imu = ImuSample(gyro, self.accel_m_s2,
                                    self.orientation_xyzw if fresh else None)
                self.samples += 1
                self.last_sample_s = time_s
        if dropped:
            self.nonfinite_dropped += 1
            if self._limit.allow('nonfinite', time_s):
                out.events.append(Event('warning', 'UM7: NaN/inf in a checksum-valid packet: '
                                        f'values dropped ({self.nonfinite_dropped} packets)'))
        return out

    def status(self, time_s: float, silence_timeout_s: float,
               config_ok: Optional[bool]) -> tuple[bool, str]:
        """(warn, message) for the driver's /diagnostics at ``time_s``.

        The port state is added by the node. WARN while no data flows, while packets with
        non-finite values keep coming (since the previous call), while no fresh
        orientation exists, on health flags and on a configuration the sensor did not
        acknowledge.
        """
        dropped_now = self.nonfinite_dropped - self._reported_dropped
        self._reported_dropped = self.nonfinite_dropped
        flags = codec.health_flags(self.health)
        if self.silent(time_s, silence_timeout_s):
            return True, 'no IMU data'
        if dropped_now:
            return True, (f'{dropped_now} packets with non-finite values dropped '
                          f'({self.nonfinite_dropped} in all)')
        if not self.orientation_fresh(time_s):
            return True, 'no fresh orientation (orientation_covariance[0] = -1)'
        if flags:
            return True, 'health: ' + ', '.join(flags)
        if config_ok is False:
            return True, 'configuration not acknowledged'
        return False, 'streaming'

    def silent(self, time_s: float, timeout_s: float) -> bool:
        """No IMU sample within ``timeout_s`` of ``time_s`` (or none ever)."""
        return self.last_sample_s is None or time_s - self.last_sample_s > timeout_s
