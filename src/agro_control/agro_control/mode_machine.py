"""AGRO's mode state machine (no ROS imports, deterministic).

States (values equal agro_msgs/Mode's constants):

- GROUND: teleop drives; nothing moves while disarmed.
- FREEFALL: airborne; the attitude law drives wheels and steering.
- LANDING: impact seen; wheels braked, steering held, waiting to settle.
- FAULT: IMU silent or a driver fault; zero torque until re-armed.

Transitions (each returned as a :class:`Transition` with a reason):

- GROUND -> FREEFALL: armed, and ``|f| < freefall_threshold_m_s2`` on every sample for
  ``freefall_debounce_s``, timed from the first sample below the threshold (``f`` = measured
  specific force; 0 in free fall, about g at rest, more when braking or on a bump). A fall
  that starts from a still hold waits only ``freefall_still_debounce_s``: when, up to the
  first sample below the threshold, ``|omega| < freefall_still_rate_rad_s`` and ``||f| - g|
  < freefall_still_accel_tolerance_m_s2`` held on every sample for ``freefall_still_time_s``
  (0: never, every fall waits ``freefall_debounce_s``). A robot is thrown into a hop only
  by motion (a bump, braking), never from standing still, so the short wait is for falls
  from a hand held still, a fixture or a standing start (tools/detector_study.py).
- FREEFALL -> LANDING: one sample with ``|f| > impact_threshold_m_s2`` (impact), or
  ``|f| > contact_threshold_m_s2`` on every sample for ``contact_debounce_s`` (sustained
  ground contact, a soft landing).
- LANDING -> GROUND: ``|omega| < settle_rate_rad_s`` and ``||f| - g| <
  settle_accel_tolerance_m_s2`` on every sample for ``settle_time_s``.
- any -> FAULT (and disarmed): :meth:`check_imu_timeout` with a silence longer than
  ``imu_timeout_s`` while armed, or :meth:`driver_fault`.
- arming: :meth:`arm` (refused while the IMU is silent); from FAULT it re-arms into GROUND.
  :meth:`disarm` from FREEFALL or LANDING returns to GROUND (zero torque).
- :meth:`follow`: a copy of the machine (the attitude controller's) takes arming and FAULT
  from the authority's published state.

All timing uses the IMU sample times passed to :meth:`update`, so a recorded stream gives
the same transitions on any machine. A LANDING never goes back to FREEFALL (a bounce is
short, and braking the wheels is the right thing then).
"""
from __future__ import annotations

import dataclasses
import enum
import math
from typing import Optional, Sequence

from agro_control.number_fields import NumberFields
from agro_common.robot_model import STANDARD_GRAVITY_M_S2

_TIME_EPS_S = 1e-9


class _Hold:
    """How long a condition has held on consecutive samples (a debounce timer)."""

    def __init__(self) -> None:
        self.since_s: Optional[float] = None

    def update(self, holds: bool, time_s: float) -> float:
        """Feed one sample; returns how long the condition has held [s] (-1 if it does not)."""
        if not holds:
            self.since_s = None
            return -1.0
        if self.since_s is None:
            self.since_s = time_s
        return time_s - self.since_s

    def reset(self) -> None:
        """Forget the run."""
        self.since_s = None


def _held(held_s: float, needed_s: float) -> bool:
    return held_s >= 0.0 and held_s >= needed_s - _TIME_EPS_S
"""Slack on debounce comparisons against sample-time round-off [s]."""


class ModeState(enum.IntEnum):
    """The mode; values are agro_msgs/Mode's constants."""

    GROUND = 0
    FREEFALL = 1
    LANDING = 2
    FAULT = 3


@dataclasses.dataclass(frozen=True)
class ModeConfig(NumberFields):
    """Detection thresholds and times (units in the names)."""

    field_label = 'mode parameter'

    freefall_threshold_m_s2: float
    freefall_debounce_s: float
    impact_threshold_m_s2: float
    contact_threshold_m_s2: float
    contact_debounce_s: float
    settle_rate_rad_s: float
    settle_time_s: float
    settle_accel_tolerance_m_s2: float
    imu_timeout_s: float
    freefall_still_debounce_s: float
    freefall_still_time_s: float
    freefall_still_rate_rad_s: float
    freefall_still_accel_tolerance_m_s2: float

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.freefall_threshold_m_s2 < self.contact_threshold_m_s2 \
                <= self.impact_threshold_m_s2:
            raise ValueError('mode parameters: need freefall_threshold < contact_threshold '
                             '<= impact_threshold')


@dataclasses.dataclass(frozen=True)
class Transition:
    """A change of state or of the armed flag."""

    time_s: float
    previous: ModeState
    state: ModeState
    armed: bool
    reason: str


class ModeMachine:
    """The state machine; feed every IMU sample to :meth:`update`."""

    def __init__(self, config: ModeConfig, armed: bool = False) -> None:
        self.config = config
        self.state = ModeState.GROUND
        self.armed = bool(armed)
        self.reason = 'armed on start' if armed else 'started disarmed'
        self._below = _Hold()
        self._contact = _Hold()
        self._settled = _Hold()
        self._still = _Hold()
        self._still_before = False    # still for freefall_still_time_s up to the last sample
        self._from_still = False      # the current run below the threshold began still

    # -- IMU samples ---------------------------------------------------------------------
    def update(self, time_s: float, specific_force_m_s2: Sequence[float],
               angular_velocity_rad_s: Sequence[float]) -> Optional[Transition]:
        """Process one IMU sample.

        Time [s], specific force [m/s^2] and body rate [rad/s] (3-vectors). Returns
        the transition it caused, if any.
        """
        c = self.config
        fx, fy, fz = (float(v) for v in specific_force_m_s2)
        f = math.sqrt(fx * fx + fy * fy + fz * fz)
        if self.state == ModeState.GROUND:
            starts = self._below.since_s is None
            below = self._below.update(f < c.freefall_threshold_m_s2, time_s)
            if below >= 0.0 and starts:
                self._from_still = self._still_before
            wx, wy, wz = (float(v) for v in angular_velocity_rad_s)
            still = (math.sqrt(wx * wx + wy * wy + wz * wz) < c.freefall_still_rate_rad_s
                     and abs(f - STANDARD_GRAVITY_M_S2) < c.freefall_still_accel_tolerance_m_s2)
            self._still_before = c.freefall_still_time_s > 0.0 and _held(
                self._still.update(still, time_s), c.freefall_still_time_s)
            needed = c.freefall_still_debounce_s if self._from_still else c.freefall_debounce_s
            if self.armed and _held(below, needed):
                return self._go(time_s, ModeState.FREEFALL,
                                f'freefall: |f| < {c.freefall_threshold_m_s2:g} m/s^2 '
                                f'for {below * 1e3:.0f} ms'
                                + (' after a still hold' if self._from_still else ''))
        elif self.state == ModeState.FREEFALL:
            if f > c.impact_threshold_m_s2:
                return self._go(time_s, ModeState.LANDING,
                                f'impact: |f| = {f:.1f} m/s^2 > {c.impact_threshold_m_s2:g}')
            held = self._contact.update(f > c.contact_threshold_m_s2, time_s)
            if _held(held, c.contact_debounce_s):
                return self._go(time_s, ModeState.LANDING,
                                f'ground contact: |f| > {c.contact_threshold_m_s2:g} m/s^2 '
                                f'for {held * 1e3:.0f} ms')
        elif self.state == ModeState.LANDING:
            wx, wy, wz = (float(v) for v in angular_velocity_rad_s)
            rate = math.sqrt(wx * wx + wy * wy + wz * wz)
            calm = (rate < c.settle_rate_rad_s
                    and abs(f - STANDARD_GRAVITY_M_S2) < c.settle_accel_tolerance_m_s2)
            held = self._settled.update(calm, time_s)
            if _held(held, c.settle_time_s):
                return self._go(time_s, ModeState.GROUND,
                                f'settled: |omega| < {c.settle_rate_rad_s:g} rad/s '
                                f'for {held * 1e3:.0f} ms')
        return None

    # -- events --------------------------------------------------------------------------
    def check_imu_timeout(self, time_s: float, silence_s: float) -> Optional[Transition]:
        """Handle an IMU that has been silent for ``silence_s`` [s].

        FAULT if armed and longer than ``imu_timeout_s``.
        """
        if self.armed and self.state != ModeState.FAULT and silence_s > self.config.imu_timeout_s:
            return self._go(time_s, ModeState.FAULT,
                            f'IMU silent for {silence_s * 1e3:.0f} ms '
                            f'(> {self.config.imu_timeout_s * 1e3:.0f} ms)', armed=False)
        return None

    def driver_fault(self, time_s: float, reason: str) -> Optional[Transition]:
        """Handle a fault a driver reported: FAULT (disarmed) from any state."""
        if self.state == ModeState.FAULT:
            return None
        return self._go(time_s, ModeState.FAULT, f'driver fault: {reason}', armed=False)

    def arm(self, time_s: float, imu_silence_s: float) -> tuple[bool, str, Optional[Transition]]:
        """Arm (the /arm service or the RC arm switch).

        Refused while the IMU has been silent longer than ``imu_timeout_s`` (``inf`` if
        never heard). From FAULT it re-arms into GROUND. Returns (accepted, message,
        transition).
        """
        if imu_silence_s > self.config.imu_timeout_s:
            return False, 'refused: no IMU data', None
        if self.state == ModeState.FAULT:
            return True, 're-armed', self._go(time_s, ModeState.GROUND,
                                              f're-armed after: {self.reason}', armed=True)
        if self.armed:
            return True, 'already armed', None
        return True, 'armed', self._go(time_s, self.state, 'armed', armed=True)

    def disarm(self, time_s: float) -> Optional[Transition]:
        """Disarm: nothing moves. FREEFALL and LANDING fall back to GROUND; FAULT stays."""
        if not self.armed:
            return None
        state = ModeState.FAULT if self.state == ModeState.FAULT else ModeState.GROUND
        return self._go(time_s, state, 'disarmed', armed=False)

    def follow(self, time_s: float, state: ModeState, armed: bool,
               reason: str) -> Optional[Transition]:
        """Adopt the arming and FAULT of the authority.

        The attitude controller runs a copy of the machine and takes these from the mode
        manager's ``/mode``; FREEFALL, LANDING and GROUND it detects itself from the
        samples. Returns the transition, if any.
        """
        if state == ModeState.FAULT:
            if self.state == ModeState.FAULT and not self.armed:
                return None
            return self._go(time_s, ModeState.FAULT, reason, armed=False)
        if not armed:
            if self.state == ModeState.FAULT:
                return self._go(time_s, ModeState.GROUND, reason, armed=False)
            return self.disarm(time_s)
        if self.state == ModeState.FAULT:
            return self._go(time_s, ModeState.GROUND, reason, armed=True)
        if not self.armed:
            return self._go(time_s, self.state, reason, armed=True)
        return None

    # -- internals -----------------------------------------------------------------------
    def _go(self, time_s: float, state: ModeState, reason: str,
            armed: Optional[bool] = None) -> Transition:
        previous = self.state
        self.state = state
        if armed is not None:
            self.armed = armed
        self.reason = reason
        self._below.reset()
        self._contact.reset()
        self._settled.reset()
        if state != previous:   # arming alone does not make the robot less still
            self._still.reset()
            self._still_before = self._from_still = False
        return Transition(time_s, previous, state, self.armed, reason)
