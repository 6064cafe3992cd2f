"""The rc_bridge's logic without ROS.

Sticks to velocities, the failsafe, the frame-lost timer, the arm-switch edges with
the neutral-stick rule, and the arm-request retry.

Times are seconds of a steady clock the caller passes in (the node uses its steady ROS
clock; tests pass numbers). The node maps :class:`RcOutput` onto messages and service
calls and logs :attr:`RcOutput.events`.
"""
from __future__ import annotations

import dataclasses
from typing import Optional, Sequence

from agro_drivers.sbus import codec
from agro_drivers.log_events import Event

NUM_AXES = 3                        # linear.x, linear.y, angular.z
NUM_MAPPED = NUM_AXES + 1           # ... and the arm switch
UNUSED_CHANNEL = -1

Axes = tuple[float, float, float]
ZERO: Axes = (0.0, 0.0, 0.0)


@dataclasses.dataclass(frozen=True)
class RcConfig:
    """The mapping and the timers (the rc_bridge parameters of the same names)."""

    channels: Sequence[int]
    scales: Sequence[float]
    center_value: float
    half_range_value: float
    deadband: float
    arm_threshold: float
    timeout_s: float
    frame_lost_timeout_s: float

    def __post_init__(self) -> None:
        if len(self.channels) != NUM_MAPPED or len(self.scales) != NUM_AXES:
            raise ValueError(f'channels needs {NUM_MAPPED} values and scales {NUM_AXES}')
        for ch in self.channels:
            if not (ch == UNUSED_CHANNEL or 0 <= ch < codec.NUM_CHANNELS):
                raise ValueError(f'channels must be 0..{codec.NUM_CHANNELS - 1} or -1, '
                                 f'got {list(self.channels)}')

    @property
    def arm_channel(self) -> int:
        """SBUS channel of the arm switch (-1: none)."""
        return self.channels[NUM_AXES]


@dataclasses.dataclass
class RcOutput:
    """What one frame or check produced: a velocity to publish (None: nothing), log lines."""

    axes: Optional[Axes] = None
    events: list[Event] = dataclasses.field(default_factory=list)


class ArmRequests:
    """The one pending arm/disarm request and its retry rule: one call in flight.

    A refused or unanswered disarm stays pending and is sent again, a refused arm is
    dropped (the pilot toggles the switch again). The latest request replaces an older
    one.
    """

    def __init__(self) -> None:
        self.target: Optional[bool] = None
        self.in_flight = False
        self.sent: list[bool] = []

    def request(self, value: bool) -> None:
        """Ask for ``value`` (True: arm)."""
        self.target = value

    def take(self, service_ready: bool) -> Optional[bool]:
        """Return the value to send now, or None.

        None: nothing pending, a call in flight, no service.
        """
        if self.target is None or self.in_flight or not service_ready:
            return None
        self.in_flight = True
        self.sent.append(self.target)
        return self.target

    def done(self, value: bool, ok: bool) -> None:
        """Return the answer to the call that sent ``value``."""
        self.in_flight = False
        if self.target == value and (ok or value):
            self.target = None          # done, or an arm refusal (not retried)


class RcLogic:
    """SBUS frames and time -> velocities and arm requests.

    * Sticks: per-axis ``scales`` of the normalised stick after the ``deadband``.
    * Outage (failsafe flag, frame-lost flag held ``frame_lost_timeout_s``, or no frame for
      ``timeout_s``): a zero velocity at once and a disarm request, once per outage; a frame
      the receiver marked lost never drives. After an outage the arm switch must go off and
      on again.
    * Arm switch: on -> off disarms; off -> on arms only with every stick neutral (inside
      the deadband, so the velocity just published is exactly zero), the rule the mode
      manager applies too; with a stick off centre the edge is refused and the switch must
      go off and on again. A switch already on at start (or after an outage) never arms.
    """

    def __init__(self, config: RcConfig) -> None:
        self.config = config
        self.arm = ArmRequests()
        self.link_ok = False                  # frames good: sticks may command
        self.frames = 0
        self.outages = 0
        self.outage_reason = 'no frames yet'
        self.refused_arms = 0
        self._last_frame_s: Optional[float] = None
        self._lost_since_s: Optional[float] = None
        self._switch_prev: Optional[bool] = None
        self._warned_switch_on = False

    def axes(self, frame: codec.SbusFrame) -> Axes:
        """Sticks -> (linear.x [m/s], linear.y [m/s], angular.z [rad/s])."""
        c = self.config
        out = []
        for ch, scale in zip(c.channels[:NUM_AXES], c.scales):
            if ch == UNUSED_CHANNEL:
                out.append(0.0)
                continue
            x = codec.normalized(frame.channels[ch], c.center_value, c.half_range_value)
            out.append(scale * codec.apply_deadband(x, c.deadband))
        return (out[0], out[1], out[2])

    def on_frame(self, time_s: float, frame: codec.SbusFrame) -> RcOutput:
        """One decoded frame received at ``time_s``."""
        out = RcOutput()
        self.frames += 1
        self._last_frame_s = time_s
        if frame.failsafe:
            self._outage(out, 'failsafe')
            return out
        if frame.frame_lost:
            if self._lost_since_s is None:
                self._lost_since_s = time_s
            if time_s - self._lost_since_s >= self.config.frame_lost_timeout_s:
                self._outage(out, 'frame lost')
            return out       # never drive from a frame the receiver marked as lost
        self._lost_since_s = None
        if not self.link_ok:
            self.link_ok = True
            out.events.append(Event('info', 'receiving SBUS frames'))
        axes = self.axes(frame)
        out.axes = axes
        arm_ch = self.config.arm_channel
        if arm_ch == UNUSED_CHANNEL:
            return out
        switch = codec.normalized(frame.channels[arm_ch], self.config.center_value,
                                  self.config.half_range_value) > self.config.arm_threshold
        if self._switch_prev is None:
            if switch and not self._warned_switch_on:
                self._warned_switch_on = True
                out.events.append(Event('warning', 'arm switch is on; turn it off and on '
                                        'again to arm'))
        elif switch and not self._switch_prev:
            if axes == ZERO:
                self.arm.request(True)
            else:
                self.refused_arms += 1
                out.events.append(Event('warning', 'arm switch on with a stick off centre: '
                                        'not arming; centre the sticks, then switch off and '
                                        'on again'))
        elif not switch and self._switch_prev:
            self.arm.request(False)
        self._switch_prev = switch
        return out

    def check(self, time_s: float) -> RcOutput:
        """Return the periodic check: no frame for ``timeout_s`` is an outage."""
        out = RcOutput()
        if (self._last_frame_s is not None and self.link_ok
                and time_s - self._last_frame_s > self.config.timeout_s):
            self._outage(out, f'no SBUS frame for {self.config.timeout_s:g} s')
        return out

    def _outage(self, out: RcOutput, reason: str) -> None:
        """Zero velocity (on every failsafe frame) and disarm, once per outage."""
        out.axes = ZERO
        if self.link_ok or self._switch_prev is not None:
            self.outages += 1
            self.outage_reason = reason
            out.events.append(Event('error', f'{reason}: zero velocity, disarming'))
            self.arm.request(False)
        self.link_ok = False
        self._switch_prev = None             # re-arming needs the switch off, then on
        self._warned_switch_on = False
