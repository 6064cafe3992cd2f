"""SBUS codec: bit layout, flags, sync and fuzzed streams."""
from __future__ import annotations

import random

from hypothesis import given, settings, strategies as st
import pytest

from agro_drivers.sbus import codec


def test_channel_bits_follow_the_reference_decode():
    rng = random.Random(3)
    channels = [rng.randrange(2048) for _ in range(16)]
    frame = codec.encode_frame(channels)
    b = frame
    # bolderflight/sbus: ch0 = b1 | (b2 << 8) & 0x7FF, ch1 = b2 >> 3 | (b3 << 5)
    assert (b[1] | (b[2] << 8)) & 0x7FF == channels[0]
    assert ((b[2] >> 3) | (b[3] << 5)) & 0x7FF == channels[1]
    assert len(frame) == 25 and frame[0] == 0x0F and frame[24] == 0x00
    assert codec.decode_frame(frame).channels == tuple(channels)


def test_flags():
    frame = codec.encode_frame([0] * 16, frame_lost=True, failsafe=True, ch17=True)
    assert frame[23] == 0x04 | 0x08 | 0x01
    d = codec.decode_frame(frame)
    assert d.frame_lost and d.failsafe and d.ch17 and not d.ch18


def test_sbus2_footer_accepted_and_bad_frames_refused():
    frame = bytearray(codec.encode_frame([100] * 16))
    frame[24] = 0x14
    assert codec.decode_frame(bytes(frame)).channels[0] == 100
    frame[24] = 0x01
    with pytest.raises(ValueError):
        codec.decode_frame(bytes(frame))
    with pytest.raises(ValueError):
        codec.encode_frame([2048] + [0] * 15)


def test_parser_locks_on_after_two_headers_and_resyncs():
    frames = [codec.encode_frame([i * 100 + k for k in range(16)]) for i in range(5)]
    parser = codec.SbusParser()
    out = parser.feed(b'\x01\x02\x03' + frames[0])
    assert out == []                               # not confirmed by a second header yet
    out += parser.feed(b''.join(frames[1:3]))
    assert [f.channels[0] for f in out] == [0, 100, 200]
    broken = bytearray(frames[3])
    broken[24] = 0x55                              # footer destroyed
    out += parser.feed(bytes(broken) + frames[4] + frames[0])
    assert [f.channels[0] for f in out] == [0, 100, 200, 400, 0]
    assert parser.stats.bad_frames == 1
    assert parser.stats.resyncs == 2


def test_stick_normalisation_and_deadband():
    assert codec.normalized(1811, 991.5, 819.5) == pytest.approx(1.0)
    assert codec.normalized(172, 991.5, 819.5) == pytest.approx(-1.0)
    assert codec.normalized(2047, 991.5, 819.5) == 1.0
    assert codec.apply_deadband(0.04, 0.05) == 0.0
    assert codec.apply_deadband(-1.0, 0.05) == -1.0
    assert codec.apply_deadband(0.525, 0.05) == pytest.approx(0.5)


def _frames(seed: int, n: int) -> list[bytes]:
    rng = random.Random(seed)
    return [codec.encode_frame([rng.randrange(2048) for _ in range(16)],
                               frame_lost=rng.random() < 0.1, failsafe=rng.random() < 0.05)
            for _ in range(n)]


@settings(max_examples=300, deadline=None)
@given(st.lists(st.one_of(st.binary(max_size=80),
                          st.integers(0, 2 ** 32 - 1).map(lambda seed: _frames(seed, 1)[0])),
                max_size=40).map(b''.join),
       st.integers(1, 80))
def test_fuzz_random_bytes_never_raise(data, chunk):
    """Random bytes with whole frames among them.

    Never raises, and every frame that comes out was on the wire.
    """
    parser = codec.SbusParser()
    out = []
    for i in range(0, len(data), chunk):
        out += parser.feed(data[i:i + chunk])
    for f in out:
        assert len(f.channels) == 16 and all(0 <= c <= 2047 for c in f.channels)
        assert codec.encode_frame(f.channels, ch17=f.ch17, ch18=f.ch18,
                                  frame_lost=f.frame_lost, failsafe=f.failsafe)[1:24] in data
    assert parser.stats.frames == len(out)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=200).map(lambda b: b.replace(b'\x0f', b'')),
       st.integers(0, 2 ** 32 - 1), st.integers(2, 30), st.integers(1, 60))
def test_fuzz_garbage_prefix_then_every_frame(garbage, seed, n, chunk):
    frames = _frames(seed, n)
    stream = garbage + b''.join(frames)
    parser = codec.SbusParser()
    out = []
    for i in range(0, len(stream), chunk):
        out += parser.feed(stream[i:i + chunk])
    # the last frame is only confirmed by the header after it when not locked yet; here
    # the lock holds from the second frame on, so every frame comes out
    assert [codec.encode_frame(f.channels, ch17=f.ch17, ch18=f.ch18,
                               frame_lost=f.frame_lost, failsafe=f.failsafe) for f in out] \
        == frames
    assert parser.stats.bytes_discarded == len(garbage)


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 2 ** 32 - 1),
       st.lists(st.tuples(st.integers(0, 10 ** 6), st.sampled_from(['flip', 'cut', 'junk'])),
                min_size=1, max_size=4))
def test_fuzz_damage_in_the_middle_recovers(seed, damage):
    n = 24
    frames = _frames(seed, n)
    damaged = list(frames)
    for where, kind in damage:
        k = 2 + where % 10                       # damage frames 2..11, keep 12.. intact
        f = bytearray(damaged[k])
        if kind == 'flip' and f:
            i = (where // 10) % len(f)
            f[i] ^= 1 << ((where // 250) % 8)
        elif kind == 'cut':
            f = f[:(where // 10) % 25]
        else:
            f = f + bytes(((where // 10) % 256,)) * (1 + (where // 2560) % 30)
        damaged[k] = bytes(f)
    parser = codec.SbusParser()
    out = parser.feed(b''.join(damaged))
    wires = [codec.encode_frame(f.channels, ch17=f.ch17, ch18=f.ch18,
                                frame_lost=f.frame_lost, failsafe=f.failsafe) for f in out]
    assert wires[-6:] == frames[-6:]
