"""UM7 codec: framing, checksums, resync, register decoding, NED -> FLU conversion."""
from __future__ import annotations

import math
import random
import struct

from hypothesis import assume, example, given, settings, strategies as st
import pytest

from agro_common import rotations as rot

from agro_drivers.um7 import codec


def _words(*values: float) -> bytes:
    return struct.pack(f'>{len(values)}f', *values)


def test_datasheet_worked_example_read_fw_revision():
    # the datasheet's worked example (DS p33): reading 0xAA is 73 6E 70 00 AA 01 FB
    assert codec.command_request(0xAA) == bytes.fromhex('736E7000AA01FB')
    assert codec.checksum(bytes.fromhex('736E7000AA')) == 0x01FB


def test_write_request_layout():
    pkt = codec.write_request(codec.CREG_COM_RATES4, 200)
    assert pkt[:5] == b'snp\x80\x04'
    assert pkt[5:9] == bytes((0, 0, 0, 200))
    assert struct.unpack('>H', pkt[9:])[0] == sum(pkt[:9])
    assert len(pkt) == 11


def test_batch_header_encodes_length():
    pkt = codec.encode_packet(97, bytes(48))
    pt = pkt[3]
    assert pt & codec.PT_HAS_DATA and pt & codec.PT_IS_BATCH
    assert (pt >> 2) & 0x0F == 12
    assert len(pkt) == 7 + 48


def test_rates_register_values():
    assert codec.rates5_value(200, 50) == (200 << 24) | (50 << 16)
    assert codec.rates3_value(10, 20, 30) == (10 << 24) | (20 << 16) | (30 << 8)
    assert codec.rates2_value(1) == 1 << 24
    assert codec.rates6_value(codec.HEALTH_RATE_CODE_1HZ) == 4 << 16
    with pytest.raises(ValueError):
        codec.rates4_value(256)


def test_com_settings_baud_field_keeps_the_other_fields():
    gps_on_sat_on_gps_57600 = (4 << 24) | (1 << 8) | (1 << 4)
    value = codec.com_settings_with_baud((5 << 28) | gps_on_sat_on_gps_57600, 921600)
    assert value == (11 << 28) | gps_on_sat_on_gps_57600
    assert codec.baud_of_com_settings(value) == 921600
    assert codec.baud_of_com_settings(5 << 28) == 115200
    assert codec.baud_of_com_settings(15 << 28) is None            # no such code
    with pytest.raises(ValueError, match='no baud rate 200000'):
        codec.com_settings_with_baud(0, 200000)
    reply = codec.Um7Parser().feed(codec.encode_packet(0, struct.pack('>I', value)))[0]
    assert codec.register_value(reply) == value


def test_parse_single_batch_and_command_reply():
    packets = [codec.encode_packet(95, _words(25.0)),
               codec.encode_packet(97, _words(*range(12))),
               codec.encode_packet(0xAD),
               codec.encode_packet(0xB3, command_failed=True)]
    parser = codec.Um7Parser()
    out = parser.feed(b''.join(packets))
    assert [p.address for p in out] == [95, 97, 0xAD, 0xB3]
    assert [p.register_count for p in out] == [1, 12, 0, 0]
    assert out[3].command_failed and not out[2].command_failed
    assert [p.encode() for p in out] == packets
    assert parser.stats.packets == 4 and parser.stats.resyncs == 0


def test_parse_byte_by_byte_gives_the_same_packets():
    stream = b''.join(codec.encode_packet(a, _words(a, a + 0.5)) for a in range(97, 120))
    parser = codec.Um7Parser()
    out = []
    for i in range(len(stream)):
        out += parser.feed(stream[i:i + 1])
    assert [p.address for p in out] == list(range(97, 120))
    assert parser.stats.bytes_discarded == 0


def test_bad_checksum_is_counted_and_next_packet_found():
    good = codec.encode_packet(95, _words(1.0))
    bad = bytearray(codec.encode_packet(95, _words(2.0)))
    bad[-1] ^= 0x01
    parser = codec.Um7Parser()
    out = parser.feed(bytes(bad) + good)
    assert [struct.unpack('>f', p.data)[0] for p in out] == [1.0]
    assert parser.stats.bad_checksums == 1
    assert parser.stats.resyncs == 1


def test_garbage_then_packets_resyncs_once():
    good = codec.encode_packet(95, _words(3.0))
    parser = codec.Um7Parser()
    out = parser.feed(b'\x00\xffsn\x13garbage s' + good + good)
    assert len(out) == 2
    assert parser.stats.resyncs == 1
    assert parser.stats.bytes_discarded == len(b'\x00\xffsn\x13garbage s')


def test_truncated_packet_waits_then_completes():
    pkt = codec.encode_packet(97, _words(*range(12)))
    parser = codec.Um7Parser()
    assert parser.feed(pkt[:30]) == []
    assert len(parser.feed(pkt[30:])) == 1


def test_zero_length_batch_is_rejected():
    bogus = b'snp' + bytes((codec.PT_HAS_DATA | codec.PT_IS_BATCH, 97))
    good = codec.encode_packet(95, _words(4.0))
    parser = codec.Um7Parser()
    out = parser.feed(bogus + good)
    assert len(out) == 1 and parser.stats.bad_headers == 1


def test_decode_all_processed_batch():
    data = _words(10.0, -20.0, 30.0, 1.5, 0.1, 0.2, -0.98, 1.5, 0.3, 0.4, 0.5, 1.5)
    d = codec.decode_data(codec.Um7Packet(97, data, is_batch=True))
    assert d.gyro_deg_s == pytest.approx((10.0, -20.0, 30.0))
    assert d.accel == pytest.approx((0.1, 0.2, -0.98))
    assert d.mag == pytest.approx((0.3, 0.4, 0.5))
    assert d.quaternion_xyzw is None and d.euler_deg is None


def test_decode_quaternion_and_euler_scales():
    q = struct.pack('>4hf', 29789, -14895, 0, 14895, 0.0)
    d = codec.decode_data(codec.Um7Packet(109, q, is_batch=True))
    # the sensor sends A, B, C, D = w, x, y, z (DS p72); decoded as (x, y, z, w)
    assert d.quaternion_xyzw == pytest.approx((-14895 / 29789.09091, 0.0, 14895 / 29789.09091,
                                               29789 / 29789.09091))
    e = struct.pack('>hhhhhhhhf', 910, -1820, 9102, 0, 160, -320, 16, 0, 0.0)
    d = codec.decode_data(codec.Um7Packet(112, e, is_batch=True))
    assert d.euler_deg == pytest.approx((910 / 91.02222, -1820 / 91.02222, 9102 / 91.02222))
    assert d.euler_rate_deg_s == pytest.approx((10.0, -20.0, 1.0))
    d = codec.decode_data(codec.Um7Packet(112, e, is_batch=True), 91.02222)
    assert d.euler_rate_deg_s[0] == pytest.approx(160 / 91.02222)


def test_decode_temperature_health_and_non_data():
    d = codec.decode_data(codec.Um7Packet(95, _words(42.25)))
    assert d.temperature_c == 42.25
    d = codec.decode_data(codec.Um7Packet(85, struct.pack('>I', (1 << 8) | (1 << 2))))
    assert codec.health_flags(d.health) == ['com_overflow', 'gyro']
    assert codec.decode_data(codec.Um7Packet(0xAA, b'U71C')) is None
    assert codec.decode_data(codec.Um7Packet(3, b'')) is None
    assert codec.firmware_revision(codec.Um7Packet(0xAA, b'U71C')) == 'U71C'


# --- frames ---------------------------------------------------------------------------------
def _um7_quat(roll_deg: float, pitch_deg: float, yaw_deg: float):
    """Return the UM7's own (x, y, z, w) quaternion for aerospace (NED/FRD) roll, pitch, yaw."""
    return rot.quat_xyzw_from_rpy(*(math.radians(a) for a in (roll_deg, pitch_deg, yaw_deg)))


def _rpy(q):
    return rot.rpy_from_quat_xyzw(q)


@pytest.mark.parametrize('world', codec.WORLD_FRAMES)
def test_sensor_nose_up_is_negative_flu_pitch(world):
    # aerospace: positive pitch about +y (right) raises the nose. REP-103 FLU: positive
    # pitch about +y (left) lowers the nose, so nose up must come out negative.
    conv = codec.FrameConverter(world_frame=world)
    q = conv.orientation(_um7_quat(0.0, 10.0, 0.0))
    roll, pitch, _ = _rpy(q)
    assert pitch == pytest.approx(math.radians(-10.0))
    assert roll == pytest.approx(0.0, abs=1e-12)
    nose_world = rot.quat_xyzw_rotate(q, (1.0, 0.0, 0.0))
    assert nose_world[2] > 0.17           # the nose really points up (+z of the z-up world)


@pytest.mark.parametrize('world', codec.WORLD_FRAMES)
def test_sensor_right_side_down_is_positive_flu_roll(world):
    conv = codec.FrameConverter(world_frame=world)
    q = conv.orientation(_um7_quat(10.0, 0.0, 0.0))
    roll, pitch, _ = _rpy(q)
    assert roll == pytest.approx(math.radians(10.0)) and pitch == pytest.approx(0.0, abs=1e-12)
    left_world = rot.quat_xyzw_rotate(q, (0.0, 1.0, 0.0))
    assert left_world[2] > 0.17           # left side up = right side down


def test_nwu_sensor_yaw_right_is_negative_flu_yaw():
    conv = codec.FrameConverter(world_frame='nwu')
    q = conv.orientation(_um7_quat(0.0, 0.0, 10.0))
    assert _rpy(q)[2] == pytest.approx(math.radians(-10.0))
    nose_world = rot.quat_xyzw_rotate(q, (1.0, 0.0, 0.0))
    assert nose_world[1] < -0.17          # nose turned to the right (-y, west of north)


def test_enu_is_the_default_and_yaw_zero_faces_east():
    conv = codec.FrameConverter()
    assert conv.world_frame == 'enu'
    # the sensor's heading 90 deg (NED: east): REP-103 yaw 0, nose along ENU +x
    q = conv.orientation(_um7_quat(0.0, 0.0, 90.0))
    assert _rpy(q) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    assert rot.quat_xyzw_rotate(q, (1.0, 0.0, 0.0)) == pytest.approx((1.0, 0.0, 0.0))
    # heading north: yaw +90 deg, nose along ENU +y; heading 100 deg (east, then 10 deg
    # clockwise seen from above): yaw -10 deg, counter-clockwise positive as REP-103 says
    q = conv.orientation(_um7_quat(0.0, 0.0, 0.0))
    assert _rpy(q)[2] == pytest.approx(math.pi / 2)
    assert rot.quat_xyzw_rotate(q, (1.0, 0.0, 0.0)) == pytest.approx((0.0, 1.0, 0.0),
                                                                       abs=1e-12)
    assert _rpy(conv.orientation(_um7_quat(0.0, 0.0, 100.0)))[2] == pytest.approx(
        math.radians(-10.0))
    with pytest.raises(ValueError, match='world_frame'):
        codec.FrameConverter(world_frame='ned')


@pytest.mark.parametrize('mount', [(0.0, 0.0, 0.0), (0.1, -0.2, 2.0)], ids=['level', 'mounted'])
def test_enu_and_nwu_differ_by_a_world_turn_only(mount):
    # the same attitude in both worlds: roll and pitch (what the controller uses) equal,
    # yaw +90 deg in ENU; the body vectors do not depend on the world at all
    enu, nwu = (codec.FrameConverter(*mount, world_frame=w) for w in ('enu', 'nwu'))
    rng = random.Random(3)
    for _ in range(200):
        rpy_deg = (rng.uniform(-179, 179), rng.uniform(-85, 85), rng.uniform(-179, 179))
        q_um7 = _um7_quat(*rpy_deg)
        r_e, p_e, y_e = _rpy(enu.orientation(q_um7))
        r_n, p_n, y_n = _rpy(nwu.orientation(q_um7))
        assert (r_e, p_e) == pytest.approx((r_n, p_n), abs=1e-9)
        assert math.remainder(y_e - y_n - math.pi / 2, 2 * math.pi) == pytest.approx(0.0,
                                                                                    abs=1e-9)
        for conv in (enu, nwu):      # the Euler packet path agrees with the quaternion path
            assert conv.euler(rpy_deg) == pytest.approx(_rpy(conv.orientation(q_um7)),
                                                        abs=1e-9)
        v = (rng.uniform(-9, 9), rng.uniform(-9, 9), rng.uniform(-9, 9))
        assert enu.vector(v) == nwu.vector(v)


def test_combined_attitude_is_not_a_component_swap():
    conv = codec.FrameConverter(world_frame='nwu')
    q_um7 = _um7_quat(20.0, -35.0, 120.0)
    q = conv.orientation(q_um7)
    assert _rpy(q) == pytest.approx(conv.euler((20.0, -35.0, 120.0)))
    # the public driver's ENU swap (w=q2, x=q1, y=-q3, z=q0; q0..q3 = w, x, y, z) gives
    # another attitude than ours in either world
    x, y, z, w = q_um7
    swapped = rot.quat_xyzw_normalize((x, -z, w, y))
    for world in codec.WORLD_FRAMES:
        q = codec.FrameConverter(world_frame=world).orientation(q_um7)
        assert abs(sum(a * b for a, b in zip(q, swapped))) < 0.99


def test_vectors_to_flu_gravity_up():
    conv = codec.FrameConverter()
    # at rest the sensor (z down) measures specific force -1 g on z -> +g on FLU z
    assert conv.vector((0.0, 0.0, -9.80665)) == pytest.approx((0.0, 0.0, 9.80665))
    assert conv.vector((1.0, 2.0, 3.0)) == pytest.approx((1.0, -2.0, -3.0))


@pytest.mark.parametrize('world', codec.WORLD_FRAMES)
def test_gravity_direction_consistent_with_orientation(world):
    # pitched nose up 30 deg at rest: the accel in FLU must equal the world "up" seen
    # from the body, i.e. q^-1 * (0, 0, g).
    conv = codec.FrameConverter(world_frame=world)
    theta = math.radians(30.0)
    g = 9.80665
    # sensor FRD specific force for nose-up pitch theta: (g sin, 0, -g cos)
    accel_frd = (g * math.sin(theta), 0.0, -g * math.cos(theta))
    q = conv.orientation(_um7_quat(0.0, 30.0, 45.0))
    up_body = rot.quat_xyzw_rotate(rot.quat_xyzw_conjugate(q), (0.0, 0.0, g))
    assert conv.vector(accel_frd) == pytest.approx(up_body)


def test_mount_rotation_applied_to_vectors_and_orientation():
    # sensor yawed +90 deg (FLU) in the robot: sensor x is robot y
    conv = codec.FrameConverter(0.0, 0.0, math.pi / 2, world_frame='nwu')
    assert conv.vector((1.0, 0.0, 0.0)) == pytest.approx((0.0, 1.0, 0.0), abs=1e-12)
    # a level sensor pointing north: the robot then points 90 deg clockwise of the sensor
    roll, pitch, yaw = _rpy(conv.orientation((0.0, 0.0, 0.0, 1.0)))
    assert yaw == pytest.approx(-math.pi / 2)
    assert conv.euler((0.0, 0.0, 0.0)) == pytest.approx((0.0, 0.0, -math.pi / 2))
    # the same in ENU: the robot faces east, yaw 0
    conv = codec.FrameConverter(0.0, 0.0, math.pi / 2)
    assert _rpy(conv.orientation((0.0, 0.0, 0.0, 1.0))) == pytest.approx((0, 0, 0), abs=1e-12)


def test_zero_quaternion_is_refused():
    with pytest.raises(ValueError):
        codec.FrameConverter().orientation((0.0, 0.0, 0.0, 0.0))


# --- fuzz -----------------------------------------------------------------------------------
def _random_packets(rng: random.Random, n: int) -> list[bytes]:
    out = []
    for _ in range(n):
        kind = rng.randrange(4)
        if kind == 0:
            out.append(codec.encode_packet(rng.randrange(256)))
        elif kind == 1:
            out.append(codec.encode_packet(rng.randrange(256), rng.randbytes(4), batch=False))
        else:
            count = rng.randrange(1, 16)
            out.append(codec.encode_packet(rng.randrange(256), rng.randbytes(4 * count),
                                           batch=True))
    return out


_PACKET = st.integers(0, 2 ** 32 - 1).map(lambda seed: _random_packets(random.Random(seed), 1)[0])
_NOISE_AND_PACKETS = st.lists(st.one_of(st.binary(max_size=60), _PACKET), max_size=40).map(
    b''.join)
"""Random bytes with whole packets among them (random bytes alone almost never hold one)."""


@settings(max_examples=300, deadline=None)
@given(_NOISE_AND_PACKETS, st.lists(st.integers(1, 64), max_size=20))
def test_fuzz_random_bytes_never_raise_and_only_checked_packets_come_out(data, cuts):
    parser = codec.Um7Parser()
    out = []
    pos = 0
    for c in cuts:
        out += parser.feed(data[pos:pos + c])
        pos += c
    out += parser.feed(data[pos:])
    for p in out:
        wire = p.encode()
        assert wire in data
    s = parser.stats
    assert s.packets == len(out)
    assert s.bytes_discarded <= len(data)


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 2 ** 32 - 1),
       st.lists(st.binary(max_size=40).filter(lambda b: b'snp' not in b), min_size=1,
                max_size=12),
       st.integers(1, 97))
def test_fuzz_garbage_between_packets_recovers_every_packet(seed, garbage, chunk):
    rng = random.Random(seed)
    packets = _random_packets(rng, len(garbage))
    stream = b''.join(g + p for g, p in zip(garbage, packets))
    parser = codec.Um7Parser()
    out = []
    for i in range(0, len(stream), chunk):
        out += parser.feed(stream[i:i + chunk])
    assert [p.encode() for p in out] == packets
    assert parser.stats.bytes_discarded == sum(len(g) for g in garbage)
    assert parser.stats.bad_checksums == 0


@settings(max_examples=300, deadline=None)
@example(seed=105, n=16, damage=[(16077, 0, True)])      # the invisible cut, found by hypothesis
@given(st.integers(0, 2 ** 32 - 1), st.integers(5, 30),
       st.lists(st.tuples(st.integers(0, 10 ** 6), st.integers(0, 7), st.booleans()),
                min_size=1, max_size=5))
def test_fuzz_bit_flips_and_truncation_lose_only_the_damaged_packets(seed, n, damage):
    rng = random.Random(seed)
    packets = _random_packets(rng, n)
    damaged: dict[int, bytes] = {}
    for where, bit, truncate in damage:
        k = where % n
        pkt = bytearray(damaged.get(k, packets[k]))
        if truncate:
            pkt = pkt[:max(1, (where // n) % len(pkt))]
        else:
            pkt[(where // n) % len(pkt)] ^= 1 << bit
        damaged[k] = bytes(pkt)
    stream = b''.join(damaged.get(k, p) for k, p in enumerate(packets))
    # a damage the bytes cannot show: a packet cut by its last byte, when the next packet
    # starts with that byte, still stands whole on the wire (and the next one lost its sync)
    pos = 0
    for k, p in enumerate(packets):
        assume(k not in damaged or stream[pos:pos + len(p)] != p)
        pos += len(damaged.get(k, p))
    # a live stream goes on: a truncated packet claiming a long batch holds the parser until
    # that many bytes have arrived, then its checksum fails and the parser resyncs
    stream += bytes(codec.MAX_PACKET_LEN)
    parser = codec.Um7Parser()
    out = [p.encode() for p in parser.feed(stream)]
    intact = [p for k, p in enumerate(packets) if k not in damaged]
    it = iter(out)                         # every intact packet, in order
    assert all(any(o == p for o in it) for p in intact)
    assert len(out) >= len(intact)
