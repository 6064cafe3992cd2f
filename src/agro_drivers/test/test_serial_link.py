"""The reconnecting serial link: backoff, one report per outage, reopen, settings fallback."""
from __future__ import annotations

import os
import time
import tty

import pytest
import serial

from agro_drivers.serial_link import SerialLink, StoppableThread


class ListLogger:
    """Collects (level, message)."""

    def __init__(self) -> None:
        self.records: list[tuple[str, str]] = []

    def debug(self, msg): self.records.append(('debug', msg))

    def info(self, msg): self.records.append(('info', msg))

    def warning(self, msg): self.records.append(('warning', msg))

    def error(self, msg): self.records.append(('error', msg))

    def of(self, level):
        return [m for lv, m in self.records if lv == level]


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_missing_port_reported_once_with_growing_backoff(tmp_path):
    log, clock = ListLogger(), FakeClock()
    path = tmp_path / 'ttyX'
    link = SerialLink(str(path), 115200, log, clock=clock, backoff_initial_s=0.1,
                      backoff_max_s=0.8)
    attempts = []
    for _ in range(200):
        before = link.open_failures
        link.poll_open()
        if link.open_failures > before:
            attempts.append(clock.t)
        clock.t += 0.01
    assert len(log.of('error')) == 1 and 'cannot open' in log.of('error')[0]
    gaps = [round(b - a, 2) for a, b in zip(attempts, attempts[1:])]
    assert gaps[:4] == pytest.approx([0.1, 0.2, 0.4, 0.8], abs=0.011)
    assert max(gaps) <= 0.811
    master, slave = os.openpty()
    tty.setraw(slave)
    try:
        os.symlink(os.ttyname(slave), path)
        clock.t += 1.0
        assert link.poll_open() and link.is_open and link.generation == 1
        os.write(master, b'hello')
        assert link.read() == b'hello'
        assert link.write(b'back') and os.read(master, 10) == b'back'
    finally:
        link.close()
        os.close(master)
        os.close(slave)


def test_lost_port_reported_once_then_reopened(tmp_path):
    log = ListLogger()
    path = tmp_path / 'ttyY'
    master, slave = os.openpty()
    tty.setraw(slave)
    os.symlink(os.ttyname(slave), path)
    link = SerialLink(str(path), 115200, log, backoff_initial_s=0.001, backoff_max_s=0.002)
    assert link.poll_open()
    os.close(master)
    os.close(slave)
    path.unlink()                                # the device's path goes with it
    for _ in range(50):                          # reads and writes on the dead port
        assert link.read() == b''
        link.write(b'x')
    assert link.losses == 1
    assert len(log.of('error')) == 1 and 'lost' in log.of('error')[0]
    master, slave = os.openpty()
    tty.setraw(slave)
    os.symlink(os.ttyname(slave), path)
    try:
        for _ in range(100):
            if link.write(b'ok'):
                break
            time.sleep(0.002)
        assert link.is_open and link.generation == 2
        assert any('is back' in m for m in log.of('info'))
        assert os.read(master, 10) == b'ok'
    finally:
        link.close()
        os.close(master)
        os.close(slave)



class StallingClock:
    """A monotonic clock that jumps 10 s on every reading.

    A process that keeps losing the CPU between the link's steps.
    """

    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        self.t += 10.0
        return self.t


def test_a_write_is_timed_from_the_last_byte_the_port_took(tmp_path, monkeypatch):
    """A healthy port keeps its link however long the writer stalls between steps.

    pyserial times its write from the call and so read such stalls as "Write timeout"; a
    port that takes no more bytes is lost after the write timeout.
    """
    log = ListLogger()
    path = tmp_path / 'ttyW'
    master, slave = os.openpty()
    tty.setraw(slave)
    tty.setraw(master)
    os.symlink(os.ttyname(slave), path)
    try:
        # pyserial's own deadline stalls the same way (its Timeout reads Timeout.TIME)
        monkeypatch.setattr(serial.serialutil.Timeout, 'TIME', StallingClock())
        link = SerialLink(str(path), 115200, log, write_timeout_s=0.2, clock=StallingClock())
        assert link.poll_open()
        assert all(link.write(b'c 0 2.000000\n') for _ in range(20))
        assert link.losses == 0 and os.read(master, 4096).startswith(b'c 0 2.000000\n')
        link.close()
        monkeypatch.undo()
        stuck = SerialLink(str(path), 115200, log, write_timeout_s=0.2)
        assert stuck.poll_open()
        t0 = time.monotonic()
        for _ in range(10_000):                  # nobody reads: the pty fills, then blocks
            if not stuck.write(b'x' * 256):
                break
        assert stuck.losses == 1 and 'Write timeout' in log.of('error')[-1]
        assert 0.15 < time.monotonic() - t0 < 5.0
    finally:
        os.close(master)
        os.close(slave)


def test_rejected_settings_fall_back_with_one_warning():
    log = ListLogger()
    opened = []

    def factory(port, baud, **kw):
        if baud == 100000:
            raise ValueError('Invalid baud rate: 100000')
        opened.append((baud, kw))
        return object()

    link = SerialLink('/dev/fake', 100000, log, serial_factory=factory,
                      settings={'parity': serial.PARITY_EVEN, 'stopbits': serial.STOPBITS_TWO},
                      fallback={'baudrate': 115200})
    assert link.poll_open()
    assert opened[0][0] == 115200 and opened[0][1]['parity'] == serial.PARITY_EVEN
    assert len(log.of('warning')) == 1 and '100000' in log.of('warning')[0]


def test_missing_port_does_not_use_fallback(tmp_path):
    log = ListLogger()
    link = SerialLink(str(tmp_path / 'none'), 100000, log, fallback={'baudrate': 115200})
    assert not link.poll_open()
    assert log.of('warning') == [] and len(log.of('error')) == 1


def test_stoppable_thread_survives_exceptions():
    log = ListLogger()
    calls = []

    def step():
        calls.append(1)
        if len(calls) < 3:
            raise RuntimeError('boom')
        thread.stop_event.wait(0.001)

    thread = StoppableThread('t', step, log, error_pause_s=0.001)
    thread.start()
    while len(calls) < 5:
        pass
    thread.stop()
    assert not thread.is_alive()
    assert len(log.of('error')) == 2 and 'RuntimeError: boom' in log.of('error')[0]
