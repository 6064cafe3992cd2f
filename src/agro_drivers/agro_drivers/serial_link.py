"""A reconnecting pyserial link shared by every AGRO driver (no ROS imports).

The link opens the port with exponential backoff, reports a lost port once (not once per
retry), and reopens it when the path comes back, so a pulled cable never needs a node
restart. Reads and writes never raise: a failure closes the port and schedules a reopen.
Callers see :attr:`SerialLink.generation` change after every successful (re)open and
re-send their device configuration then.

Not thread-safe: use one link from one thread.
"""
from __future__ import annotations

import os
import select
import threading
import time
from typing import Any, Callable, Optional, Protocol

import serial


class Logger(Protocol):
    """What the link needs from a logger (rclpy's and Python's loggers both fit)."""

    def debug(self, msg: str) -> Any: ...

    def info(self, msg: str) -> Any: ...

    def warning(self, msg: str) -> Any: ...

    def error(self, msg: str) -> Any: ...


SerialFactory = Callable[..., Any]

DEFAULT_READ_TIMEOUT_S = 0.01
DEFAULT_WRITE_TIMEOUT_S = 0.5
"""A port that takes no byte for this long counts as a lost link [s]. The deadline runs from
the last byte the port took (see :meth:`SerialLink.write`), not from the call: pyserial 3.5
checks its own write timeout after each ``os.write``, even when every byte went out, so a
process that lost the CPU past it (0.5-2.4 s stalls were seen on this machine's ptys) read
as a lost port. A board that stops taking bytes blocks writes for good; the ODrive's own
watchdog (0.2 s) stops its motors meanwhile."""
DEFAULT_BACKOFF_INITIAL_S = 0.05
DEFAULT_BACKOFF_MAX_S = 2.0
BACKOFF_FACTOR = 2.0
DEFAULT_READ_SIZE = 4096


class SerialLink:
    """One serial port that survives being unplugged.

    :param port: device path (a stable symlink such as /dev/serial/by-id/... is best).
    :param baud: requested baud rate.
    :param settings: extra pyserial settings (``parity``, ``stopbits``, ``bytesize``).
    :param name: what the link serves (kept for the caller; log lines leave it out, since a
        node's logger already prints the node name).
    :param fallback: settings to retry with when the tty rejects ``baud``/``settings``
        (e.g. 100000 baud 8E2 on a tty without BOTHER support); a warning says so once.
    """

    def __init__(self, port: str, baud: int, logger: Logger, *,
                 name: str = 'serial',
                 settings: Optional[dict[str, Any]] = None,
                 fallback: Optional[dict[str, Any]] = None,
                 read_timeout_s: float = DEFAULT_READ_TIMEOUT_S,
                 write_timeout_s: float = DEFAULT_WRITE_TIMEOUT_S,
                 backoff_initial_s: float = DEFAULT_BACKOFF_INITIAL_S,
                 backoff_max_s: float = DEFAULT_BACKOFF_MAX_S,
                 serial_factory: SerialFactory = serial.Serial,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.port = port
        self.baud = int(baud)
        self.name = name
        self._log = logger
        self._settings = dict(settings or {})
        self._fallback = dict(fallback) if fallback else None
        self._read_timeout_s = read_timeout_s
        self._write_timeout_s = write_timeout_s
        self._backoff_initial_s = backoff_initial_s
        self._backoff_max_s = backoff_max_s
        self._factory = serial_factory
        self._clock = clock
        self._ser: Any = None
        self._backoff_s = backoff_initial_s
        self._next_attempt = 0.0
        self._outage_reported = False
        self._ever_opened = False
        self._fallback_warned = False
        self.generation = 0
        """Incremented on every successful open; a change means "configure the device"."""
        self.losses = 0
        """Times an open port failed (unplugged, I/O error)."""
        self.open_failures = 0
        self.bytes_read = 0
        self.bytes_written = 0

    # --- state ---------------------------------------------------------------------------
    @property
    def is_open(self) -> bool:
        """True while the port is open."""
        return self._ser is not None

    def _open_with(self, baud: int, settings: dict[str, Any]) -> Any:
        return self._factory(self.port, baud, timeout=self._read_timeout_s,
                             write_timeout=self._write_timeout_s, **settings)

    def poll_open(self) -> bool:
        """Try to open the port if it is closed and the backoff allows.

        True if it opened on this call.
        """
        if self._ser is not None:
            return False
        now = self._clock()
        if now < self._next_attempt:
            return False
        try:
            try:
                ser = self._open_with(self.baud, self._settings)
            except (serial.SerialException, ValueError, OSError) as exc:
                if self._fallback is None or not _is_settings_error(exc):
                    raise
                fb = dict(self._settings)
                fb.update(self._fallback)
                fb_baud = int(fb.pop('baudrate', self.baud))
                ser = self._open_with(fb_baud, fb)
                if not self._fallback_warned:
                    self._fallback_warned = True
                    self._log.warning(
                        f'{self.port} rejected {self.baud} baud {self._settings} '
                        f'({exc}); opened with {fb_baud} baud {fb} instead. Harmless on a pty or '
                        'a USB adapter that ignores the rate, wrong on a real UART.')
        except (serial.SerialException, ValueError, OSError) as exc:
            self.open_failures += 1
            if not self._outage_reported:
                self._outage_reported = True
                self._log.error(f'cannot open {self.port} ({exc}); retrying with '
                                f'backoff up to {self._backoff_max_s:g} s')
            else:
                self._log.debug(f'{self.port} still unavailable ({exc})')
            self._next_attempt = now + self._backoff_s
            self._backoff_s = min(self._backoff_max_s, self._backoff_s * BACKOFF_FACTOR)
            return False
        self._ser = ser
        self.generation += 1
        self._backoff_s = self._backoff_initial_s
        if self._outage_reported or self._ever_opened:
            self._log.info(f'{self.port} is back (open #{self.generation})')
        else:
            self._log.info(f'opened {self.port} at {self.baud} baud')
        self._outage_reported = False
        self._ever_opened = True
        return True

    def _lost(self, exc: BaseException) -> None:
        self.close()
        self.losses += 1
        if not self._outage_reported:
            self._outage_reported = True
            self._log.error(f'lost {self.port} ({exc}); retrying with backoff up to '
                            f'{self._backoff_max_s:g} s')
        self._backoff_s = self._backoff_initial_s
        self._next_attempt = self._clock() + self._backoff_s

    # --- I/O -----------------------------------------------------------------------------
    def read(self, max_bytes: int = DEFAULT_READ_SIZE) -> bytes:
        """Whatever arrived (waits at most the read timeout); b'' when closed or lost."""
        if self._ser is None and not self.poll_open():
            time.sleep(self._read_timeout_s)
            return b''
        try:
            ser = self._ser
            waiting = ser.in_waiting
            data = ser.read(max(1, min(max_bytes, waiting)) if waiting else 1)
            if data and ser.in_waiting:
                data += ser.read(min(max_bytes - len(data), ser.in_waiting))
        except (serial.SerialException, OSError, TypeError, AttributeError) as exc:
            # pyserial raises SerialException ("device reports readiness to read but
            # returned no data") or OSError (EIO) when the device vanished
            self._lost(exc)
            return b''
        self.bytes_read += len(data)
        return data

    def write(self, data: bytes) -> bool:
        """Send ``data``; False (and a scheduled reopen) if the port is closed or failed."""
        if self._ser is None and not self.poll_open():
            return False
        try:
            self._write_all(data)
        except (serial.SerialException, OSError, TypeError, AttributeError) as exc:
            self._lost(exc)
            return False
        self.bytes_written += len(data)
        return True

    def _write_all(self, data: bytes) -> None:
        """Write every byte of ``data`` to the open port.

        Raises ``serial.SerialTimeoutException`` when the port takes no byte for the write
        timeout, counted from the last byte it took: a process stalled after a complete
        write is not a stuck port. A port object without a file descriptor (a stand-in)
        gets pyserial's own ``write``.
        """
        fileno = getattr(self._ser, 'fileno', None)
        if fileno is None:
            self._ser.write(data)
            return
        fd = fileno()
        view = memoryview(data)
        last = self._clock()
        while view:
            try:
                n = os.write(fd, view)
            except BlockingIOError:
                n = 0
            if n:
                view = view[n:]
                last = self._clock()
                continue
            left = self._write_timeout_s - (self._clock() - last)
            if left <= 0.0:
                raise serial.SerialTimeoutException('Write timeout')
            select.select([], [fd], [], left)

    @property
    def line_baud(self) -> Optional[int]:
        """The open port's current baud rate (None while closed)."""
        if self._ser is None:
            return None
        try:
            return int(self._ser.baudrate)
        except (serial.SerialException, OSError, TypeError, AttributeError, ValueError):
            return None

    def set_baud(self, baud: int) -> bool:
        """Change the open port's baud rate at once (a device switched its own rate).

        A reopen after a loss starts again at the constructor's ``baud``, the rate the
        device has after a power cycle. False if the port is closed or refused the rate.
        """
        if self._ser is None:
            return False
        try:
            self._ser.baudrate = int(baud)
        except (serial.SerialException, OSError, TypeError, AttributeError) as exc:
            self._lost(exc)
            return False
        except ValueError as exc:
            self._log.error(f'{self.port} refused {baud} baud ({exc})')
            return False
        return True

    def reset_input(self) -> None:
        """Drop bytes waiting in the input buffer."""
        if self._ser is None:
            return
        try:
            self._ser.reset_input_buffer()
        except (serial.SerialException, OSError, TypeError, AttributeError) as exc:
            self._lost(exc)

    def close(self) -> None:
        """Close the port (idempotent); the next read/write may reopen it."""
        ser, self._ser = self._ser, None
        if ser is not None:
            try:
                ser.close()
            except (serial.SerialException, OSError):
                pass


def _is_settings_error(exc: BaseException) -> bool:
    """Return True when the tty exists but refused the requested line settings."""
    if isinstance(exc, ValueError):
        return True
    text = str(exc).lower()
    return any(s in text for s in ('invalid argument', 'errno 22', 'baud', 'not supported',
                                   'inappropriate ioctl'))


class StoppableThread(threading.Thread):
    """A daemon thread calling ``step()`` until :meth:`stop`.

    Exceptions are logged and the loop continues (a driver thread must never die on bad
    data).
    """

    def __init__(self, name: str, step: Callable[[], None], logger: Logger,
                 error_pause_s: float = DEFAULT_BACKOFF_INITIAL_S) -> None:
        super().__init__(name=name, daemon=True)
        self._step = step
        self._log = logger
        self._error_pause_s = error_pause_s
        self.stop_event = threading.Event()
        self.errors = 0

    def run(self) -> None:
        while not self.stop_event.is_set():
            try:
                self._step()
            except Exception as exc:  # noqa: BLE001 - keep the driver alive, say why
                self.errors += 1
                self._log.error(f'unexpected {type(exc).__name__}: {exc}')
                self.stop_event.wait(self._error_pause_s)

    def stop(self, timeout_s: float = 2.0) -> None:
        """Ask the loop to end and wait for it."""
        self.stop_event.set()
        if self.is_alive() and threading.current_thread() is not self:
            self.join(timeout_s)
