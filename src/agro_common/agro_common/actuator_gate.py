"""The arming gate every actuator applies to the commands it receives (no ROS imports).

Safety is decided at the actuators, the way flight stacks gate their outputs on arming. A
driver (or the simulator) acts on a command only while

- the last ``/mode`` it received is *fresh* (received within ``mode_timeout_s`` on the
  actuator's own clock; the mode manager republishes it at ``mode_rate_hz``),
- that ``/mode`` says armed and not FAULT,
- no second ``/mode`` session is being heard (two mode managers, or a bag of a recorded
  throw played while the robot runs), and only the mode manager publishes ``/mode``,
- the command carries the session of that ``/mode`` (agro_msgs ``session``): the actuator
  writer copies it from the ``/mode`` it runs under, so a stray script's commands (session
  0) and a replayed bag's (an old session) are ignored, message by message.

Otherwise the actuator falls back to its safe output (zero torque, ODrive IDLE after its
watchdog; servos hold). Foreign publishers of the command topics and of ``/mode`` are
reported once each (the ROS glue names them from the graph).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Iterable, Optional

MODE_FAULT = 3
"""agro_msgs/Mode.FAULT (repeated here so the core needs no message import; a unit test
checks it against the message)."""

DEFAULT_OWNER = 'attitude_controller'
"""The one node that writes ``wheels/command`` and ``steering/command``."""

DEFAULT_MODE_SOURCE = 'mode_manager'
"""The one node that publishes ``/mode``."""


@dataclasses.dataclass(frozen=True)
class GateConfig:
    """:param mode_timeout_s: a ``/mode`` older than this is stale [s]."""

    mode_timeout_s: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mode_timeout_s) and self.mode_timeout_s > 0.0):
            raise ValueError(f'mode_timeout_s must be > 0, got {self.mode_timeout_s}')


class ActuatorGate:
    """Decides whether an actuator may act. Times are the caller's monotonic clock [s]."""

    def __init__(self, config: GateConfig) -> None:
        self.config = config
        self._mode_rx_s: Optional[float] = None
        self._state: Optional[int] = None
        self._armed = False
        self._session = 0
        self._conflict_until_s = -math.inf
        self._foreign: tuple[str, ...] = ()
        self._reported: set[str] = set()
        self.refused = 0
        """Commands refused because of their session (count)."""

    # -- inputs --------------------------------------------------------------------------
    def on_mode(self, now_s: float, state: int, armed: bool, session: int) -> None:
        """Take a ``/mode`` message that arrived.

        A session other than the fresh current one means two sources of ``/mode``: the
        gate stays closed until one of them has been silent for ``mode_timeout_s``.
        """
        session = int(session)
        if self.mode_fresh(now_s) and session != self._session:
            self._conflict_until_s = now_s + self.config.mode_timeout_s
        self._mode_rx_s = now_s
        self._state = int(state)
        self._armed = bool(armed)
        self._session = session

    def set_foreign_publishers(self, names: Iterable[str]) -> list[str]:
        """Return the nodes other than the expected ones that now publish the gated topics.

        The gated topics are ``/mode`` and the command topics (from the ROS graph).
        While there is any such node, the gate is closed. Returns the names not reported
        before (report each once).
        """
        self._foreign = tuple(sorted(set(names)))
        new = [n for n in self._foreign if n not in self._reported]
        self._reported.update(new)
        return new

    # -- decisions -----------------------------------------------------------------------
    def mode_fresh(self, now_s: float) -> bool:
        """Whether a ``/mode`` arrived within the timeout."""
        return self._mode_rx_s is not None and \
            now_s - self._mode_rx_s <= self.config.mode_timeout_s

    def enabled(self, now_s: float) -> bool:
        """Whether the actuator may act now (a command must still pass :meth:`accept`)."""
        return self.why_disabled(now_s) == ''

    def why_disabled(self, now_s: float) -> str:
        """Return a short human reason for :meth:`enabled` being false ('' when enabled)."""
        if self._mode_rx_s is None:
            return 'no /mode received'
        if not self.mode_fresh(now_s):
            return f'/mode stale ({now_s - self._mode_rx_s:.3f} s old)'
        if now_s < self._conflict_until_s:
            return 'two /mode sessions heard'
        if self._foreign:
            return 'foreign publisher: ' + ', '.join(self._foreign)
        if self._state == MODE_FAULT:
            return 'mode FAULT'
        if not self._armed:
            return 'disarmed'
        return ''

    def accept(self, now_s: float, session: int) -> bool:
        """Whether a command carrying ``session`` is obeyed now."""
        if not self.enabled(now_s):
            return False
        if int(session) != self._session or self._session == 0:
            self.refused += 1
            return False
        return True

    @property
    def session(self) -> int:
        """The session of the last ``/mode`` (0 before any)."""
        return self._session

    @property
    def reported(self) -> tuple[str, ...]:
        """Every foreign publisher reported so far, sorted."""
        return tuple(sorted(self._reported))
