"""The UM7 session on a serial link (no ROS imports).

Baud switch and configuration on every (re)connect, stream parsing, commands with
retries, stamped samples handed to a callback. The um7_driver node is a thin layer over
it.
"""
from __future__ import annotations

import dataclasses
import queue
import threading
import time
from typing import Any, Callable, Optional

from agro_drivers.um7 import codec
from agro_drivers.serial_link import Logger, SerialLink

COMMAND_TRIES = 3                  # like ros-drivers/um7's sendWaitAck (5 tries), fewer
ACCEL_UNITS = ('g', 'm/s2')
RATE_MIN_HZ = 1.0
BITS_PER_BYTE_8N1 = 10             # start + 8 data + stop
LINK_BUDGET_FRACTION = 0.9         # warn above 90 % of the line's byte rate
ALL_PROC_REGISTERS = 12            # batch of all processed data from 97 (um7py decoder)
QUAT_REGISTERS = 3                 # quaternion batch from 109 (DS p52)
EULER_REGISTERS = 5                # Euler batch from 112 (DS p52)
QUEUE_MAX = 1000


def packet_len(registers: int) -> int:
    """Bytes of a packet carrying ``registers`` registers."""
    return codec.HEADER_LEN + codec.REGISTER_LEN * registers + codec.CHECKSUM_LEN


@dataclasses.dataclass(frozen=True)
class Um7Config:
    """Broadcast configuration written on every (re)connect."""

    rate_hz: int
    euler_rate_hz: int
    temperature_rate_hz: int
    zero_gyros_on_start: bool
    command_timeout_s: float
    silence_timeout_s: float
    euler_rate_lsb_per_deg_s: float
    stream_baud: int = 0
    """Baud rate to switch the sensor to on every connect (0: keep the link's baud)."""

    def __post_init__(self) -> None:
        if self.stream_baud and self.stream_baud not in codec.BAUD_CODES:
            raise ValueError(f'stream_baud {self.stream_baud} is not a UM7 baud rate (choose '
                             f'0 or one of {", ".join(str(b) for b in codec.BAUD_CODES)})')

    def bytes_per_s(self) -> float:
        """Stream bandwidth these rates need [bytes/s]."""
        return (self.rate_hz * (packet_len(ALL_PROC_REGISTERS) + packet_len(QUAT_REGISTERS))
                + self.euler_rate_hz * packet_len(EULER_REGISTERS)
                + self.temperature_rate_hz * packet_len(1))


@dataclasses.dataclass
class _Command:
    address: int
    done: threading.Event = dataclasses.field(default_factory=threading.Event)
    ok: bool = False
    message: str = ''


class Um7Device:
    """Worker-thread side of the driver (no ROS): link, parser, configuration, commands.

    ``emit(stamp, data)`` receives every decoded data packet, stamped by ``now()`` when its
    bytes were read.
    """

    def __init__(self, link: SerialLink, config: Um7Config, logger: Logger,
                 now: Callable[[], Any], emit: Callable[[Any, codec.Um7Data], None]) -> None:
        self.link = link
        self.config = config
        self.parser = codec.Um7Parser()
        self._log = logger
        self._now = now
        self._emit = emit
        self._configured_generation = 0
        self._commands: 'queue.Queue[_Command]' = queue.Queue()
        self._pending: Optional[tuple[int, bool]] = None   # (address, wants data)
        self._reply: Optional[codec.Um7Packet] = None
        self._last_data_mono = time.monotonic()
        self._silence_reported = False
        self.firmware: Optional[str] = None
        self.config_ok: Optional[bool] = None
        self.data_packets = 0
        self.command_failures = 0
        self.unexpected_replies = 0

    # --- worker thread ---------------------------------------------------------------------
    def step(self) -> None:
        """One loop turn: (re)configure if needed, read and dispatch, run queued commands."""
        link = self.link
        data = link.read()
        new_connection = link.is_open and link.generation != self._configured_generation
        if new_connection:   # forget the old connection's partial packet before new bytes
            self._configured_generation = link.generation
            self.parser.reset()
        if data:
            self._dispatch(data)
        if new_connection:
            self.configure()
        while True:
            try:
                cmd = self._commands.get_nowait()
            except queue.Empty:
                break
            cmd.ok, cmd.message = self._run_command(cmd.address)
            cmd.done.set()
        if link.is_open:
            silent_s = time.monotonic() - self._last_data_mono
            if silent_s > self.config.silence_timeout_s:
                if not self._silence_reported:
                    self._silence_reported = True
                    self._log.warning(f'UM7 silent for {silent_s:.2f} s on {link.port}; '
                                      'sending the configuration again')
                self._last_data_mono = time.monotonic()
                self.configure()

    def _dispatch(self, data: bytes) -> None:
        stamp = self._now()
        for pkt in self.parser.feed(data):
            decoded = None
            if pkt.data and codec.DREG_HEALTH <= pkt.address < codec.FIRST_COMMAND_ADDRESS:
                decoded = codec.decode_data(pkt, self.config.euler_rate_lsb_per_deg_s)
            if decoded is not None:
                self.data_packets += 1
                self._last_data_mono = time.monotonic()
                if self._silence_reported:
                    self._silence_reported = False
                    self._log.info('UM7 streaming again')
                self._emit(stamp, decoded)
                continue
            if self._pending is not None and self._matches(pkt):
                self._reply = pkt
            else:
                self.unexpected_replies += 1

    def _matches(self, pkt: codec.Um7Packet) -> bool:
        address, wants_data = self._pending
        if pkt.address in (codec.ADDR_BAD_CHECKSUM, codec.ADDR_UNKNOWN_ADDRESS,
                           codec.ADDR_BAD_BATCH_SIZE):
            return True
        return pkt.address == address and (bool(pkt.data) == wants_data or pkt.command_failed)

    def transact(self, request: bytes, address: int, wants_data: bool,
                 tries: int = COMMAND_TRIES) -> Optional[codec.Um7Packet]:
        """Send ``request`` and wait for its reply (retrying); data keeps flowing meanwhile.

        Only call from the worker thread.
        """
        for _ in range(tries):
            self._pending = (address, wants_data)
            self._reply = None
            if not self.link.write(request):
                self._pending = None
                return None
            deadline = time.monotonic() + self.config.command_timeout_s
            while self._reply is None and time.monotonic() < deadline and self.link.is_open:
                data = self.link.read()
                if data:
                    self._dispatch(data)
            reply, self._reply, self._pending = self._reply, None, None
            if reply is not None:
                return reply
        return None

    # --- baud rate ---------------------------------------------------------------------------
    def _answers(self) -> bool:
        """Whether the sensor answers GET_FW_REVISION at the port's current baud."""
        self.link.reset_input()
        self.parser.reset()
        reply = self.transact(codec.command_request(codec.CMD_GET_FW_REVISION),
                              codec.CMD_GET_FW_REVISION, True, tries=2)
        return reply is not None and codec.firmware_revision(reply) is not None

    def settle_baud(self) -> bool:
        """Bring the sensor and the port to ``config.stream_baud``.

        The port opens at the link's baud, the sensor's rate after a power cycle. The sensor
        may already be at the stream baud (switched by an earlier connect, not power-cycled
        since), so that is tried first. Otherwise CREG_COM_SETTINGS is read, its baud field
        rewritten (not committed to flash: a power cycle restores the old rate, and every
        connect switches again) and the port follows. Whether the sensor acknowledges the
        write before or after it changes its rate is not documented (docs/HARDWARE.md), so the
        acknowledgement is not required; an answer at the new rate is. If none comes, the
        port goes back and the session carries on at the link's baud. False only when the
        sensor answers at neither rate.
        """
        target, start, link = self.config.stream_baud, self.link.baud, self.link
        if not target or target == start:
            return True
        if link.set_baud(target) and self._answers():
            self._log.info(f'UM7 already at {target} baud')
            return True
        if not link.is_open or not link.set_baud(start) or not self._answers():
            self._log.error(f'UM7: no answer at {target} or {start} baud on {link.port}')
            return False
        reply = self.transact(codec.read_request(codec.CREG_COM_SETTINGS),
                              codec.CREG_COM_SETTINGS, True)
        current = codec.register_value(reply) if reply is not None else None
        if current is None:   # keep the documented layout: baud field only, GPS off
            current = codec.BAUD_CODES.get(start, 0) << codec.BAUD_RATE_SHIFT
        self.transact(codec.write_request(
            codec.CREG_COM_SETTINGS, codec.com_settings_with_baud(current, target)),
            codec.CREG_COM_SETTINGS, False, tries=1)
        if link.set_baud(target) and self._answers():
            self._log.info(f'UM7 switched from {start} to {target} baud')
            return True
        link.set_baud(start)
        self._log.error(f'UM7 did not answer at {target} baud after the switch; staying at '
                        f'{start} baud (expect dropped packets if the rates need more)')
        return self._answers()

    def configure(self) -> bool:
        """Settle the baud, write the broadcast rates, zero the gyros, read the firmware revision.

        Zeroing the gyros is optional.
        """
        c = self.config
        ok = True
        if not self.settle_baud():
            self.config_ok = False
            self._last_data_mono = time.monotonic()
            return False
        writes = (
            (codec.CREG_COM_RATES1, 0, 'raw rates off (COM_RATES1)'),
            (codec.CREG_COM_RATES2, codec.rates2_value(c.temperature_rate_hz, 0),
             'temperature rate (COM_RATES2)'),
            (codec.CREG_COM_RATES3, codec.rates3_value(0, 0, 0),
             'single processed rates off (COM_RATES3)'),
            (codec.CREG_COM_RATES4, codec.rates4_value(c.rate_hz),
             'processed gyro/accel rate (COM_RATES4 ALL_PROC)'),
            (codec.CREG_COM_RATES5, codec.rates5_value(c.rate_hz, c.euler_rate_hz),
             'quaternion/Euler rates (COM_RATES5)'),
            (codec.CREG_COM_RATES6, codec.rates6_value(codec.HEALTH_RATE_CODE_1HZ),
             'health rate (COM_RATES6)'),
        )
        for address, value, what in writes:
            reply = self.transact(codec.write_request(address, value), address, False)
            if reply is None:
                self._log.error(f'UM7: no answer to writing {what} (register {address}); '
                                'configuration abandoned until the next try')
                self.config_ok = False
                self._last_data_mono = time.monotonic()
                return False
            if reply.command_failed or reply.address != address:
                self._log.error(f'UM7: writing {what} (register {address}) failed '
                                f'(reply address {reply.address}, CF={reply.command_failed})')
                ok = False
        if c.zero_gyros_on_start:
            done, message = self._run_command(codec.CMD_ZERO_GYROS)
            ok = ok and done
            if not done:
                self._log.error(f'UM7: zero gyros at start failed: {message}')
        reply = self.transact(codec.command_request(codec.CMD_GET_FW_REVISION),
                              codec.CMD_GET_FW_REVISION, True)
        revision = codec.firmware_revision(reply) if reply is not None else None
        if revision is None:
            ok = False
            self._log.error('UM7: no firmware revision answer (is this a UM7?)')
        elif not revision.startswith(codec.FW_REVISION_PREFIX):
            self._log.warning(f'UM7: unexpected firmware revision {revision!r} '
                              f'(expected {codec.FW_REVISION_PREFIX}xx)')
        else:
            self._log.info(f'UM7 firmware {revision}, streaming at {c.rate_hz} Hz')
        self.firmware = revision
        self.config_ok = ok
        self._last_data_mono = time.monotonic()
        return ok

    def _run_command(self, address: int) -> tuple[bool, str]:
        if not self.link.is_open:
            return False, f'port {self.link.port} is not open'
        reply = self.transact(codec.command_request(address), address, False)
        if reply is None:
            self.command_failures += 1
            return False, f'no answer to command 0x{address:02X}'
        if reply.command_failed or reply.address != address:
            self.command_failures += 1
            return False, (f'command 0x{address:02X} failed (reply address {reply.address}, '
                           f'CF={reply.command_failed})')
        return True, f'command 0x{address:02X} complete'

    # --- any thread ------------------------------------------------------------------------
    def request_command(self, address: int, timeout_s: float) -> tuple[bool, str]:
        """Queue a command for the worker and wait for its answer (at most ``timeout_s``)."""
        cmd = _Command(address)
        self._commands.put(cmd)
        if not cmd.done.wait(timeout_s):
            return False, f'command 0x{address:02X}: worker did not answer in {timeout_s} s'
        return cmd.ok, cmd.message
