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
  0) and a replayed bag's (an old session) are ignored, message by message,
- with a robot key (a :class:`agro_common.signing.Verifier`): that ``/mode`` and the
  command are signed with it, their counters rise and they are fresh. An unsigned,
  mis-signed or replayed ``/mode`` is not taken at all (it neither refreshes nor changes
  the gate); such a command is refused and counted like the others.

Otherwise the actuator falls back to its safe output (zero torque, ODrive IDLE after its
watchdog; servos hold). Foreign publishers of the command topics and of ``/mode`` are
reported once each (the ROS glue names them from the graph), and so are two publishers
carrying the expected node's name.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Iterable, Optional

from agro_common import signing

MODE_FAULT = 3
"""agro_msgs/Mode.FAULT (repeated here so the core needs no message import; a unit test
checks it against the message)."""

DEFAULT_OWNER = 'attitude_controller'
"""The one node that writes ``wheels/command`` and ``steering/command``."""

DEFAULT_MODE_SOURCE = 'mode_manager'
"""The one node that publishes ``/mode``."""

WRONG_SESSION = 'wrong session'
"""Refusal kind of a command of another session (agro_drivers.command_check has it too)."""


@dataclasses.dataclass(frozen=True)
class Seal:
    """The signature fields of one message and the canonical bytes its MAC covers.

    :param data: :func:`agro_common.signing.mode_bytes` (or ``wheel_bytes`` ...) of the
        message's fields, built with ``counter``.
    """

    counter: int
    mac: bytes
    data: bytes


@dataclasses.dataclass(frozen=True)
class GateConfig:
    """:param mode_timeout_s: a ``/mode`` older than this is stale [s]."""

    mode_timeout_s: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mode_timeout_s) and self.mode_timeout_s > 0.0):
            raise ValueError(f'mode_timeout_s must be > 0, got {self.mode_timeout_s}')


class ActuatorGate:
    """Decides whether an actuator may act. Times are the caller's monotonic clock [s]."""

    def __init__(self, config: GateConfig, verifier: Optional[signing.Verifier] = None
                 ) -> None:
        self.config = config
        self.verifier = verifier
        """None: no robot key, nothing is verified (the simulator)."""
        self._mode_rx_s: Optional[float] = None
        self._state: Optional[int] = None
        self._armed = False
        self._session = 0
        self._conflict_until_s = -math.inf
        self._foreign: tuple[str, ...] = ()
        self._reported: set[str] = set()
        self.refused = 0
        """Commands refused because of their session or signature (count)."""
        self.last_refusal = ('', '')
        """Kind and detail of the last command or ``/mode`` refused by :meth:`check` or
        :meth:`on_mode`."""
        self.mode_refused = 0
        """``/mode`` messages not taken because of their signature (count)."""

    # -- inputs --------------------------------------------------------------------------
    @property
    def keyed(self) -> bool:
        """Whether ``/mode`` and commands must be signed."""
        return self.verifier is not None

    def _verify(self, stream: bytes, session: int, seal: Optional[Seal]) -> tuple[str, str]:
        if self.verifier is None:
            return '', ''
        if seal is None:
            return signing.UNSIGNED, 'no signature'
        return self.verifier.check(stream, session, seal.counter, seal.data, seal.mac)

    def on_mode(self, now_s: float, state: int, armed: bool, session: int,
                seal: Optional[Seal] = None) -> str:
        """Take a ``/mode`` message that arrived; return '' or why it was not taken.

        A session other than the fresh current one means two sources of ``/mode``: the
        gate stays closed until one of them has been silent for ``mode_timeout_s``. With a
        verifier, a ``/mode`` whose ``seal`` does not verify is not taken (the refusal kind
        is returned, :data:`agro_common.signing.UNSIGNED` ...).
        """
        session = int(session)
        kind, detail = self._verify(signing.MODE, session, seal)
        if kind:
            self.mode_refused += 1
            self.last_refusal = (kind, f'/mode {detail}')
            return kind
        if self.mode_fresh(now_s) and session != self._session:
            self._conflict_until_s = now_s + self.config.mode_timeout_s
        self._mode_rx_s = now_s
        self._state = int(state)
        self._armed = bool(armed)
        self._session = session
        return ''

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
            if self.mode_refused:
                return f'no /mode received ({self.mode_refused} refused, last: ' \
                    f'{self.last_refusal[0]})'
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

    def check(self, now_s: float, session: int, stream: bytes = signing.WHEELS,
              seal: Optional[Seal] = None) -> tuple[str, str]:
        """Return ``('', '')`` when a command carrying ``session`` (and ``seal``) is obeyed now.

        Else ``(kind, detail)``: the gate's reason (:meth:`why_disabled`), a signature
        refusal (checked first, even while the gate is closed, so a verifier keeps the
        writer's counter current) or :data:`WRONG_SESSION`. Signature and session
        refusals are counted in :attr:`refused`.
        """
        kind, detail = self._verify(stream, int(session), seal)
        if kind:
            self.refused += 1
            self.last_refusal = (kind, detail)
            return kind, detail
        why = self.why_disabled(now_s)
        if why:
            return why, why
        if int(session) != self._session or self._session == 0:
            self.refused += 1
            self.last_refusal = (WRONG_SESSION, f'command session {session}, /mode session '
                                                f'{self._session}')
            return self.last_refusal
        return '', ''

    def accept(self, now_s: float, session: int, stream: bytes = signing.WHEELS,
               seal: Optional[Seal] = None) -> bool:
        """Whether a command carrying ``session`` (and ``seal``) is obeyed now."""
        return self.check(now_s, session, stream, seal)[0] == ''

    @property
    def session(self) -> int:
        """The session of the last ``/mode`` (0 before any)."""
        return self._session

    @property
    def reported(self) -> tuple[str, ...]:
        """Every foreign publisher reported so far, sorted."""
        return tuple(sorted(self._reported))
