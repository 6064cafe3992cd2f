"""odrive_driver: one ODrive v3.6 board (two hub motors) over the 0.5.x ASCII protocol.

Subscribes ``/wheels/command`` (its two wheels of the four, by name), publishes
``/wheels/state`` and diagnostics. A worker thread (:class:`OdriveDevice`, plain Python)
owns the port: it initialises the board on every (re)connect (watchdog, closed loop),
sends setpoints as soon as they arrive, feeds the watchdog when commands pause, polls
``f <axis>`` at ``feedback_rate_hz`` and reads the error words every
``error_check_period_s``; any error puts both axes in a safe state (zero torque, IDLE).
"""
from __future__ import annotations

import dataclasses
import queue
import threading
import time
from typing import Any, Callable, Optional

from agro_control.interfaces import (COMMAND_QOS, DIAGNOSTICS_TOPIC, SENSOR_QOS,
                                     WHEEL_COMMAND_TOPIC, WHEEL_STATE_TOPIC)
from agro_control.robot_model import WHEEL_NAMES
from agro_msgs.msg import WheelCommand
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState

from agro_drivers import odrive_codec as codec, ros_common
from agro_drivers.serial_link import Logger, SerialLink, StoppableThread
from agro_control.node_main import run_node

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
        self.error_words: dict[str, int] = {}
        self.reply_timeouts = 0
        self.bad_replies = 0
        self.device_messages = 0
        self.polls = 0
        self.sent_setpoints = 0
        self.watchdog_feeds = 0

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
            self._stale_zeroed = False
            if self.fault:
                lines = [codec.torque_command(a, 0.0) for a in AXES]
            self._send(''.join(lines))
            self.sent_setpoints += 1
        elif not self._stale_zeroed and now - self._last_command > self.config.command_timeout_s:
            self._stale_zeroed = True
            self._log.warning(f'no wheel command for {self.config.command_timeout_s:g} s: '
                              'zero torque')
            self._send(''.join(codec.torque_command(a, 0.0) for a in AXES))
        elif now - self._last_feed > FEED_FRACTION * self.config.watchdog_timeout_s:
            self._send(''.join(codec.watchdog_feed(a) for a in AXES))
            self.watchdog_feeds += 1
        if now >= self._next_poll:
            self._next_poll = max(self._next_poll + self.config.feedback_period_s, now)
            self._poll_feedback()
        if now >= self._next_error_check:
            self._next_error_check = now + self.config.error_check_period_s
            self.check_errors()

    def _send(self, text: str, feeds_watchdog: bool = True) -> bool:
        """Write lines; ``feeds_watchdog``: they hold a setpoint or ``u`` (``f``/``r``/``w``
        do not feed the ODrive watchdog)."""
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
        if not self._send(request, feeds_watchdog=False):
            return None
        deadline = time.monotonic() + self.config.reply_timeout_s
        while time.monotonic() < deadline:
            data = self.link.read()
            if not self.link.is_open:
                return None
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
        self.reply_timeouts += 1
        self._log.warning(f'ODrive: no reply to {request.strip()!r} in '
                          f'{self.config.reply_timeout_s:g} s')
        return None

    def initialise(self) -> None:
        """On every (re)connect: clear a watchdog-only error, arm the watchdog, zero
        torque, request closed-loop control."""
        words = self.read_errors()
        if words is not None and any(words.values()):
            axis_keys = {codec.axis_path(a, 'error') for a in AXES}
            only_watchdog = all((v & ~codec.WATCHDOG_TIMER_EXPIRED) == 0 if k in axis_keys
                                else v == 0 for k, v in words.items())
            if only_watchdog:
                self._log.info('ODrive: clearing a watchdog-expired error left from before')
                self._send('sc' + codec.LINE_END, feeds_watchdog=False)
        text = ''
        for a in AXES:
            text += codec.write_request(codec.axis_path(a, 'config.watchdog_timeout'),
                                        float(self.config.watchdog_timeout_s))
            text += codec.watchdog_feed(a)
            text += codec.write_request(codec.axis_path(a, 'config.enable_watchdog'), True)
            text += codec.torque_command(a, 0.0)
            text += codec.write_request(codec.axis_path(a, 'requested_state'),
                                        codec.AXIS_STATE_CLOSED_LOOP_CONTROL)
        self._send(text)
        self.fault = False
        self.fault_reason = ''
        self._next_error_check = time.monotonic() + self.config.error_check_period_s
        self._log.info(f'ODrive on {self.link.port}: watchdog {self.config.watchdog_timeout_s:g}'
                       ' s, closed loop requested')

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
                    self._log.warning(f'ODrive: bad reply {reply!r} to r {full}')
                    return None
        return words

    def check_errors(self) -> None:
        """Read the error words; on any error go to the safe state; recover once clear."""
        words = self.read_errors()
        if words is None:
            return
        self.error_words = words
        bad = {k: v for k, v in words.items() if v}
        if bad and not self.fault:
            self.fault = True
            self.fault_reason = ', '.join(f'{k}=0x{v:X}' for k, v in bad.items())
            self._log.error(f'ODrive error ({self.fault_reason}): zero torque, axes IDLE')
            self.safe_state()
        elif not bad and self.fault:
            self._log.info('ODrive errors cleared: closed loop again')
            self.initialise()

    def safe_state(self) -> None:
        """Zero torque and IDLE on both axes."""
        self._send(''.join(codec.torque_command(a, 0.0) + codec.write_request(
            codec.axis_path(a, 'requested_state'), codec.AXIS_STATE_IDLE) for a in AXES))

    def _poll_feedback(self) -> None:
        feedback: list[AxisFeedback] = []
        for a in AXES:
            reply = self.query(codec.feedback_request(a))
            if reply is None:
                return
            try:
                pos, vel = codec.parse_feedback(reply)
            except ValueError:
                self.bad_replies += 1
                self._log.warning(f'ODrive: bad feedback reply {reply!r}')
                return
            feedback.append(AxisFeedback(pos, vel))
        self.polls += 1
        self._emit_state(self._now(), feedback)

    def shutdown(self) -> None:
        """Zero torque and request IDLE (call with the worker stopped)."""
        if self.link.is_open:
            self.safe_state()


class OdriveDriver(Node):
    """ROS side of one ODrive board."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(kwargs.pop('node_name', 'odrive_driver'), **kwargs)
        d = ros_common.declare
        port = d(self, 'port', '/dev/ttyACM0', 'serial device of the ODrive (USB CDC or UART)')
        baud = d(self, 'baud', 115200, 'baud rate (UART_A default 115200; ignored on USB)',
                 int_range=(9600, 2000000))
        self.wheels = d(self, 'wheels', ['front_right', 'front_left'],
                        'wheel names driven by axis 0 and axis 1', array_of=str)
        self.directions = d(self, 'directions', [1, -1], 'motor sign per axis (+1/-1): '
                            'motor turns = direction * wheel turns (drive-forward)',
                            array_of=int)
        self.torque_limit_nm = d(self, 'torque_limit_nm', 12.0, 'wheel torque clamp [N m]',
                                 float_range=(0.0, 100.0))
        self.velocity_limit_rad_s = d(self, 'velocity_limit_rad_s', 138.0, 'wheel speed '
                                      'clamp [rad/s]', float_range=(0.0, 1000.0))
        watchdog_s = d(self, 'watchdog_timeout_s', 0.2, 'ODrive watchdog: the board stops '
                       'if not fed this long [s]', float_range=(0.01, 10.0))
        feedback_hz = d(self, 'feedback_rate_hz', 100.0, '/wheels/state poll rate [Hz]',
                        float_range=(0.1, 1000.0))
        error_period_s = d(self, 'error_check_period_s', 0.5, 'read the error words this '
                           'often [s]', float_range=(0.01, 60.0))
        reply_timeout_s = d(self, 'reply_timeout_s', 0.05, 'wait for one ASCII reply [s]',
                            float_range=(0.001, 5.0))
        command_timeout_s = d(self, 'command_timeout_s', 0.5, 'no /wheels/command this long: '
                              'zero torque (the watchdog is still fed) [s]',
                              float_range=(0.01, 60.0))
        diag_period_s = d(self, 'diagnostics_period_s', 1.0, 'diagnostics period [s]',
                          float_range=(0.01, 60.0))
        ros_common.check_length('wheels', self.wheels, codec.NUM_AXES)
        ros_common.check_length('directions', self.directions, codec.NUM_AXES)
        for name in self.wheels:
            if name not in WHEEL_NAMES:
                raise ValueError(f'unknown wheel {name!r}; expected one of {WHEEL_NAMES}')
        if len(set(self.wheels)) != codec.NUM_AXES:
            raise ValueError(f'wheels must be two different names, got {self.wheels}')
        if any(s not in (1, -1) for s in self.directions):
            raise ValueError(f'directions must be +1 or -1, got {self.directions}')
        self._index = [WHEEL_NAMES.index(w) for w in self.wheels]
        self._effort_nm = [0.0] * codec.NUM_AXES
        self.clamped = 0
        self.rejected = 0

        self.state_pub = self.create_publisher(JointState, WHEEL_STATE_TOPIC, SENSOR_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, COMMAND_QOS)
        self.create_subscription(WheelCommand, WHEEL_COMMAND_TOPIC, self._on_command,
                                 COMMAND_QOS)
        self._queue: 'queue.Queue[tuple[Any, list[AxisFeedback]]]' = queue.Queue(QUEUE_MAX)
        self._wake = self.create_guard_condition(self._drain)
        self.link = SerialLink(port, baud, self.get_logger(), name=self.get_name())
        config = OdriveConfig(watchdog_s, 1.0 / feedback_hz, error_period_s, reply_timeout_s,
                              command_timeout_s)
        self.device = OdriveDevice(self.link, config, self.get_logger(),
                                   lambda: self.get_clock().now(), self._enqueue)
        self.create_timer(diag_period_s, self._publish_diagnostics)
        self._thread = StoppableThread(f'{self.get_name()}_io', self.device.step,
                                       self.get_logger())
        self._thread.start()

    def _on_command(self, msg: WheelCommand) -> None:
        if msg.mode not in (WheelCommand.MODE_TORQUE, WheelCommand.MODE_VELOCITY):
            self.get_logger().error(f'wheel command mode {msg.mode} unknown: zero torque',
                                    throttle_duration_sec=LOG_THROTTLE_S)
            self.rejected += 1
            self._effort_nm = [0.0] * codec.NUM_AXES
            self.device.submit([codec.torque_command(a, 0.0) for a in AXES])
            return
        velocity = msg.mode == WheelCommand.MODE_VELOCITY
        lines = []
        for axis, idx in enumerate(self._index):
            sp = codec.make_setpoint(axis, velocity, float(msg.setpoint[idx]),
                                     self.directions[axis], self.torque_limit_nm,
                                     self.velocity_limit_rad_s)
            if sp.rejected:
                self.rejected += 1
                self.get_logger().error(
                    f'{WHEEL_NAMES[idx]}: setpoint {msg.setpoint[idx]} rejected: zero torque',
                    throttle_duration_sec=LOG_THROTTLE_S)
            elif sp.clamped:
                self.clamped += 1
                unit = 'rad/s' if velocity else 'N m'
                limit = self.velocity_limit_rad_s if velocity else self.torque_limit_nm
                self.get_logger().warning(
                    f'{WHEEL_NAMES[idx]}: setpoint {msg.setpoint[idx]:.3f} {unit} clamped to '
                    f'+-{limit:g}', throttle_duration_sec=LOG_THROTTLE_S)
            self._effort_nm[axis] = sp.torque_nm
            lines.append(sp.line)
        self.device.submit(lines)

    def _enqueue(self, stamp: Any, feedback: list[AxisFeedback]) -> None:
        try:
            self._queue.put_nowait((stamp, feedback))
        except queue.Full:
            pass
        self._wake.trigger()

    def _drain(self) -> None:
        while True:
            try:
                stamp, feedback = self._queue.get_nowait()
            except queue.Empty:
                return
            msg = JointState()
            msg.header.stamp = stamp.to_msg()
            msg.name = list(self.wheels)
            msg.position = [codec.turns_to_rad(f.position_turns) * s
                            for f, s in zip(feedback, self.directions)]
            msg.velocity = [codec.turns_to_rad(f.velocity_turns_s) * s
                            for f, s in zip(feedback, self.directions)]
            msg.effort = [0.0 if self.device.fault else e for e in self._effort_nm]
            self.state_pub.publish(msg)

    def _publish_diagnostics(self) -> None:
        dev = self.device
        if not self.link.is_open:
            level, message = ros_common.ERROR, f'port {self.link.port} not open'
        elif dev.fault:
            level, message = ros_common.ERROR, f'axis error: {dev.fault_reason}'
        elif dev.reply_timeouts and dev.polls == 0:
            level, message = ros_common.WARN, 'board not answering'
        else:
            level, message = ros_common.OK, 'running'
        values: dict[str, Any] = {
            'port': self.link.port, 'port_open': self.link.is_open,
            'port_losses': self.link.losses, 'wheels': ','.join(self.wheels),
            'fault': dev.fault, 'polls': dev.polls, 'setpoints_sent': dev.sent_setpoints,
            'watchdog_feeds': dev.watchdog_feeds, 'reply_timeouts': dev.reply_timeouts,
            'bad_replies': dev.bad_replies, 'device_messages': dev.device_messages,
            'clamped': self.clamped, 'rejected': self.rejected,
        }
        values.update({k: f'0x{v:X}' for k, v in dev.error_words.items()})
        self.diag_pub.publish(ros_common.diagnostic_array(
            self, [ros_common.status(self, f'odrive@{self.link.port}', level, message,
                                     values)]))

    def destroy_node(self) -> None:
        """Stop the worker, then zero torque and request IDLE."""
        self._thread.stop_event.set()
        self.device.stop_wait()
        self._thread.stop()
        self.device.shutdown()
        self.link.close()
        super().destroy_node()


def main(args: Optional[list[str]] = None) -> None:
    """Entry point of ``odrive_driver`` (run one per board, e.g. as odrive_front)."""
    run_node(OdriveDriver, args)


if __name__ == '__main__':
    main()
