"""One ODrive board on a serial link (no ROS imports).

Start-up sequence, setpoints, watchdog feeding, feedback polling, error words, a board that
stops answering, and the safe state. The odrive_driver node is a thin layer over it.

The board's watchdog (firmware 0.5.6 ``Axis::watchdog_check``) latches axis error 0x800
and puts the axis IDLE when it is not fed for ``watchdog_timeout_s``. The worker feeds it a
quarter timeout after the last feed, also between and during the queries of a burst (the
eight error reads, a feedback poll), so no feed gap exceeds about a quarter timeout plus
one read slice. If it expires anyway (the process stalled: a loaded machine, SIGSTOP)
while the driver is disarmed (:attr:`OdriveDevice.armed` False, set by the node from its
arming gate), the watchdog-only error is cleared (``sc``) and the axes are put back in
closed loop at the next error check, without a restart; any other error bit, or an expiry
while armed, is a fault (zero torque, IDLE) until the errors are gone, and a watchdog-only
fault is cleared the same way once disarmed.
"""
from __future__ import annotations

import dataclasses
import threading
import time
from typing import Any, Callable, Optional

from agro_drivers.odrive import codec
from agro_drivers.serial_link import Logger, SerialLink

FEED_FRACTION = 0.25               # feed the watchdog after a quarter of its timeout
LOG_THROTTLE_S = 1.0
QUEUE_MAX = 100
AXES = tuple(range(codec.NUM_AXES))


@dataclasses.dataclass(frozen=True)
class OdriveConfig:
    """Timing of the worker (all seconds)."""

    watchdog_timeout_s: float
    feedback_period_s: float
    error_check_period_s: float
    reply_timeout_s: float
    command_timeout_s: float
    max_missed_feedback: int = 10
    """Feedback polls in a row without a valid reply (silence or garbage) before the board
    counts as lost: zero torque, diagnostics ERROR, until a poll is answered again. Also
    lost once the last valid reply is older than that many poll periods: a silent board's
    polls each wait ``reply_timeout_s``, so counting alone took 10 x 50 ms (measured
    0.57-0.64 s to FAULT) instead of the 100 ms the count stands for."""

    def __post_init__(self) -> None:
        if self.max_missed_feedback < 1:
            raise ValueError(f'max_missed_feedback must be >= 1, got {self.max_missed_feedback}')


@dataclasses.dataclass
class AxisFeedback:
    """One ``f`` reply in motor units."""

    position_turns: float
    velocity_turns_s: float


class OdriveDevice:
    """Worker-thread side of one board (no ROS).

    ``emit_state(stamp, feedback_per_axis)`` gets each complete feedback poll;
    ``now()`` stamps it.
    """

    def __init__(self, link: SerialLink, config: OdriveConfig, logger: Logger,
                 now: Callable[[], Any],
                 emit_state: Callable[[Any, list[AxisFeedback]], None]) -> None:
        self.link = link
        self.config = config
        self._log = logger
        self._now = now
        self._emit_state = emit_state
        self._lines = codec.LineBuffer()
        self._buffered: list[str] = []
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._pending: Optional[list[str]] = None
        self._initialised_generation = 0
        mono = time.monotonic()
        self._last_feed = mono
        self._last_command = mono
        self._stale_zeroed = True
        self._next_poll = mono
        self._next_error_check = mono
        self.fault = False
        self.fault_reason = ''
        self.missed_feedback = 0
        """Feedback polls in a row that got no valid reply."""
        self._last_answered = mono                  # monotonic time of the last valid poll
        self.feedback_lost = False
        self.feedback_lost_reason = ''
        self.error_words: dict[str, int] = {}
        self.reply_timeouts = 0
        self.last_problem = ''
        self.bad_replies = 0
        self.device_messages = 0
        self.polls = 0
        self.sent_setpoints = 0
        self.watchdog_feeds = 0
        self.watchdog_recoveries = 0
        """Watchdog-only errors cleared while disarmed (``sc`` and closed loop again)."""
        self.armed = False
        """The driver's arming gate is open (set by the node; read by the worker)."""

    # --- node thread -----------------------------------------------------------------------
    def submit(self, lines: list[str]) -> None:
        """Hand the latest setpoint lines (one per axis) to the worker; the newest wins."""
        with self._lock:
            self._pending = lines
        self._wake.set()

    def stop_wait(self) -> None:
        """Wake the worker (so it notices a stop request)."""
        self._wake.set()

    # --- worker thread -------------------------------------------------------------------
    def step(self) -> None:
        """One loop turn."""
        link = self.link
        if not link.is_open:
            link.poll_open()
            if not link.is_open:
                time.sleep(self.config.reply_timeout_s)
                return
        if link.generation != self._initialised_generation:
            self._initialised_generation = link.generation
            self._lines.clear()
            self._buffered.clear()
            link.reset_input()
            self.initialise()
            self._last_answered = time.monotonic()   # judge silence from the reconnect
        now = time.monotonic()
        wait_s = min(self._next_poll, self._next_error_check,
                     self._last_feed + FEED_FRACTION * self.config.watchdog_timeout_s) - now
        if wait_s > 0:
            self._wake.wait(wait_s)
        self._wake.clear()
        with self._lock:
            lines, self._pending = self._pending, None
        now = time.monotonic()
        if lines is not None:
            self._last_command = now
            if self.fault or self.feedback_lost:
                lines = codec.zero_torque_lines()
            # zero torque needs no stale-command timeout (and no warning) after it
            self._stale_zeroed = codec.is_zero_torque(lines)
            self._send(''.join(lines))
            self.sent_setpoints += 1
        elif not self._stale_zeroed and now - self._last_command > self.config.command_timeout_s:
            self._stale_zeroed = True
            self._log.warning(f'no wheel command for {self.config.command_timeout_s:g} s: '
                              'zero torque')
            self._send(''.join(codec.zero_torque_lines()))
        else:
            self._feed_if_due()
        if now >= self._next_poll:
            self._next_poll = max(self._next_poll + self.config.feedback_period_s, now)
            self._poll_feedback()
        if now >= self._next_error_check:
            self._next_error_check = now + self.config.error_check_period_s
            self.check_errors()

    def _feed_if_due(self) -> None:
        """Feed both axes' watchdogs when a quarter timeout has passed since the last feed.

        Called between loop turns and before and during every query, so a burst of
        back-to-back queries (each may wait up to ``reply_timeout_s``) never starves it.
        """
        if time.monotonic() - self._last_feed >= FEED_FRACTION * self.config.watchdog_timeout_s:
            if self._send(''.join(codec.watchdog_feed(a) for a in AXES)):
                self.watchdog_feeds += 1

    def _send(self, text: str, feeds_watchdog: bool = True) -> bool:
        """Write lines.

        ``feeds_watchdog``: they hold a setpoint or ``u`` (``f``/``r``/``w`` do not feed
        the ODrive watchdog).
        """
        ok = self.link.write(text.encode('ascii'))
        if ok and feeds_watchdog:
            self._last_feed = time.monotonic()
        return ok

    def _take_unsolicited(self) -> None:
        for line in self._buffered:
            self._device_message(line)
        self._buffered.clear()

    def _device_message(self, line: str) -> None:
        if not line.strip():
            return
        self.device_messages += 1
        self._log.warning(f'ODrive says {line.strip()!r} (reply to no query; a rejected '
                          'write?)')

    def query(self, request: str) -> Optional[str]:
        """Send ``request`` and return its one-line reply, or None after the timeout."""
        self._take_unsolicited()
        self._feed_if_due()
        if not self._send(request, feeds_watchdog=False):
            return None
        deadline = time.monotonic() + self.config.reply_timeout_s
        while True:
            # read before looking at the clock: a thread that lost the CPU past the
            # deadline still takes the reply that arrived meanwhile (else it would count
            # as no reply, and the next query would take it as its own)
            data = self.link.read()
            if not self.link.is_open:
                return None
            self._feed_if_due()   # a slow reply must not starve the watchdog
            if data:
                self._buffered += self._lines.feed(data)
            while self._buffered:
                line = self._buffered.pop(0)
                if codec.is_error_reply(line):
                    self._device_message(line)
                    if request.startswith('r '):
                        return None     # probably this read's answer ("invalid property")
                    continue            # a late answer to an earlier write

                return line
            if time.monotonic() >= deadline:
                break
        self.reply_timeouts += 1
        self.last_problem = f'no reply to {request.strip()!r} in {self.config.reply_timeout_s:g} s'
        self._log.debug(f'ODrive: {self.last_problem}')
        return None

    @staticmethod
    def watchdog_only(words: dict[str, int]) -> bool:
        """Return whether the only error bit set in ``words`` is an axis watchdog expiry."""
        axis_keys = {codec.axis_path(a, 'error') for a in AXES}
        return any(words.values()) and all(
            (v & ~codec.WATCHDOG_TIMER_EXPIRED) == 0 if k in axis_keys else v == 0
            for k, v in words.items())

    def _clear_watchdog_error(self) -> None:
        """Feed, then ``sc``: the error is cleared with the timer full (no instant re-latch)."""
        self._send(''.join(codec.watchdog_feed(a) for a in AXES) + 'sc' + codec.LINE_END)

    def initialise(self) -> None:
        """On every (re)connect, and to leave a fault whose errors are gone.

        Clear a watchdog-only error, arm the watchdog, zero torque, request
        closed-loop control.
        """
        words = self.read_errors()
        if words is not None and self.watchdog_only(words):
            self._log.info('ODrive: clearing a watchdog-expired error left from before')
            self._clear_watchdog_error()
        self._closed_loop()
        self._log.info(f'ODrive on {self.link.port}: watchdog {self.config.watchdog_timeout_s:g}'
                       ' s, closed loop requested')

    def _closed_loop(self) -> None:
        """Arm the watchdog, zero torque and request closed loop on both axes; no fault."""
        text = ''
        for a in AXES:
            text += codec.write_request(codec.axis_path(a, 'config.watchdog_timeout'),
                                        float(self.config.watchdog_timeout_s))
            text += codec.watchdog_feed(a)
            text += codec.write_request(codec.axis_path(a, 'config.enable_watchdog'), True)
            text += codec.zero_torque_line(a)
            text += codec.write_request(codec.axis_path(a, 'requested_state'),
                                        codec.AXIS_STATE_CLOSED_LOOP_CONTROL)
        self._send(text)
        self.fault = False
        self.fault_reason = ''
        self._next_error_check = time.monotonic() + self.config.error_check_period_s

    def read_errors(self) -> Optional[dict[str, int]]:
        """All error words of both axes (None if the board does not answer)."""
        words: dict[str, int] = {}
        for a in AXES:
            for path in codec.ERROR_PATHS:
                full = codec.axis_path(a, path)
                reply = self.query(codec.read_request(full))
                if reply is None:
                    return None
                try:
                    words[full] = codec.parse_int_reply(reply)
                except ValueError:
                    self.bad_replies += 1
                    self.last_problem = f'bad reply {reply!r} to r {full}'
                    self._log.debug(f'ODrive: {self.last_problem}')
                    return None
        return words

    def check_errors(self) -> None:
        """Read the error words; on any error go to the safe state; recover once clear."""
        words = self.read_errors()
        if words is None:
            return
        self.error_words = words
        bad = {k: v for k, v in words.items() if v}
        if bad and not self.armed and self.watchdog_only(words):
            # the worker stalled past the watchdog while nothing was commanded: the board
            # only went IDLE; clear it and be ready for the next arm (no restart needed)
            self.watchdog_recoveries += 1
            what = ', '.join(f'{k}=0x{v:X}' for k, v in bad.items())
            self._log.warning(f'ODrive watchdog expired while disarmed ({what}): the driver '
                              'stalled past watchdog_timeout_s; cleared (sc), closed loop '
                              'requested again')
            self._clear_watchdog_error()
            self._closed_loop()
        elif bad and not self.fault:
            self.fault = True
            self.fault_reason = ', '.join(f'{k}=0x{v:X}' for k, v in bad.items())
            self._log.error(f'ODrive error ({self.fault_reason}): zero torque, axes IDLE')
            self.safe_state()
        elif not bad and self.fault:
            self._log.info('ODrive errors cleared: closed loop again')
            self.initialise()

    def safe_state(self) -> None:
        """Zero torque and IDLE on both axes."""
        self._send(''.join(codec.zero_torque_line(a) + codec.write_request(
            codec.axis_path(a, 'requested_state'), codec.AXIS_STATE_IDLE) for a in AXES))

    def _poll_feedback(self) -> None:
        feedback: list[AxisFeedback] = []
        for a in AXES:
            reply = self.query(codec.feedback_request(a))
            if reply is None:
                self._feedback_missed()
                return
            try:
                pos, vel = codec.parse_feedback(reply)
            except ValueError:
                self.bad_replies += 1
                self.last_problem = f'bad reply {reply!r} to f {a}'
                self._log.debug(f'ODrive: {self.last_problem}')
                self._feedback_missed()
                return
            feedback.append(AxisFeedback(pos, vel))
        self.polls += 1
        if self.feedback_lost:
            self._log.info(f'ODrive feedback back after {self.missed_feedback} missed polls: '
                           'commands obeyed again')
            self.feedback_lost = False
            self.feedback_lost_reason = ''
        self.missed_feedback = 0
        self._last_answered = time.monotonic()
        self._emit_state(self._now(), feedback)

    def _feedback_missed(self) -> None:
        """One feedback poll without a valid reply.

        After ``max_missed_feedback`` in a row the board counts as lost (zero torque
        until it answers again).
        """
        self.missed_feedback += 1
        cfg = self.config
        silent_s = time.monotonic() - self._last_answered
        if not self.feedback_lost and (
                self.missed_feedback >= cfg.max_missed_feedback or
                (self.missed_feedback >= 2 and   # one late reply after a stall is no loss
                 silent_s >= cfg.max_missed_feedback * cfg.feedback_period_s)):
            self.feedback_lost = True
            self.feedback_lost_reason = (f'{self.missed_feedback} feedback polls in a row '
                                         f'failed, no valid reply for {silent_s:.2f} s '
                                         f'(last: {self.last_problem})')
            self._log.error(f'ODrive not answering: {self.feedback_lost_reason}; zero torque '
                            'until it answers')
            self._send(''.join(codec.zero_torque_lines()))

    def shutdown(self) -> None:
        """Zero torque and request IDLE (call with the worker stopped)."""
        if self.link.is_open:
            self.safe_state()
