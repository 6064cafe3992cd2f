"""FrSky SBUS frame codec (no ROS imports).

Facts (with their sources in docs/HARDWARE.md, SBUS section: bolderflight/sbus,
synsi23b/stmbase, Carbon225/raspberry-sbus, openLRSng): a frame is 25 bytes, ``[0]`` = 0x0F,
``[1..22]`` = 16 channels of 11 bits packed LSB first, ``[23]`` = flags (ch17 0x01, ch18
0x02, frame lost 0x04, failsafe 0x08), ``[24]`` = 0x00 (or an SBUS2 footer with
``(b & 0x0F) == 0x04``). The line is 100000 baud, 8E2, inverted (the inversion is the
hardware's job). FrSky maps +-100 % to 172..1811.

SBUS has no checksum, so the parser locks on only after two frames in a row have a valid
header, flags and footer 25 bytes apart, and drops the lock at the first bad frame.
"""
from __future__ import annotations

import dataclasses
from typing import Sequence

from agro_drivers.byte_stream import ByteStreamParser

FRAME_LEN = 25
HEADER = 0x0F
FOOTER = 0x00
SBUS2_FOOTER_MASK = 0x0F           # SBUS2 footers: (b & 0x0F) == 0x04 (bolderflight)
SBUS2_FOOTER_VALUE = 0x04
NUM_CHANNELS = 16
CHANNEL_BITS = 11
CHANNEL_MAX = (1 << CHANNEL_BITS) - 1   # 2047
FLAG_CH17 = 0x01
FLAG_CH18 = 0x02
FLAG_FRAME_LOST = 0x04
FLAG_FAILSAFE = 0x08
FLAGS_UNUSED_MASK = 0xF0           # bits never set by a receiver: a cheap validity check
FLAGS_INDEX = 23
FOOTER_INDEX = 24
DATA_LEN = 22
BAUD = 100000                      # 100000 baud 8E2
FRSKY_MIN = 172                    # -100 %
FRSKY_MAX = 1811                   # +100 %


@dataclasses.dataclass(frozen=True, slots=True)
class SbusFrame:
    """One decoded frame: 16 raw channel values (0..2047) and the flags."""

    channels: tuple[int, ...]
    ch17: bool = False
    ch18: bool = False
    frame_lost: bool = False
    failsafe: bool = False


def footer_ok(b: int) -> bool:
    """Return True for the SBUS footer 0x00 or an SBUS2 footer."""
    return b == FOOTER or (b & SBUS2_FOOTER_MASK) == SBUS2_FOOTER_VALUE


def frame_ok(buf: Sequence[int], i: int = 0) -> bool:
    """Header, flags and footer of the 25 bytes at ``buf[i:]`` are plausible."""
    return (buf[i] == HEADER and not buf[i + FLAGS_INDEX] & FLAGS_UNUSED_MASK
            and footer_ok(buf[i + FOOTER_INDEX]))


def decode_frame(frame: bytes) -> SbusFrame:
    """Decode 25 bytes (checked with :func:`frame_ok`); raises ValueError if invalid."""
    if len(frame) != FRAME_LEN or not frame_ok(frame):
        raise ValueError('not an SBUS frame')
    bits = int.from_bytes(frame[1:1 + DATA_LEN], 'little')
    channels = tuple((bits >> (CHANNEL_BITS * k)) & CHANNEL_MAX for k in range(NUM_CHANNELS))
    flags = frame[FLAGS_INDEX]
    return SbusFrame(channels, bool(flags & FLAG_CH17), bool(flags & FLAG_CH18),
                     bool(flags & FLAG_FRAME_LOST), bool(flags & FLAG_FAILSAFE))


def encode_frame(channels: Sequence[int], *, ch17: bool = False, ch18: bool = False,
                 frame_lost: bool = False, failsafe: bool = False) -> bytes:
    """Build a 25-byte frame (for emulators and tests)."""
    if len(channels) != NUM_CHANNELS:
        raise ValueError(f'SBUS needs {NUM_CHANNELS} channels, got {len(channels)}')
    bits = 0
    for k, value in enumerate(channels):
        if not 0 <= int(value) <= CHANNEL_MAX:
            raise ValueError(f'SBUS channel value must be 0..{CHANNEL_MAX}, got {value}')
        bits |= int(value) << (CHANNEL_BITS * k)
    flags = ((FLAG_CH17 if ch17 else 0) | (FLAG_CH18 if ch18 else 0)
             | (FLAG_FRAME_LOST if frame_lost else 0) | (FLAG_FAILSAFE if failsafe else 0))
    return bytes((HEADER,)) + bits.to_bytes(DATA_LEN, 'little') + bytes((flags, FOOTER))


@dataclasses.dataclass(slots=True)
class SbusStats:
    """Parser counters since start."""

    frames: int = 0
    bad_frames: int = 0          # a locked stream whose next 25 bytes were not a frame
    resyncs: int = 0             # times the lock was lost or bytes skipped to find it
    bytes_discarded: int = 0


class SbusParser(ByteStreamParser):
    """Incremental SBUS parser: feed bytes, get frames. Never raises on any input."""

    def __init__(self) -> None:
        super().__init__(SbusStats())
        self._locked = False

    def reset(self) -> None:
        """Drop buffered bytes and the lock (after a reconnect)."""
        super().reset()
        self._locked = False

    def feed(self, data: bytes) -> list[SbusFrame]:
        """Append ``data`` and return the frames now complete, in order."""
        buf = self._buf
        buf += data
        out: list[SbusFrame] = []
        pos = 0
        n = len(buf)
        while n - pos >= FRAME_LEN:
            if self._locked:
                if frame_ok(buf, pos):
                    out.append(decode_frame(bytes(buf[pos:pos + FRAME_LEN])))
                    pos += FRAME_LEN
                    continue
                self._locked = False
                self.stats.bad_frames += 1
            # searching: a header with a valid frame here and another header right after
            if buf[pos] != HEADER:
                nxt = buf.find(bytes((HEADER,)), pos + 1)
                nxt = n if nxt < 0 else nxt
                self._discard(nxt - pos)
                pos = nxt
                continue
            if not frame_ok(buf, pos):
                self._discard(1)
                pos += 1
                continue
            if n - pos < FRAME_LEN + 1:
                break                       # wait for the next header to confirm
            if buf[pos + FRAME_LEN] != HEADER:
                self._discard(1)
                pos += 1
                continue
            self._locked = True
            self._synced = True
            out.append(decode_frame(bytes(buf[pos:pos + FRAME_LEN])))
            pos += FRAME_LEN
        self.stats.frames += len(out)
        if pos:
            del buf[:pos]
        return out


def normalized(value: int, center: float, half_range: float) -> float:
    """Return a raw channel value as a stick position.

    The position is (value - center) / half_range, in [-1, 1].
    """
    x = (value - center) / half_range
    return max(-1.0, min(1.0, x))


def apply_deadband(x: float, deadband: float) -> float:
    """Zero inside +-deadband, rescaled so the output still spans [-1, 1]."""
    if abs(x) <= deadband:
        return 0.0
    sign = 1.0 if x > 0 else -1.0
    return sign * (abs(x) - deadband) / (1.0 - deadband)
