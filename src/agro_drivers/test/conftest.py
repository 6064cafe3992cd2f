"""Shared fixtures: emulated serial devices on pty pairs and an in-process ROS harness.

Each emulated device plays the device's side of the protocol on the pty master in a
thread; the driver opens a stable symlink to the pty slave, so a test can "unplug" the
device (close the pty) and "replug" it (a new pty behind the same symlink).
"""
from __future__ import annotations

import os
import select
import struct
import termios
import threading
import time
import tty
from pathlib import Path
from typing import Any, Callable, Optional

from agro_common import spinning
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

Handler = Callable[['PtyDevice', bytes], None]

_BAUD_OF_SPEED = {getattr(termios, f'B{b}'): b for b in (
    9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600) if hasattr(termios, f'B{b}')}


class PtyDevice:
    """A pty pair behind the symlink ``path``.

    ``handler(dev, data)`` gets bytes the driver wrote, ``tick(dev)`` runs every
    ``tick_period_s`` (for streaming devices).
    """

    def __init__(self, path: Path, handler: Optional[Handler] = None,
                 tick: Optional[Callable[['PtyDevice'], None]] = None,
                 tick_period_s: float = 0.01) -> None:
        self.path = path
        self.handler = handler
        self.tick = tick
        self.tick_period_s = tick_period_s
        self.received = bytearray()
        self._lock = threading.Lock()
        self._master: Optional[int] = None
        self._slave: Optional[int] = None
        self._plug()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f'pty:{path.name}', daemon=True)
        self._thread.start()

    def _plug(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)
        tty.setraw(master)
        os.set_blocking(master, False)
        tmp = self.path.with_name(self.path.name + '.new')
        if tmp.is_symlink() or tmp.exists():
            tmp.unlink()
        os.symlink(os.ttyname(slave), tmp)
        os.replace(tmp, self.path)
        with self._lock:
            self._master, self._slave = master, slave

    @property
    def plugged(self) -> bool:
        """True while the pty exists."""
        return self._master is not None

    def unplug(self) -> None:
        """Make the device disappear.

        The pty closes, the driver's fd errors (EIO), and the symlink goes too (as
        /dev/serial/by-id does), so the driver cannot reopen a pty number the kernel
        hands to someone else meanwhile.
        """
        with self._lock:
            master, slave = self._master, self._slave
            self._master = self._slave = None
            if self.path.is_symlink():
                self.path.unlink()
        for fd in (master, slave):
            if fd is not None:
                os.close(fd)

    def replug(self) -> None:
        """Bring the device back: a new pty behind the same symlink."""
        self._plug()

    def line_baud(self) -> Optional[int]:
        """Return the baud rate the driver set on its end.

        A pty pair shares one termios, so the device side sees it, though a pty carries
        bytes at any rate.
        """
        with self._lock:
            master = self._master
            if master is None:
                return None
            speed = termios.tcgetattr(master)[5]
        return _BAUD_OF_SPEED.get(speed)

    def write(self, data: bytes) -> int:
        """Send bytes to the driver (dropped when unplugged or the pty is full)."""
        with self._lock:
            if self._master is None:
                return 0
            try:
                return os.write(self._master, data)
            except (BlockingIOError, OSError):
                return 0

    def _run(self) -> None:
        next_tick = time.monotonic()
        while not self._stop.is_set():
            master = self._master
            timeout = max(0.0, next_tick - time.monotonic()) if self.tick else 0.01
            if master is None:
                time.sleep(min(timeout, 0.01) or 0.001)
            else:
                try:
                    ready, _, _ = select.select([master], [], [], min(timeout, 0.01))
                except (OSError, ValueError):
                    ready = []
                if ready:
                    try:
                        with self._lock:
                            data = os.read(master, 4096) if self._master == master else b''
                    except (BlockingIOError, OSError):
                        data = b''
                    if data:
                        self.received += data
                        if self.handler is not None:
                            self.handler(self, data)
            if self.tick is not None and time.monotonic() >= next_tick:
                next_tick += self.tick_period_s
                if next_tick < time.monotonic():
                    next_tick = time.monotonic() + self.tick_period_s
                if self._master is not None:
                    self.tick(self)

    def close(self) -> None:
        """Stop the thread and close the pty."""
        self._stop.set()
        self._thread.join(2.0)
        self.unplug()


@pytest.fixture
def pty_factory(tmp_path: Path):
    """Make PtyDevice objects that are closed after the test."""
    made: list[PtyDevice] = []

    def make(name: str, **kwargs: Any) -> PtyDevice:
        dev = PtyDevice(tmp_path / name, **kwargs)
        made.append(dev)
        return dev

    yield make
    for dev in made:
        dev.close()


class RosHarness:
    """One private context, one executor, a probe node; spin until a condition holds."""

    def __init__(self) -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.probe = rclpy.create_node('probe', context=self.context)
        self.executor.add_node(self.probe)
        self.nodes: list[Node] = []

    def add(self, node: Node) -> Node:
        """Spin ``node`` in the harness and destroy it at the end."""
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def remove(self, node: Node) -> None:
        """Destroy ``node`` now (e.g. to test its shutdown)."""
        self.executor.remove_node(node)
        self.nodes.remove(node)
        node.destroy_node()

    def spin_until(self, cond: Callable[[], bool], timeout_s: float = 15.0) -> bool:
        """Spin until ``cond()`` is true or the deadline passes; returns ``cond()``."""
        return spinning.spin_until(self.executor, cond, timeout_s, period_s=0.02)

    def spin_for(self, seconds: float) -> None:
        """Spin for a while."""
        spinning.spin_for(self.executor, seconds, period_s=0.02)

    def collect(self, msg_type: Any, topic: str, qos: Any) -> list[Any]:
        """Return a list that fills with every message the probe receives on ``topic``."""
        got: list[Any] = []
        self.probe.create_subscription(msg_type, topic, got.append, qos)
        return got

    def shutdown(self) -> None:
        """Destroy every node and shut the context down."""
        for node in list(self.nodes):
            self.executor.remove_node(node)
            node.destroy_node()
        self.nodes.clear()
        self.probe.destroy_node()
        self.executor.shutdown()
        rclpy.shutdown(context=self.context)


@pytest.fixture
def ros(pty_factory):
    """Return an in-process ROS graph (see RosHarness); torn down before the emulated devices."""
    harness = RosHarness()
    yield harness
    harness.shutdown()


@pytest.fixture
def refused(ros):
    """Check ``refused(node_class, overrides, match, node_name, robot=False)``.

    Building the node with these parameter overrides raises a ParamError matching
    ``match``, one line led by the node's name.
    """
    from agro_bringup.param_files import robot_overrides
    from agro_common.param_spec import ParamError
    from rclpy.parameter import Parameter

    def check(node_class: Any, overrides: dict[str, Any], match: str, node_name: str,
              robot: bool = False) -> None:
        # robot: the node reads robot.* and is launched with the robot file
        with pytest.raises(ParamError, match=match) as err:
            node_class(context=ros.context, parameter_overrides=(
                robot_overrides() if robot else []) + [
                Parameter(k, value=v) for k, v in overrides.items()])
        assert '\n' not in str(err.value) and str(err.value).startswith(f'{node_name}: ')
    return check


# --- independent UM7 device side (does not use agro_drivers.um7.codec) -----------------------
def um7_packet(address: int, data: bytes = b'', batch: Optional[bool] = None,
               cf: bool = False) -> bytes:
    """Build a UM7 packet from the datasheet layout (DS p31-34), for emulators."""
    n = len(data) // 4
    if batch is None:
        batch = n > 1
    pt = (0x80 if n else 0) | ((0x40 | (n << 2)) if batch else 0) | (0x01 if cf else 0)
    body = b'snp' + bytes((pt, address)) + data
    return body + struct.pack('>H', sum(body) & 0xFFFF)


class Um7Emulator:
    """A UM7.

    Answers writes (COMMAND_COMPLETE), commands, GET_FW_REVISION, and streams
    processed data, quaternion and Euler packets once their rates are written.
    """

    QUAT_LSB = 29789.09091
    EULER_LSB = 91.02222
    RATE_LSB = 16.0

    def __init__(self) -> None:
        self.baud = 115200          # the sensor's own rate; the driver must match it
        self.ack_baud_switch_first = True   # reply to a COM_SETTINGS write at the old rate
        self.switches_baud = True           # False: acknowledges the write, keeps its rate
        self.com_settings = 5 << 28 | 1 << 8   # 115200, GPS broadcast bit set (kept by a switch)
        self.writes: dict[int, int] = {}
        self.write_log: list[tuple[int, int]] = []
        self.commands: list[int] = []
        self.answer = True
        self.stream = True
        self.firmware = b'U71C'
        self.gyro_deg_s = (0.0, 0.0, 0.0)
        self.accel = (0.0, 0.0, -1.0)          # g, sensor z down: specific force -1 g on z
        self.quat = (1.0, 0.0, 0.0, 0.0)
        self.euler_deg = (0.0, 0.0, 0.0)
        self.euler_rate_deg_s = (0.0, 0.0, 0.0)
        self.temperature_c = 31.5
        self.ticks = 0
        self._buf = bytearray()

    BAUD_CODES = (9600, 14400, 19200, 38400, 57600, 115200, 128000, 153600, 230400, 256000,
                  460800, 921600)

    def matched(self, dev: PtyDevice) -> bool:
        """Whether the driver's line rate is the sensor's (else both sides see garbage)."""
        return dev.line_baud() == self.baud

    def on_bytes(self, dev: PtyDevice, data: bytes) -> None:
        if not self.matched(dev):
            self._buf.clear()        # framing errors: nothing the sensor can read
            return
        self._buf += data
        while True:
            i = self._buf.find(b'snp')
            if i < 0 or len(self._buf) - i < 7:
                return
            pt = self._buf[i + 3]
            n = 0
            if pt & 0x80:
                n = ((pt >> 2) & 0x0F) if pt & 0x40 else 1
            end = i + 7 + 4 * n
            if len(self._buf) < end:
                return
            pkt = bytes(self._buf[i:end])
            del self._buf[:end]
            if sum(pkt[:-2]) & 0xFFFF != struct.unpack('>H', pkt[-2:])[0]:
                if self.answer:
                    dev.write(um7_packet(253))
                continue
            address = pkt[4]
            if n:
                value = struct.unpack('>I', pkt[5:9])[0]
                self.writes[address] = value
                self.write_log.append((address, value))
                if address == 0:
                    self.com_settings = value
                    if self.answer and self.ack_baud_switch_first:
                        dev.write(um7_packet(address))
                    if self.switches_baud:
                        self.baud = self.BAUD_CODES[value >> 28]
                    if self.answer and not self.ack_baud_switch_first:
                        dev.write(b'\x00\xfe' * 4)       # the ack, sent at the new rate
                elif self.answer:
                    dev.write(um7_packet(address))
            elif not pt & 0x80 and address < 0xAA:       # a register read
                self.commands.append(address)
                if self.answer and address == 0:
                    dev.write(um7_packet(0, struct.pack('>I', self.com_settings)))
            else:
                self.commands.append(address)
                if not self.answer:
                    continue
                if address == 0xAA:
                    dev.write(um7_packet(0xAA, self.firmware))
                elif address >= 0xAA:
                    dev.write(um7_packet(address))

    def packets(self) -> bytes:
        """One streaming period's packets, as the configured rates ask."""
        out = b''
        rates4 = self.writes.get(4, 0) & 0xFF
        rates5 = self.writes.get(5, 0)
        if rates4:
            f = struct.pack('>3ff3ff3ff', *self.gyro_deg_s, 1.0, *self.accel, 1.0,
                            0.0, 0.0, 0.0, 1.0)
            out += um7_packet(97, f)
        if (rates5 >> 24) & 0xFF:
            q = [int(round(c * self.QUAT_LSB)) for c in self.quat]
            out += um7_packet(109, struct.pack('>4hf', *q, 1.0))
        if (rates5 >> 16) & 0xFF:
            e = [int(round(a * self.EULER_LSB)) for a in self.euler_deg]
            r = [int(round(a * self.RATE_LSB)) for a in self.euler_rate_deg_s]
            out += um7_packet(112, struct.pack('>3hh3hhf', e[0], e[1], e[2], 0,
                                               r[0], r[1], r[2], 0, 1.0))
        if (self.writes.get(2, 0) >> 24) & 0xFF and self.ticks % 10 == 0:
            out += um7_packet(95, struct.pack('>f', self.temperature_c))
        return out

    def on_tick(self, dev: PtyDevice) -> None:
        self.ticks += 1
        if self.stream:
            data = self.packets()
            if data and not self.matched(dev):
                data = bytes(len(data) // 2)        # what a wrong rate makes of it
            if data:
                dev.write(data)


@pytest.fixture
def um7_device(pty_factory):
    """(emulator, PtyDevice) of a streaming UM7."""
    emu = Um7Emulator()
    dev = pty_factory('ttyUM7', handler=emu.on_bytes, tick=emu.on_tick, tick_period_s=0.01)
    return emu, dev


# --- ODrive 0.5.x ASCII device side ------------------------------------------------------------
class OdriveEmulator:
    """An ODrive answering ``f``/``r``, recording every line; ``w`` answers only on error.

    With ``watchdog=True`` it also keeps each axis's watchdog as firmware 0.5.6 does
    (``Axis::watchdog_check``): once ``axisN.config.enable_watchdog`` is written true, an
    axis not fed (``u``, or a ``c``/``v``/``p`` setpoint) for
    ``axisN.config.watchdog_timeout`` seconds latches axis error 0x800
    (ERROR_WATCHDOG_TIMER_EXPIRED) and goes IDLE; the error stays until ``sc``, and the axis
    stays IDLE until closed loop is requested again with no error latched. The timer is
    judged at every line that arrives (all the driver can observe), in every axis state,
    and the arrival time of every feed is kept (``feed_times``). ``reply_delay_s`` delays
    the answers to reads of the paths it names (a slow board), without holding up the
    reading of the lines that follow.
    """

    ERROR_PATHS = ('error', 'motor.error', 'encoder.error', 'controller.error')
    IDLE, CLOSED_LOOP = 1, 8
    WATCHDOG_TIMER_EXPIRED = 0x800   # firmware axis.hpp, Axis::ERROR_WATCHDOG_TIMER_EXPIRED

    def __init__(self, watchdog: bool = False) -> None:
        self.watchdog = watchdog
        self.state = [self.IDLE, self.IDLE]            # axisN.current_state
        self.feed_times: list[list[float]] = [[], []]  # monotonic arrival of each feed
        self.expiries: list[tuple[int, float]] = []    # (axis, time) of each latch
        self.reply_delay_s: dict[str, float] = {}      # read path -> answer delay [s]
        self.raw = bytearray()
        self.lines: list[str] = []
        self.props: dict[str, str] = {}
        self.errors = {f'axis{a}.{p}': 0 for a in (0, 1) for p in self.ERROR_PATHS}
        self.pos_turns = [0.0, 0.0]
        self.vel_turns_s = [0.0, 0.0]
        self.answer = True
        self.garble = False                      # answer every query with noise
        self._buf = b''
        self._lock = threading.Lock()

    def on_bytes(self, dev: PtyDevice, data: bytes) -> None:
        self.raw += data
        self._buf += data
        while b'\n' in self._buf:
            line, self._buf = self._buf.split(b'\n', 1)
            text = line.decode('ascii', errors='replace')
            with self._lock:
                self.lines.append(text)
            if self.watchdog:
                self._firmware_watchdog(text, time.monotonic())
            reply = self.handle(text)
            if reply is not None and self.garble:
                reply = '\x00\xff#garbage 1.0 nan'
            if reply is not None and self.answer:
                parts = text.split()
                delay = self.reply_delay_s.get(parts[1], 0.0) \
                    if len(parts) > 1 and parts[0] == 'r' else 0.0
                data = reply.encode('latin-1') + b'\r\n'
                if delay > 0:
                    threading.Timer(delay, dev.write, (data,)).start()
                else:
                    dev.write(data)

    def _firmware_watchdog(self, text: str, now: float) -> None:
        """Judge each axis's watchdog as ``text`` arrives at ``now``; record its feeds."""
        for a in (0, 1):
            if self.props.get(f'axis{a}.config.enable_watchdog') not in ('1', 'True', 'true'):
                continue
            timeout = float(self.props.get(f'axis{a}.config.watchdog_timeout', '0') or 0)
            fed = self.feed_times[a][-1] if self.feed_times[a] else None
            if fed is not None and now - fed > timeout:
                if not self.errors[f'axis{a}.error'] & self.WATCHDOG_TIMER_EXPIRED:
                    self.expiries.append((a, now))
                self.errors[f'axis{a}.error'] |= self.WATCHDOG_TIMER_EXPIRED
                self.state[a] = self.IDLE
        parts = text.split()
        if len(parts) >= 2 and parts[0] in ('u', 'c', 'v', 'p') and parts[1] in ('0', '1'):
            self.feed_times[int(parts[1])].append(now)

    def handle(self, text: str) -> Optional[str]:
        parts = text.split()
        if not parts:
            return 'unknown command'
        cmd = parts[0]
        if cmd == 'f':
            a = int(parts[1])
            return f'{self.pos_turns[a]:f} {self.vel_turns_s[a]:f}'
        if cmd == 'r':
            if parts[1] in self.errors:
                return str(self.errors[parts[1]])[:9]
            if parts[1] in ('axis0.current_state', 'axis1.current_state'):
                return str(self.state[int(parts[1][4])])
            return self.props.get(parts[1], 'invalid property')
        if cmd == 'w':
            self.props[parts[1]] = parts[2]
            if parts[1] in ('axis0.requested_state', 'axis1.requested_state'):
                a = int(parts[1][4])
                latched = any(v for k, v in self.errors.items() if k.startswith(f'axis{a}.'))
                # an axis with an error latched does not leave IDLE
                self.state[a] = self.IDLE if latched or int(parts[2]) != self.CLOSED_LOOP \
                    else self.CLOSED_LOOP
            return None
        if cmd == 'sc':
            for k in self.errors:
                self.errors[k] = 0
            return None
        if cmd in ('c', 'v', 'u'):
            return None
        return 'unknown command'

    def sent(self, prefix: str) -> list[str]:
        """Return the recorded lines starting with ``prefix``."""
        with self._lock:
            return [ln for ln in self.lines if ln.startswith(prefix)]


@pytest.fixture
def odrive_factory(pty_factory):
    """Make (emulator, PtyDevice) ODrive boards (``watchdog=True``: the firmware's)."""
    def make(name: str = 'ttyODrive', watchdog: bool = False):
        emu = OdriveEmulator(watchdog=watchdog)
        dev = pty_factory(name, handler=emu.on_bytes)
        return emu, dev
    return make


# --- SBUS source (independent of agro_drivers.sbus.codec) ----------------------------------
def sbus_frame(channels, flags: int = 0) -> bytes:
    """25 bytes: 0x0F, 16 x 11 bits LSB first, flags, 0x00 (bolderflight/sbus)."""
    bits = 0
    for k, v in enumerate(channels):
        bits |= (int(v) & 0x7FF) << (11 * k)
    return b'\x0f' + bits.to_bytes(22, 'little') + bytes((flags, 0))


class SbusSource:
    """A receiver sending a frame every tick with the current channels and flags."""

    CENTER = 992

    def __init__(self) -> None:
        self.channels = [self.CENTER] * 16
        self.flags = 0
        self.send = True
        self.sent = 0

    def on_tick(self, dev: PtyDevice) -> None:
        if self.send:
            dev.write(sbus_frame(self.channels, self.flags))
            self.sent += 1


@pytest.fixture
def sbus_device(pty_factory):
    """(source, PtyDevice) of an SBUS receiver at 100 frames/s."""
    src = SbusSource()
    dev = pty_factory('ttySBUS', tick=src.on_tick, tick_period_s=0.01)
    return src, dev


# --- the graph an actuator driver obeys (odrive_driver, servo_driver) ------------------------
class ActuatorGraph:
    """A ``mode_manager`` node and an ``attitude_controller`` node in the harness.

    The mode manager republishes ``/mode`` at 20 Hz (as the real one does); the
    controller is the one writer of the actuator topics.

    ``armed``, ``state``, ``session`` and ``publishing`` change what ``/mode`` says;
    :meth:`node` makes any other node (a stray publisher).
    """

    def __init__(self, ros: RosHarness) -> None:
        from agro_common.interfaces import (COMMAND_QOS, LATCHED_QOS, MODE_TOPIC,
                                            STEERING_COMMAND_TOPIC, WHEEL_COMMAND_TOPIC)
        from agro_msgs.msg import Mode, SteeringCommand, WheelCommand
        self._ros = ros
        self._Mode = Mode
        self.armed = False
        self.state = Mode.GROUND
        self.session = 4242
        self.publishing = True
        self.mode_node = self.node('mode_manager')
        self.owner = self.node('attitude_controller')
        self._mode_pub = self.mode_node.create_publisher(Mode, MODE_TOPIC, LATCHED_QOS)
        self.wheels_pub = self.owner.create_publisher(WheelCommand, WHEEL_COMMAND_TOPIC,
                                                      COMMAND_QOS)
        self.steering_pub = self.owner.create_publisher(SteeringCommand,
                                                        STEERING_COMMAND_TOPIC, COMMAND_QOS)
        self.mode_node.create_timer(0.05, self.publish_mode)
        self.publish_mode()

    def node(self, name: str) -> Node:
        """Return a node of that name in the harness (destroyed at the end)."""
        return self._ros.add(rclpy.create_node(name, context=self._ros.context))

    def publish_mode(self) -> None:
        """One ``/mode`` now (the timer does this every 50 ms while ``publishing``)."""
        if not self.publishing:
            return
        msg = self._Mode()
        msg.header.stamp = self.mode_node.get_clock().now().to_msg()
        msg.state, msg.armed, msg.session = self.state, self.armed, self.session
        msg.reason = 'test'
        self._mode_pub.publish(msg)


@pytest.fixture
def actuator_graph(ros):
    """Return an :class:`ActuatorGraph` in the ``ros`` harness, disarmed at first."""
    return ActuatorGraph(ros)
