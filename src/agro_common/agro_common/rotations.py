"""The project's one quaternion module (no ROS imports).

Every quaternion here is ``[x, y, z, w]`` (the ROS message order) and rotates body vectors
into the world frame; Euler angles are the REP-103 roll, pitch, yaw (intrinsic Z-Y-X,
R = Rz(yaw) Ry(pitch) Rx(roll)). Two flavours:

* numpy arrays over leading axes (``quat_multiply``, ``quat_to_matrix``, ``quat_from_euler``,
  ``euler_from_quat``, ``rotate``...), for the simulator and the bag tools;
* scalar tuples, one sample at a time (``quat_xyzw_*``, ``rpy_from_quat_xyzw``), for a
  driver's per-packet path, where numpy's per-call cost dominates.

A device whose wire order is scalar-first (the UM7's A, B, C, D = w, x, y, z) converts once
at the decoder with :func:`quat_xyzw_from_wxyz`; nothing else in the project holds a
``(w, x, y, z)`` tuple. Names say the order.
"""
from __future__ import annotations

import math

import numpy as np


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b of [x, y, z, w] quaternions (shape (..., 4))."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    ax, ay, az, aw = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bx, by, bz, bw = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = aw * bx + ax * bw + ay * bz - az * by
    out[..., 1] = aw * by - ax * bz + ay * bw + az * bx
    out[..., 2] = aw * bz + ax * by - ay * bx + az * bw
    out[..., 3] = aw * bw - ax * bx - ay * by - az * bz
    return out


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Inverse rotation of a unit quaternion."""
    q = np.asarray(q, dtype=float)
    return np.concatenate([-q[..., :3], q[..., 3:]], axis=-1)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (..., 3, 3) of a unit quaternion (body to world)."""
    q = np.asarray(q, dtype=float)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    m = np.empty(q.shape[:-1] + (3, 3))
    m[..., 0, 0] = 1 - 2 * (yy + zz)
    m[..., 0, 1] = 2 * (xy - wz)
    m[..., 0, 2] = 2 * (xz + wy)
    m[..., 1, 0] = 2 * (xy + wz)
    m[..., 1, 1] = 1 - 2 * (xx + zz)
    m[..., 1, 2] = 2 * (yz - wx)
    m[..., 2, 0] = 2 * (xz - wy)
    m[..., 2, 1] = 2 * (yz + wx)
    m[..., 2, 2] = 1 - 2 * (xx + yy)
    return m


def quat_from_euler(roll_rad, pitch_rad, yaw_rad) -> np.ndarray:
    """[x, y, z, w] from REP-103 roll, pitch, yaw [rad] (R = Rz(yaw) Ry(pitch) Rx(roll))."""
    cr, sr = np.cos(np.multiply(roll_rad, 0.5)), np.sin(np.multiply(roll_rad, 0.5))
    cp, sp = np.cos(np.multiply(pitch_rad, 0.5)), np.sin(np.multiply(pitch_rad, 0.5))
    cy, sy = np.cos(np.multiply(yaw_rad, 0.5)), np.sin(np.multiply(yaw_rad, 0.5))
    return np.stack([
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    ], axis=-1)


def euler_from_quat(q: np.ndarray) -> np.ndarray:
    """REP-103 roll, pitch, yaw [rad] (shape (..., 3)) of [x, y, z, w] quaternions."""
    x, y, z, w = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


def world_up_in_base(quat_xyzw) -> Vec3:
    """Return the world's up (ENU z) in the base frame of orientation ``quat_xyzw``.

    The third row of the rotation matrix: (0, 0, 1) when level.
    """
    x, y, z, w = (float(v) for v in quat_xyzw)
    return (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y))


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v (..., 3) from body to world by q (..., 4)."""
    return np.einsum('...ij,...j->...i', quat_to_matrix(q), v)


def rpy_from_quaternion(x: float, y: float, z: float, w: float) -> tuple[float, float, float]:
    """Return REP-103 roll, pitch, yaw [rad] of an [x, y, z, w] quaternion.

    The scalar fast path of :func:`euler_from_quat`, for one sample per control step.
    """
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(min(1.0, max(-1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


# --- scalar [x, y, z, w] tuples --------------------------------------------------------------
QuatXyzw = tuple[float, float, float, float]
Vec3 = tuple[float, float, float]


def quat_xyzw_from_wxyz(q_wxyz) -> QuatXyzw:
    """Reorder a scalar-first (w, x, y, z) quaternion into (x, y, z, w)."""
    w, x, y, z = q_wxyz
    return (float(x), float(y), float(z), float(w))


def quat_wxyz_from_xyzw(q_xyzw) -> tuple[float, float, float, float]:
    """Reorder an (x, y, z, w) quaternion into scalar-first (w, x, y, z)."""
    x, y, z, w = q_xyzw
    return (float(w), float(x), float(y), float(z))


def quat_xyzw_multiply(a: QuatXyzw, b: QuatXyzw) -> QuatXyzw:
    """Hamilton product a * b of two (x, y, z, w) tuples (scalar :func:`quat_multiply`)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)


def quat_xyzw_conjugate(q: QuatXyzw) -> QuatXyzw:
    """Inverse of a unit (x, y, z, w) quaternion."""
    return (-q[0], -q[1], -q[2], q[3])


def quat_xyzw_normalize(q: QuatXyzw) -> QuatXyzw:
    """Return the unit (x, y, z, w) quaternion with w >= 0.

    ValueError for a zero or non-finite one.
    """
    n = math.sqrt(sum(c * c for c in q))
    if not (n > 0.0 and math.isfinite(n)):
        raise ValueError(f'cannot normalise quaternion {q}')
    s = 1.0 / n if q[3] >= 0.0 else -1.0 / n
    return (q[0] * s, q[1] * s, q[2] * s, q[3] * s)


def quat_xyzw_rotate(q: QuatXyzw, v) -> Vec3:
    """Rotate the vector v by the unit (x, y, z, w) quaternion q (q v q^-1)."""
    r = quat_xyzw_multiply(quat_xyzw_multiply(q, (v[0], v[1], v[2], 0.0)),
                           quat_xyzw_conjugate(q))
    return (r[0], r[1], r[2])


def quat_xyzw_from_rpy(roll_rad: float, pitch_rad: float, yaw_rad: float) -> QuatXyzw:
    """(x, y, z, w) of R = Rz(yaw) Ry(pitch) Rx(roll) (scalar :func:`quat_from_euler`)."""
    cr, sr = math.cos(roll_rad / 2.0), math.sin(roll_rad / 2.0)
    cp, sp = math.cos(pitch_rad / 2.0), math.sin(pitch_rad / 2.0)
    cy, sy = math.cos(yaw_rad / 2.0), math.sin(yaw_rad / 2.0)
    return (sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy)


def rpy_from_quat_xyzw(q: QuatXyzw) -> Vec3:
    """Return REP-103 roll, pitch, yaw [rad] of an (x, y, z, w) tuple.

    The inverse of :func:`quat_xyzw_from_rpy`; :func:`rpy_from_quaternion` with the
    tuple unpacked.
    """
    return rpy_from_quaternion(q[0], q[1], q[2], q[3])
