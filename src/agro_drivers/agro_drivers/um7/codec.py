"""UM7 (Redshift Labs / CH Robotics) binary protocol and frame conversions (no ROS imports).

The protocol facts, with their sources, are collected in docs/HARDWARE.md (UM7 section):
"DS" = UM7 datasheet Rev 1.6, "FW" = the firmware register header in ros-drivers/um7
(``um7_firmware_registers.hpp``), "SVD" = the vendor register map ``um7.svd`` in
RedshiftLabsPtyLtd/um7py. Every constant below names its source.

Packet: ``'s' 'n' 'p'``, packet type (PT), address, 0, 4 or 4*BL data bytes, 16-bit
checksum (unsigned sum of every earlier byte, ``snp`` included), high byte first; data
big-endian (DS p31-34).

Frames (documented once, used by :class:`FrameConverter`):

* ``um7``: the sensor's body frame, NED-like: x forward, y right, z down ("NED when sticker
  side up", ros-drivers/um7 issue #19; not confirmed by a datasheet figure).
* ``ned``: the sensor's world frame (x north, y east, z down); the UM7 quaternion and Euler
  angles give the attitude of ``um7`` in ``ned`` (aerospace ZYX roll, pitch, yaw).
* ``imu`` (published ``frame_id``, REP-103 FLU): ``um7`` turned by 180 deg about x, so
  vectors map (x, y, z) -> (x, -y, -z); then the mounting rotation (sensor -> base_link)
  is applied, so ``imu`` is parallel to ``base_link``.
* ``enu`` (the published orientation's world by default, REP-103/REP-145): x east, y north,
  z up; yaw 0 facing east. ``nwu`` (parameter ``world_frame: nwu``): ``ned`` turned by
  180 deg about x, x north, y west, z up, yaw 0 facing north. The two differ by a turn of
  90 deg about the world z axis, so roll and pitch are the same in both.

The orientation is converted by quaternion products, q_enu_imu = Qz90 * Qx * q_ned_um7 *
Qx^-1 * q_mount^-1 (Qx = 180 deg about x, Qz90 = +90 deg about z), never by swapping
components (the ENU component swap of the public ROS driver gives another attitude;
ros-drivers/um7 issue #13 / PR #22). Quaternions are (x, y, z, w) tuples of
:mod:`agro_common.rotations`.
"""
from __future__ import annotations

import dataclasses
import math
import struct
from typing import Optional, Sequence

from agro_common import rotations as rot
from agro_drivers.byte_stream import ByteStreamParser

# --- framing (DS p31-34) -------------------------------------------------------------------
SYNC = b'snp'                      # 73 6E 70 (DS p31)
PT_HAS_DATA = 0x80                 # PT bit 7 (DS p31)
PT_IS_BATCH = 0x40                 # PT bit 6
PT_BATCH_LENGTH_SHIFT = 2          # PT bits 5:2 = batch length BL
PT_BATCH_LENGTH_MASK = 0x0F
PT_HIDDEN = 0x02                   # PT bit 1 (send 0)
PT_COMMAND_FAILED = 0x01           # PT bit 0 (CF)
HEADER_LEN = 5                     # 's' 'n' 'p' PT address
CHECKSUM_LEN = 2
REGISTER_LEN = 4                   # registers are 32 bits (DS p32)
MAX_BATCH_LENGTH = 15              # 4-bit BL field
MAX_PACKET_LEN = HEADER_LEN + REGISTER_LEN * MAX_BATCH_LENGTH + CHECKSUM_LEN
CHECKSUM_MASK = 0xFFFF             # unsigned 16-bit sum (DS p33)

# --- register addresses (FW, SVD, DS p40/44/52/72/74) --------------------------------------
CREG_COM_SETTINGS = 0
CREG_COM_RATES1 = 1
CREG_COM_RATES2 = 2                # temperature 31:24, ALL_RAW 7:0
CREG_COM_RATES3 = 3                # processed accel 31:24, gyro 23:16, mag 15:8
CREG_COM_RATES4 = 4                # ALL_PROC 7:0
CREG_COM_RATES5 = 5                # QUAT 31:24, EULER 23:16, POSITION 15:8, VELOCITY 7:0
CREG_COM_RATES6 = 6                # POSE 31:24, HEALTH code 19:16, gyro bias 15:8
CREG_COM_RATES7 = 7                # NMEA rates
CREG_MISC_SETTINGS = 8
DREG_HEALTH = 85
DREG_TEMPERATURE = 95              # float32 deg C (SVD)
DREG_GYRO_PROC_X = 97              # float32 x/y/z deg/s, then time (SVD)
DREG_ACCEL_PROC_X = 101            # float32 x/y/z, g or m/s^2 (SVD vs FW drivers: conflict)
DREG_MAG_PROC_X = 105              # float32 x/y/z
DREG_QUAT_AB = 109                 # int16 pairs A,B | C,D, then time (DS p72)
DREG_EULER_PHI_THETA = 112         # int16 roll 31:16, pitch 15:0 (DS p74)
DREG_EULER_PSI = 113               # int16 yaw 31:16
DREG_EULER_PHI_THETA_DOT = 114     # int16 roll rate 31:16, pitch rate 15:0
DREG_EULER_PSI_DOT = 115           # int16 yaw rate 31:16
CMD_GET_FW_REVISION = 0xAA         # answers 4 ASCII characters, e.g. "U71C" (FW)
CMD_FLASH_COMMIT = 0xAB
CMD_RESET_TO_FACTORY = 0xAC
CMD_ZERO_GYROS = 0xAD
CMD_RESET_EKF = 0xB3
ADDR_BAD_CHECKSUM = 253            # error replies (FW)
ADDR_UNKNOWN_ADDRESS = 254
ADDR_BAD_BATCH_SIZE = 255
FIRST_COMMAND_ADDRESS = 170        # commands from 0xAA (DS p40)

# --- scales (DS p72/74) --------------------------------------------------------------------
QUATERNION_LSB = 29789.09091       # int16 / this = quaternion component (DS p72)
EULER_ANGLE_LSB_PER_DEG = 91.02222  # int16 / this = deg (DS p74)
EULER_RATE_LSB_PER_DEG_S_DATASHEET = 16.0  # DS p74 and SVD; um7py uses 91.02222 (conflict)
MAX_RATE_HZ = 255                  # broadcast rates are uint8 Hz (COM_RATES3/4/5)
# CREG_COM_SETTINGS BAUD_RATE field, bits 31:28, and its codes (FW/SVD: 0 = 9600,
# 5 = 115200, 11 = 921600; the codes between are from Redshift Labs' register description
# um7.svd in um7py). The GPS baud (27:24) and the GPS/SAT bits are left as they are.
BAUD_RATE_SHIFT = 28
BAUD_RATE_MASK = 0xF
BAUD_CODES: dict[int, int] = {
    9600: 0, 14400: 1, 19200: 2, 38400: 3, 57600: 4, 115200: 5, 128000: 6, 153600: 7,
    230400: 8, 256000: 9, 460800: 10, 921600: 11,
}
HEALTH_RATE_CODE_1HZ = 4           # COM_RATES6 health code: 4 = 1 Hz (SVD)
HEALTH_RATE_SHIFT = 16
FW_REVISION_PREFIX = 'U7'          # "U71C" in FW

# --- DREG_HEALTH bits (FW) -----------------------------------------------------------------
HEALTH_BITS: dict[str, int] = {
    'com_overflow': 1 << 8, 'mag_norm': 1 << 5, 'accel_norm': 1 << 4, 'accel': 1 << 3,
    'gyro': 1 << 2, 'mag': 1 << 1, 'gps': 1 << 0,
}

_FLOAT3 = struct.Struct('>3f')
_FLOAT1 = struct.Struct('>f')
_INT16X4 = struct.Struct('>4h')
_INT16X2 = struct.Struct('>2h')
_INT16X1 = struct.Struct('>h')
_UINT32 = struct.Struct('>I')
_CHECKSUM = struct.Struct('>H')


def checksum(data: bytes) -> int:
    """16-bit unsigned sum of ``data`` (the bytes before the checksum, ``snp`` included)."""
    return sum(data) & CHECKSUM_MASK


def encode_packet(address: int, data: bytes = b'', *, batch: Optional[bool] = None,
                  hidden: bool = False, command_failed: bool = False) -> bytes:
    """Build one packet. ``data`` is empty, 4 bytes, or 4*BL bytes (then a batch).

    ``batch`` defaults to True when ``data`` holds more than one register.
    """
    if not 0 <= address <= 0xFF:
        raise ValueError(f'UM7 address must be 0..255, got {address}')
    if len(data) % REGISTER_LEN:
        raise ValueError(f'UM7 data must be whole 4-byte registers, got {len(data)} bytes')
    count = len(data) // REGISTER_LEN
    if count > MAX_BATCH_LENGTH:
        raise ValueError(f'UM7 batch holds at most {MAX_BATCH_LENGTH} registers, got {count}')
    if batch is None:
        batch = count > 1
    pt = 0
    if count:
        pt |= PT_HAS_DATA
    if batch:
        pt |= PT_IS_BATCH | (count << PT_BATCH_LENGTH_SHIFT)
    if hidden:
        pt |= PT_HIDDEN
    if command_failed:
        pt |= PT_COMMAND_FAILED
    body = SYNC + bytes((pt, address)) + bytes(data)
    return body + _CHECKSUM.pack(checksum(body))


def read_request(address: int, count: int = 1) -> bytes:
    """Return a read of ``count`` registers from ``address``.

    PT without data; batch if count>1.
    """
    if count <= 1:
        return encode_packet(address)
    body = SYNC + bytes((PT_IS_BATCH | (count << PT_BATCH_LENGTH_SHIFT), address))
    return body + _CHECKSUM.pack(checksum(body))


def write_request(address: int, value: int) -> bytes:
    """Return a write of the 32-bit ``value`` into register ``address``.

    Replied COMMAND_COMPLETE.
    """
    return encode_packet(address, _UINT32.pack(value & 0xFFFFFFFF), batch=False)


def command_request(address: int) -> bytes:
    """Return a command (PT = 0 to a command address, DS p33-34)."""
    return encode_packet(address)


def rates3_value(accel_hz: int, gyro_hz: int, mag_hz: int = 0) -> int:
    """CREG_COM_RATES3: processed accel 31:24, gyro 23:16, mag 15:8 [Hz]."""
    return (_rate(accel_hz) << 24) | (_rate(gyro_hz) << 16) | (_rate(mag_hz) << 8)


def rates2_value(temperature_hz: int, all_raw_hz: int = 0) -> int:
    """CREG_COM_RATES2: temperature 31:24, ALL_RAW 7:0 [Hz]."""
    return (_rate(temperature_hz) << 24) | _rate(all_raw_hz)


def rates4_value(all_proc_hz: int) -> int:
    """CREG_COM_RATES4: ALL_PROC 7:0 [Hz]."""
    return _rate(all_proc_hz)


def rates5_value(quat_hz: int, euler_hz: int, position_hz: int = 0,
                 velocity_hz: int = 0) -> int:
    """CREG_COM_RATES5: QUAT 31:24, EULER 23:16, POSITION 15:8, VELOCITY 7:0 [Hz]."""
    return ((_rate(quat_hz) << 24) | (_rate(euler_hz) << 16) | (_rate(position_hz) << 8)
            | _rate(velocity_hz))


def rates6_value(health_code: int, pose_hz: int = 0, gyro_bias_hz: int = 0) -> int:
    """CREG_COM_RATES6.

    POSE 31:24, HEALTH code 19:16, gyro bias 15:8 (POSE overrides EULER when
    non-zero, DS p52, so keep it 0).
    """
    if not 0 <= health_code <= 0xF:
        raise ValueError(f'UM7 health rate code must be 0..15, got {health_code}')
    return (_rate(pose_hz) << 24) | (health_code << HEALTH_RATE_SHIFT) | (_rate(gyro_bias_hz) << 8)


def com_settings_with_baud(value: int, baud: int) -> int:
    """CREG_COM_SETTINGS ``value`` with its main-port baud field set to ``baud``.

    The other fields (GPS baud, GPS and satellite broadcast bits) are kept.
    """
    if baud not in BAUD_CODES:
        raise ValueError(f'the UM7 has no baud rate {baud} '
                         f'(choose from {", ".join(str(b) for b in BAUD_CODES)})')
    keep = value & ~(BAUD_RATE_MASK << BAUD_RATE_SHIFT) & 0xFFFFFFFF
    return keep | (BAUD_CODES[baud] << BAUD_RATE_SHIFT)


def baud_of_com_settings(value: int) -> Optional[int]:
    """Return the main-port baud rate a CREG_COM_SETTINGS value selects (None: an unknown code)."""
    code = (value >> BAUD_RATE_SHIFT) & BAUD_RATE_MASK
    for baud, c in BAUD_CODES.items():
        if c == code:
            return baud
    return None


def register_value(packet: Um7Packet) -> Optional[int]:
    """Return the first register of a data packet as an unsigned 32-bit value, else None."""
    if len(packet.data) < REGISTER_LEN:
        return None
    return _UINT32.unpack_from(packet.data)[0]


def _rate(hz: int) -> int:
    if not 0 <= int(hz) <= MAX_RATE_HZ:
        raise ValueError(f'UM7 broadcast rate must be 0..{MAX_RATE_HZ} Hz, got {hz}')
    return int(hz)


@dataclasses.dataclass(frozen=True, slots=True)
class Um7Packet:
    """One checked packet: its address, data bytes (0, 4 or 4*BL) and the CF flag."""

    address: int
    data: bytes
    command_failed: bool = False
    is_batch: bool = False

    @property
    def register_count(self) -> int:
        """Number of 32-bit registers carried."""
        return len(self.data) // REGISTER_LEN

    def encode(self) -> bytes:
        """Return the wire bytes of this packet (inverse of parsing)."""
        return encode_packet(self.address, self.data, batch=self.is_batch,
                             command_failed=self.command_failed)


@dataclasses.dataclass(slots=True)
class ParserStats:
    """Parser counters since start (monotonic)."""

    packets: int = 0
    bad_checksums: int = 0       # a complete packet whose checksum did not match
    bad_headers: int = 0         # 'snp' followed by an impossible packet type
    resyncs: int = 0             # times bytes were dropped to find the next 'snp'
    bytes_discarded: int = 0


class Um7Parser(ByteStreamParser):
    """Incremental stream parser: feed bytes, get checked packets.

    Finds ``snp``, checks the packet type and the 16-bit checksum, handles single and batch
    packets, and resynchronises after garbage or a bad packet by searching again one byte
    after the rejected ``s``. It never raises on any input.
    """

    def __init__(self) -> None:
        super().__init__(ParserStats())

    def feed(self, data: bytes) -> list[Um7Packet]:
        """Append ``data`` and return every complete packet now available, in order."""
        buf = self._buf
        buf += data
        out: list[Um7Packet] = []
        stats = self.stats
        pos = 0
        n = len(buf)
        find = buf.find
        while True:
            start = find(SYNC, pos)
            if start < 0:
                keep = n            # keep a possible partial 's' or 'sn' at the tail
                if buf.endswith(b'sn'):
                    keep = n - 2
                elif buf.endswith(b's'):
                    keep = n - 1
                keep = max(keep, pos)
                if keep > pos:
                    self._discard(keep - pos)
                pos = keep
                break
            if start > pos:
                self._discard(start - pos)
                pos = start
            if n - start < HEADER_LEN:
                break
            pt = buf[start + 3]
            if pt & PT_HAS_DATA:
                if pt & PT_IS_BATCH:
                    count = (pt >> PT_BATCH_LENGTH_SHIFT) & PT_BATCH_LENGTH_MASK
                    if count == 0:       # a batch of zero registers cannot exist: resync
                        stats.bad_headers += 1
                        self._discard(1)
                        pos = start + 1
                        continue
                    length = HEADER_LEN + REGISTER_LEN * count + CHECKSUM_LEN
                else:
                    length = HEADER_LEN + REGISTER_LEN + CHECKSUM_LEN
            else:
                length = HEADER_LEN + CHECKSUM_LEN
            end = start + length
            if end > n:
                break
            body_end = end - CHECKSUM_LEN
            if (sum(buf[start:body_end]) & CHECKSUM_MASK) != (buf[body_end] << 8
                                                             | buf[body_end + 1]):
                stats.bad_checksums += 1
                self._discard(1)
                pos = start + 1
                continue
            out.append(Um7Packet(buf[start + 4], bytes(buf[start + HEADER_LEN:body_end]),
                                 bool(pt & PT_COMMAND_FAILED), bool(pt & PT_IS_BATCH)))
            self._synced = True
            pos = end
        stats.packets += len(out)
        if pos:
            del buf[:pos]
        return out


@dataclasses.dataclass(slots=True)
class Um7Data:
    """What one data packet carried, in the sensor's own frame and units (None: absent).

    Angles in degrees, rates in deg/s, quaternion (x, y, z, w) of ``um7`` in ``ned`` (the
    sensor sends A, B, C, D = w, x, y, z; reordered here, the one place it happens),
    accel in the sensor's unit (g or m/s^2, see the node's ``accel_unit``).
    """

    gyro_deg_s: Optional[tuple[float, float, float]] = None
    accel: Optional[tuple[float, float, float]] = None
    mag: Optional[tuple[float, float, float]] = None
    quaternion_xyzw: Optional[tuple[float, float, float, float]] = None
    euler_deg: Optional[tuple[float, float, float]] = None
    euler_rate_deg_s: Optional[tuple[float, float, float]] = None
    temperature_c: Optional[float] = None
    health: Optional[int] = None


def _covers(start: int, count: int, first: int, n: int) -> bool:
    return start <= first and first + n <= start + count


def _scaled_int16x3(data: bytes, start: int, register: int, lsb: float
                    ) -> tuple[float, float, float]:
    """Return three int16 (roll, pitch, yaw) from two registers, each divided by ``lsb``.

    The registers start at ``register``; the third value is the upper half of the second.
    ``lsb`` is counts per unit.
    """
    off = (register - start) * REGISTER_LEN
    a, b = _INT16X2.unpack_from(data, off)
    (c,) = _INT16X1.unpack_from(data, off + REGISTER_LEN)
    return (a / lsb, b / lsb, c / lsb)


def decode_data(packet: Um7Packet,
                euler_rate_lsb_per_deg_s: float = EULER_RATE_LSB_PER_DEG_S_DATASHEET
                ) -> Optional[Um7Data]:
    """Decode the data registers a packet carries (any batch grouping); None if none.

    ``euler_rate_lsb_per_deg_s``: 16.0 per the datasheet (p74) and SVD; um7py divides by
    91.02222 instead (a conflict no primary source settles), hence a parameter.
    """
    start = packet.address
    data = packet.data
    count = len(data) // REGISTER_LEN
    if count == 0 or start >= FIRST_COMMAND_ADDRESS or start + count <= DREG_HEALTH:
        return None
    out = Um7Data()
    found = False
    if _covers(start, count, DREG_GYRO_PROC_X, 3):
        out.gyro_deg_s = _FLOAT3.unpack_from(data, (DREG_GYRO_PROC_X - start) * REGISTER_LEN)
        found = True
    if _covers(start, count, DREG_ACCEL_PROC_X, 3):
        out.accel = _FLOAT3.unpack_from(data, (DREG_ACCEL_PROC_X - start) * REGISTER_LEN)
        found = True
    if _covers(start, count, DREG_MAG_PROC_X, 3):
        out.mag = _FLOAT3.unpack_from(data, (DREG_MAG_PROC_X - start) * REGISTER_LEN)
        found = True
    if _covers(start, count, DREG_QUAT_AB, 2):
        a, b, c, d = _INT16X4.unpack_from(data, (DREG_QUAT_AB - start) * REGISTER_LEN)
        out.quaternion_xyzw = (b / QUATERNION_LSB, c / QUATERNION_LSB, d / QUATERNION_LSB,
                               a / QUATERNION_LSB)
        found = True
    if _covers(start, count, DREG_EULER_PHI_THETA, 2):
        out.euler_deg = _scaled_int16x3(data, start, DREG_EULER_PHI_THETA,
                                        EULER_ANGLE_LSB_PER_DEG)
        found = True
    if _covers(start, count, DREG_EULER_PHI_THETA_DOT, 2):
        out.euler_rate_deg_s = _scaled_int16x3(data, start, DREG_EULER_PHI_THETA_DOT,
                                               euler_rate_lsb_per_deg_s)
        found = True
    if _covers(start, count, DREG_TEMPERATURE, 1):
        (out.temperature_c,) = _FLOAT1.unpack_from(data, (DREG_TEMPERATURE - start) * REGISTER_LEN)
        found = True
    if _covers(start, count, DREG_HEALTH, 1):
        (out.health,) = _UINT32.unpack_from(data, (DREG_HEALTH - start) * REGISTER_LEN)
        found = True
    return out if found else None


def health_flags(health: int) -> list[str]:
    """Names of the DREG_HEALTH fault bits that are set."""
    return [name for name, bit in HEALTH_BITS.items() if health & bit]


def firmware_revision(packet: Um7Packet) -> Optional[str]:
    """Return the 4-character firmware revision of a GET_FW_REVISION answer, else None."""
    if packet.address != CMD_GET_FW_REVISION or len(packet.data) != REGISTER_LEN:
        return None
    return packet.data.decode('ascii', errors='replace')


# --- frame conversion (pure math; quaternions (x, y, z, w), agro_common.rotations) -------
Quat = rot.QuatXyzw
Vec3 = rot.Vec3

WORLD_FRAMES = ('enu', 'nwu')
"""Published orientation worlds: ``enu`` (REP-103/145, the default) or ``nwu`` (the
sensor's north reference with z up, kept for comparison with older recordings)."""

Q_X180: Quat = (1.0, 0.0, 0.0, 0.0)
"""180 deg about x: maps NED <-> NWU (world) and um7 (FRD) <-> FLU (body)."""
Q_Z90: Quat = (0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5))
"""+90 deg about z: maps NWU -> ENU coordinates (north = +y of ENU, west = -x)."""
_WORLD_YAW_RAD = {'nwu': 0.0, 'enu': math.pi / 2.0}


def frd_to_flu(v: Sequence[float]) -> Vec3:
    """Return a body vector from the sensor's x-forward, y-right, z-down frame to FLU."""
    return (float(v[0]), -float(v[1]), -float(v[2]))


def ned_quat_to_nwu_flu(q_ned_um7: Quat) -> Quat:
    """Attitude of the sensor's FRD body in NED -> attitude of its FLU body in NWU.

    q' = Qx * q * Qx^-1: Qx on the world side (NED -> NWU, z up) and on the body side
    (FRD -> FLU). A proper rotation, so roll/pitch/yaw keep their physical meaning under
    REP-103 (e.g. sensor nose up = negative FLU pitch).
    """
    return rot.quat_xyzw_multiply(rot.quat_xyzw_multiply(Q_X180, rot.quat_xyzw_normalize(
        q_ned_um7)), rot.quat_xyzw_conjugate(Q_X180))


class FrameConverter:
    """Sensor (FRD body in NED) -> published ``imu`` frame (FLU, mounted) in ``world_frame``.

    ``mount``: rotation from the sensor's FLU frame to base_link as roll, pitch, yaw [rad]
    (R_base_sensor = Rz(yaw) Ry(pitch) Rx(roll)), so v_imu = R_base_sensor * v_sensor and
    q_world_imu = q_world_sensor * q_mount^-1. ``world_frame`` ``enu`` turns the NWU
    attitude by +90 deg about the world z axis (q_enu = Qz90 * q_nwu): the body frame and so
    roll and pitch are unchanged; yaw is 0 facing east.
    """

    def __init__(self, mount_roll_rad: float = 0.0, mount_pitch_rad: float = 0.0,
                 mount_yaw_rad: float = 0.0, world_frame: str = 'enu') -> None:
        if world_frame not in WORLD_FRAMES:
            raise ValueError(f'world_frame must be one of {", ".join(WORLD_FRAMES)}, '
                             f'got {world_frame!r}')
        self.world_frame = world_frame
        self.q_mount = rot.quat_xyzw_from_rpy(mount_roll_rad, mount_pitch_rad, mount_yaw_rad)
        self._identity = (mount_roll_rad == 0.0 and mount_pitch_rad == 0.0
                          and mount_yaw_rad == 0.0)
        self._q_mount_inv = rot.quat_xyzw_conjugate(self.q_mount)
        self._world_yaw_rad = _WORLD_YAW_RAD[world_frame]
        self._q_world = Q_Z90 if world_frame == 'enu' else None

    def vector(self, v_frd: Sequence[float]) -> Vec3:
        """Return a body vector (gyro, accel) from the sensor frame into ``imu``."""
        v = frd_to_flu(v_frd)
        return v if self._identity else rot.quat_xyzw_rotate(self.q_mount, v)

    def orientation(self, q_ned_um7: Quat) -> Quat:
        """Convert the sensor's (x, y, z, w) quaternion to the orientation of ``imu``.

        The orientation in the world frame (w >= 0); ValueError for a zero or non-finite
        quaternion.
        """
        q = ned_quat_to_nwu_flu(q_ned_um7)
        if self._q_world is not None:
            q = rot.quat_xyzw_multiply(self._q_world, q)
        if not self._identity:
            q = rot.quat_xyzw_multiply(q, self._q_mount_inv)
        return rot.quat_xyzw_normalize(q)

    def euler(self, euler_deg: Sequence[float]) -> Vec3:
        """Convert the sensor's Euler angles [deg] to roll, pitch, yaw [rad] of ``imu``.

        In the world frame (yaw in [-pi, pi]).
        """
        roll, pitch, yaw = (math.radians(a) for a in euler_deg)
        if self._identity:
            # Qx Rz(psi) Ry(theta) Rx(phi) Qx^-1 = Rz(-psi) Ry(-theta) Rx(phi), exactly; a
            # world turn about z adds to yaw only
            return (roll, -pitch, math.remainder(-yaw + self._world_yaw_rad, 2.0 * math.pi))
        q = rot.quat_xyzw_multiply(rot.quat_xyzw_from_rpy(roll, -pitch, -yaw),
                                   self._q_mount_inv)
        if self._q_world is not None:
            q = rot.quat_xyzw_multiply(self._q_world, q)
        return rot.rpy_from_quat_xyzw(q)
