"""The compiled fast path of the simulator (numba; no ROS imports).

The same equations as :class:`agro_sim.dynamics.Dynamics` (the numpy reference, which the
tests hold this against), written per robot with scalar arithmetic and compiled once
(``cache=True``: the machine code is kept in ``__pycache__``, so later processes load it
instead of compiling). One call advances every robot of a batch by ``count`` physics steps,
including the IMU point's acceleration and the touchdown bookkeeping of
:class:`agro_sim.simulation.Simulation`, so Python runs once per call, not once per step.

Per step and robot: the rates and contact forces of the new state are computed once, for
the touchdown bookkeeping, and reused as the next step's first RK4 stage (the same
arithmetic on the same numbers, so results are bit for bit those of computing them
again); the arrays the inner loop passes around carry no reference count
(:func:`_unowned`), and a division has no zero check (``ERRORS``).

Packed arrays (column layouts below):
- ``Y`` (N, 29): the State: x_c, v_c, q, h_w, p, wheel_angle (integrated, 21), delta,
  delta_dot (prescribed by the servo, 8);
- ``CMD`` (N, 9): wheel mode, wheel setpoints (4), steering targets (4);
- ``BK`` (N, NBK): bookkeeping and the kinematics of the current state;
- ``RP`` (N, NRP): each robot's scalar parameters (a batch may hold robots with different
  inertias, motor and servo limits: the Monte Carlo's draws); ``SP`` (4, 3) steering axes,
  ``SIDE`` (4,), ``CHP`` (P, 5) body sample points (x, y, z in base_link, pad area or -1 for
  the chassis box's face area, part index into agro_sim.dynamics.PART_NAMES), ``BUMPS``
  (B, 3).
"""
from __future__ import annotations

import math

import numpy as np

try:
    import numba
    from numba import njit, prange
    from numba.extending import intrinsic
    from numba.np.arrayobj import populate_array
    HAVE_NUMBA = True
except ImportError:                                     # pragma: no cover
    HAVE_NUMBA = False
    numba = None
    prange = range

    def njit(*args, **kwargs):                          # noqa: D103
        if args and callable(args[0]):
            return args[0]
        return lambda f: f

    def intrinsic(f):                                   # noqa: D103
        return lambda arr: arr

# --- Y columns
XC, VC, Q, HW, P, WA, DL, DD = 0, 3, 6, 10, 13, 17, 21, 25
NY, NINT = 29, 21
# --- BK columns
HOLD, AIR, REL, TD, CT, ATT, RATE, FIRST, PEAK, MAXPEN, INC, CHC, VIMU, ACC, OM, WS, ROT, FB, \
    CLIPA, WF, BF, RETIRED = (0, 1, 2, 3, 4, 8, 10, 13, 14, 15, 16, 20, 21, 24, 27, 30, 34, 43,
                              46, 47, 51, 55)
NBK = 56
# --- RP entries
(R_MB, R_MW, R_MT, R_JB, R_CM, R_RW, R_JS, R_JD, R_IMU, R_TMAX, R_W0, R_SMIN, R_SMAX, R_SRATE,
 R_SACC, R_K, R_C, R_RAMP, R_MU, R_FD, R_KV, R_SG, R_LH, R_LX, R_HASL, R_REACH, R_TOP, R_PAD,
 R_PADP, R_CHA, R_CHZ, R_CHH, R_G, R_DT, R_NEWTON, R_CAP, R_CHA2, R_CHA3, R_CHZT) = (
    0, 1, 2, 3, 6, 7, 8, 9, 10, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28,
    29, 30, 31, 32, 40, 41, 42, 44, 45, 46, 47, 48, 49, 50)
NRP = 51
# --- body parts (CHP column 4, agro_sim.dynamics.PART_NAMES) and the bookkeeping's peak forces
NPART = 4
SIN120 = math.sqrt(3.0) / 2.0
# --- GEO scratch (per robot): the mass geometry of the last steering seen
G_D, G_DD, G_AX, G_RC, G_RCD, G_RHO, G_RHOD, G_J, G_HS, G_JI, G_OK = (
    0, 4, 8, 20, 23, 26, 38, 50, 59, 62, 71)
NGEO = 72
# --- work (per robot scratch of _robot): geometry cache, RK4 stages, steering, rates, forces
(W_G, W_Y0, W_YS, W_INC, W_K, W_D0, W_DD0, W_DL, W_DD, W_SACC, W_ROT, W_OM, W_WS, W_ACC,
 W_PENS) = (0, 72, 93, 114, 135, 156, 160, 164, 168, 172, 176, 185, 188, 192, 202)
NPENS = 13            # wheel penetrations (4), body flag, wheel forces (4), part forces (4)
NWORK = W_PENS + NPENS
MODE_VELOCITY_F = 1.0
FASTMATH = False
"""No fast-math: measured no faster here, slower to compile, and it moves results off the
numpy reference by 10x more rounding."""
ERRORS = 'numpy'
"""Numba's error model: a division by zero gives inf/NaN (as in numpy) instead of a check and
a ZeroDivisionError branch at every division; no division here has a zero divisor on a valid
state, and the checks cost about 10% of a flight step (measured, the landing the same)."""


@intrinsic
def _unowned(typingctx, arr):
    """Return a view of ``arr`` that carries no reference count (numba extension, no C).

    Numba counts the references of an array it got from Python with an atomic increment and
    decrement each time the array is passed on or sliced; in the kernel's inner loop that
    was most of a step (perf: 75% of the serial kernel's time in NRT_incref/NRT_decref).
    Numba's parallel loops pass such views to their threads already. The caller keeps the
    owner alive while the view is in use (the kernel's arguments and its work block).
    """
    def codegen(context, builder, sig, args):
        src = context.make_array(sig.args[0])(context, builder, value=args[0])
        dst = context.make_array(sig.return_type)(context, builder)
        populate_array(dst, data=src.data, shape=src.shape, strides=src.strides,
                       itemsize=src.itemsize, meminfo=None)
        return dst._getvalue()
    return arr(arr), codegen


@njit(cache=True, fastmath=FASTMATH, error_model=ERRORS)
def _cross(ax, ay, az, bx, by, bz):
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@njit(cache=True, fastmath=FASTMATH, error_model=ERRORS)
def _add_force(acc, fx, fy, fz, rx, ry, rz):
    """Add a force (fx, fy, fz) [N] to the base's net force acc[0:3] and moment acc[3:6].

    It acts at the lever (rx, ry, rz) [m] from the centre of mass.
    """
    acc[0] += fx
    acc[1] += fy
    acc[2] += fz
    mx, my, mz = _cross(rx, ry, rz, fx, fy, fz)
    acc[3] += mx
    acc[4] += my
    acc[5] += mz


@njit(cache=True, fastmath=FASTMATH, error_model=ERRORS, inline='always')
def _geometry(delta, ddot, g, RP, SP, SIDE):
    """Return axles, CoM offsets, system inertia, steering momentum and the rate matrix inverse.

    For steering (delta, ddot); kept in g, recomputed only when the steering changed (the
    check is inlined into the caller, the recompute is a call).
    """
    if g[G_OK] == 1.0:
        same = True
        for w in range(4):
            if g[G_D + w] != delta[w] or g[G_DD + w] != ddot[w]:
                same = False
                break
        if same:
            return
    _mass_geometry(delta, ddot, g, RP, SP, SIDE)


@njit(cache=True, fastmath=FASTMATH, error_model=ERRORS)
def _mass_geometry(delta, ddot, g, RP, SP, SIDE):
    """Recompute the mass geometry of steering (delta, ddot) into g (see :func:`_geometry`)."""
    mb, mw, mt = RP[R_MB], RP[R_MW], RP[R_MT]
    cm, js, jd = RP[R_CM], RP[R_JS], RP[R_JD]
    mu = mw / mt
    rcx = rcy = rcz = 0.0
    rdx = rdy = 0.0
    # xx, yy, zz, xy, xz, yz of sum n n^T (scalars: no allocation per recompute)
    nn0 = nn1 = nn2 = nn3 = nn4 = nn5 = 0.0
    for w in range(4):
        s, c = math.sin(delta[w]), math.cos(delta[w])
        g[G_D + w] = delta[w]
        g[G_DD + w] = ddot[w]
        g[G_AX + 3 * w] = -s
        g[G_AX + 3 * w + 1] = c
        g[G_AX + 3 * w + 2] = 0.0
        sc = SIDE[w] * cm
        rx = SP[w, 0] + sc * (-s)
        ry = SP[w, 1] + sc * c
        rz = SP[w, 2]
        dx = sc * (-c) * ddot[w]
        dy = sc * (-s) * ddot[w]
        g[G_RHO + 3 * w] = rx
        g[G_RHO + 3 * w + 1] = ry
        g[G_RHO + 3 * w + 2] = rz
        g[G_RHOD + 3 * w] = dx
        g[G_RHOD + 3 * w + 1] = dy
        g[G_RHOD + 3 * w + 2] = 0.0
        rcx += rx
        rcy += ry
        rcz += rz
        rdx += dx
        rdy += dy
        nn0 += s * s
        nn1 += c * c
        nn3 += -s * c
    rcx *= mu
    rcy *= mu
    rcz *= mu
    rdx *= mu
    rdy *= mu
    g[G_RC], g[G_RC + 1], g[G_RC + 2] = rcx, rcy, rcz
    g[G_RCD], g[G_RCD + 1], g[G_RCD + 2] = rdx, rdy, 0.0
    # rho relative to the system CoM
    sxx = syy = szz = sxy = sxz = syz = 0.0
    hx = hy = hz = 0.0
    for w in range(4):
        rx = g[G_RHO + 3 * w] - rcx
        ry = g[G_RHO + 3 * w + 1] - rcy
        rz = g[G_RHO + 3 * w + 2] - rcz
        dx = g[G_RHOD + 3 * w] - rdx
        dy = g[G_RHOD + 3 * w + 1] - rdy
        dz = 0.0
        g[G_RHO + 3 * w], g[G_RHO + 3 * w + 1], g[G_RHO + 3 * w + 2] = rx, ry, rz
        g[G_RHOD + 3 * w], g[G_RHOD + 3 * w + 1], g[G_RHOD + 3 * w + 2] = dx, dy, dz
        sxx += rx * rx
        syy += ry * ry
        szz += rz * rz
        sxy += rx * ry
        sxz += rx * rz
        syz += ry * rz
        cx, cy, cz = _cross(rx, ry, rz, dx, dy, dz)
        hx += cx
        hy += cy
        hz += cz
    rsq = sxx + syy + szz
    csq = rcx * rcx + rcy * rcy + rcz * rcz
    bx, by, bz = _cross(rcx, rcy, rcz, rdx, rdy, 0.0)
    jb0, jb1, jb2 = RP[R_JB], RP[R_JB + 1], RP[R_JB + 2]
    j0 = jb0 + mb * (csq - rcx * rcx) + mw * (rsq - sxx) + jd * (4.0 - nn0) + js * nn0
    j4 = jb1 + mb * (csq - rcy * rcy) + mw * (rsq - syy) + jd * (4.0 - nn1) + js * nn1
    j8 = jb2 + mb * (csq - rcz * rcz) + mw * (rsq - szz) + jd * (4.0 - nn2) + js * nn2
    j1 = j3 = -mb * rcx * rcy - mw * sxy - jd * nn3 + js * nn3
    j2 = j6 = -mb * rcx * rcz - mw * sxz - jd * nn4 + js * nn4
    j5 = j7 = -mb * rcy * rcz - mw * syz - jd * nn5 + js * nn5
    g[G_J], g[G_J + 1], g[G_J + 2] = j0, j1, j2
    g[G_J + 3], g[G_J + 4], g[G_J + 5] = j3, j4, j5
    g[G_J + 6], g[G_J + 7], g[G_J + 8] = j6, j7, j8
    g[G_HS] = mb * bx + mw * hx
    g[G_HS + 1] = mb * by + mw * hy
    sdd = 0.0
    for w in range(4):
        sdd += ddot[w]
    g[G_HS + 2] = mb * bz + mw * hz + jd * sdd
    # inverse of A = J_sys - J_spin sum n n^T
    a00 = j0 - js * nn0
    a11 = j4 - js * nn1
    a22 = j8 - js * nn2
    a01 = j1 - js * nn3
    a02 = j2 - js * nn4
    a12 = j5 - js * nn5
    c00 = a11 * a22 - a12 * a12
    c01 = a12 * a02 - a01 * a22
    c02 = a01 * a12 - a11 * a02
    c11 = a00 * a22 - a02 * a02
    c12 = a01 * a02 - a00 * a12
    c22 = a00 * a11 - a01 * a01
    det = a00 * c00 + a01 * c01 + a02 * c02
    g[G_JI], g[G_JI + 1], g[G_JI + 2] = c00 / det, c01 / det, c02 / det
    g[G_JI + 3], g[G_JI + 4], g[G_JI + 5] = c01 / det, c11 / det, c12 / det
    g[G_JI + 6], g[G_JI + 7], g[G_JI + 8] = c02 / det, c12 / det, c22 / det
    g[G_OK] = 1.0


@njit(cache=True, fastmath=FASTMATH, error_model=ERRORS, inline='always')
def _kinematics(y, g, RP, rot, om, ws):
    """Rotation matrix (row-major, 9), body rate and wheel speeds of state y."""
    x, yq, z, w = y[Q], y[Q + 1], y[Q + 2], y[Q + 3]
    xx, yy, zz = x * x, yq * yq, z * z
    xy, xz, yz = x * yq, x * z, yq * z
    wx, wy, wz = w * x, w * yq, w * z
    rot[0] = 1 - 2 * (yy + zz)
    rot[1] = 2 * (xy - wz)
    rot[2] = 2 * (xz + wy)
    rot[3] = 2 * (xy + wz)
    rot[4] = 1 - 2 * (xx + zz)
    rot[5] = 2 * (yz - wx)
    rot[6] = 2 * (xz - wy)
    rot[7] = 2 * (yz + wx)
    rot[8] = 1 - 2 * (xx + yy)
    hwx, hwy, hwz = y[HW], y[HW + 1], y[HW + 2]
    rx = rot[0] * hwx + rot[3] * hwy + rot[6] * hwz - g[G_HS]
    ry = rot[1] * hwx + rot[4] * hwy + rot[7] * hwz - g[G_HS + 1]
    rz = rot[2] * hwx + rot[5] * hwy + rot[8] * hwz - g[G_HS + 2]
    for k in range(4):
        pk = y[P + k]
        rx -= g[G_AX + 3 * k] * pk
        ry -= g[G_AX + 3 * k + 1] * pk
        rz -= g[G_AX + 3 * k + 2] * pk
    om[0] = g[G_JI] * rx + g[G_JI + 1] * ry + g[G_JI + 2] * rz
    om[1] = g[G_JI + 3] * rx + g[G_JI + 4] * ry + g[G_JI + 5] * rz
    om[2] = g[G_JI + 6] * rx + g[G_JI + 7] * ry + g[G_JI + 8] * rz
    js = RP[R_JS]
    for k in range(4):
        ws[k] = y[P + k] / js - (g[G_AX + 3 * k] * om[0] + g[G_AX + 3 * k + 1] * om[1]
                                 + g[G_AX + 3 * k + 2] * om[2])


@njit(cache=True, fastmath=FASTMATH, error_model=ERRORS)
def _bump(x, BUMPS):
    h = 0.0
    slope = 0.0
    for b in range(BUMPS.shape[0]):
        start, length, height = BUMPS[b, 0], BUMPS[b, 1], BUMPS[b, 2]
        phase = (x - start) / length
        if phase >= 0.0 and phase <= 1.0:
            arg = 2.0 * math.pi * phase
            h += 0.5 * height * (1.0 - math.cos(arg))
            slope += height * math.pi / length * math.sin(arg)
    return h, slope


@njit(cache=True, fastmath=FASTMATH, error_model=ERRORS)
def _height(x, RP, BUMPS):
    if RP[R_HASL] > 0.5 and x < RP[R_LX]:
        return RP[R_LH]
    h, _ = _bump(x, BUMPS)
    return h


@njit(cache=True, fastmath=FASTMATH, error_model=ERRORS)
def _foam_stress(e, RP):
    """Return the loading stress and slope of the pad's foam law (terrain.foam_stress)."""
    modulus, plateau = RP[R_PADP + 1], RP[R_PADP + 2]
    dens, expo = RP[R_PADP + 3], RP[R_PADP + 4]
    if e < 0.0:
        e = 0.0
    ec = min(e, RP[R_CAP])
    ex = math.exp(-modulus * ec / plateau)
    r = ec / (1.0 - ec)
    rn = r ** expo
    sig = plateau * (1.0 - ex) + dens * rn
    slope = modulus * ex
    if r > 0.0:
        slope += dens * expo * (rn / max(r, 1e-300)) / (1.0 - ec) ** 2
    return sig + slope * (e - ec), slope


@njit(cache=True, fastmath=FASTMATH, error_model=ERRORS)
def _foam_wheel(x, RP):
    thick, w = RP[R_PADP], RP[R_PADP + 7]
    r = RP[R_RW]
    sig, dsig = _foam_stress(x / thick, RP)
    xr = min(max(x, 0.0), r)
    root = math.sqrt(max(2.0 * r * xr - xr * xr, 0.0))
    area = 2.0 * w * root
    darea = 2.0 * w * (r - xr) / max(root, 1e-12) if x < r else 0.0
    return sig * area, dsig / thick * area + sig * darea


@njit(cache=True, fastmath=FASTMATH, error_model=ERRORS)
def _hyst(rate, RP):
    ur = RP[R_PADP + 5]
    return 0.5 * (1.0 + ur) + 0.5 * (1.0 - ur) * math.tanh(rate / RP[R_PADP + 6])


@njit(cache=True, fastmath=FASTMATH, error_model=ERRORS)
def _normal_force(pen, vn, law, surface, area, RP):
    """Return the normal force of one contact (Dynamics._contact_force): law 0 wheel, 1 body.

    ``area`` is a body point's share of the surface pressing into a pad.
    """
    if pen <= 0.0:
        return 0.0
    if RP[R_PAD] > 0.5 and surface:
        rate = -vn
        if law == 1:
            sig, _ = _foam_stress(pen / RP[R_PADP], RP)
            return max(sig * area * _hyst(rate, RP), 0.0)
        kt = RP[R_K]
        x = pen
        for _ in range(int(RP[R_NEWTON])):
            f, df = _foam_wheel(x, RP)
            x = min(max(x - (f - kt * (pen - x)) / (df + kt), 0.0), pen)
        f, df = _foam_wheel(x, RP)
        rate_f = rate * kt / (kt + df)
        damp = RP[R_C] * min(max((pen - x) / RP[R_RAMP], 0.0), 1.0)
        return max(f * _hyst(rate_f, RP) + damp * (rate - rate_f), 0.0)
    damping = RP[R_C] * min(max(pen / RP[R_RAMP], 0.0), 1.0)
    return max(RP[R_K] * pen - damping * vn, 0.0)


@njit(cache=True, fastmath=FASTMATH, error_model=ERRORS)
def _contact_force(pen, vpx, vpy, vpz, nx, ny, nz, law, surface, area, RP):
    vn = vpx * nx + vpy * ny + vpz * nz
    fn = _normal_force(pen, vn, law, surface, area, RP)
    tx, ty, tz = vpx - vn * nx, vpy - vn * ny, vpz - vn * nz
    speed = math.sqrt(tx * tx + ty * ty + tz * tz)
    coeff = min(RP[R_FD], RP[R_MU] * fn / max(speed, 1e-9))
    return fn * nx - coeff * tx, fn * ny - coeff * ty, fn * nz - coeff * tz


@njit(cache=True, fastmath=FASTMATH, error_model=ERRORS)
def _wheel_point(px, py, pz, nz, RP, BUMPS):
    """Penetration of a rim point below the floor, the ledge top or a bump (along nz)."""
    return (_height(px, RP, BUMPS) - pz) * nz


@njit(cache=True, fastmath=FASTMATH, error_model=ERRORS)
def _contacts(y, ddot, g, rot, om, ws, RP, CHP, BUMPS, acc, pens):
    """Compute the wheel and body contacts of state y.

    Writes the wheel penetrations to pens[0:4], 'a body point touches' to pens[4], each
    wheel's contact force magnitude to pens[5:9] and each body part's to pens[9:9 + NPART],
    and adds the contact force sum (acc[0:3]), its moment about the CoM (acc[3:6]) and the
    rotor torques (acc[6:10]).

    A wheel is a disc: its rim's lowest point along the ground normal (or the ledge's edge
    line when that is deeper) and two more rim points 120 deg either side of it, which
    touch only when the disc lies (nearly) flat; flat, the lowest direction is the module's
    rolling direction.
    """
    r = RP[R_RW]
    xcx, xcy, xcz = y[XC], y[XC + 1], y[XC + 2]
    has_ledge = RP[R_HASL] > 0.5
    lx, lh = RP[R_LX], RP[R_LH]
    omw0 = rot[0] * om[0] + rot[1] * om[1] + rot[2] * om[2]
    omw1 = rot[3] * om[0] + rot[4] * om[1] + rot[5] * om[2]
    omw2 = rot[6] * om[0] + rot[7] * om[1] + rot[8] * om[2]
    for j in range(5, 9 + NPART):
        pens[j] = 0.0
    for w in range(4):
        rbx, rby, rbz = g[G_RHO + 3 * w], g[G_RHO + 3 * w + 1], g[G_RHO + 3 * w + 2]
        cz = xcz + rot[6] * rbx + rot[7] * rby + rot[8] * rbz
        if cz - r > RP[R_TOP]:
            # the whole rim is above the highest ground: no contact (any negative
            # penetration reads the same to the bookkeeping)
            pens[w] = -1.0
            continue
        cx = xcx + rot[0] * rbx + rot[1] * rby + rot[2] * rbz
        cy = xcy + rot[3] * rbx + rot[4] * rby + rot[5] * rbz
        abx, aby, abz = g[G_AX + 3 * w], g[G_AX + 3 * w + 1], g[G_AX + 3 * w + 2]
        ax = rot[0] * abx + rot[1] * aby + rot[2] * abz
        ay = rot[3] * abx + rot[4] * aby + rot[5] * abz
        az = rot[6] * abx + rot[7] * aby + rot[8] * abz
        _, slope = _bump(cx, BUMPS)
        nrm = math.sqrt(slope * slope + 1.0)
        nx, ny, nz = -slope / nrm, 0.0, 1.0 / nrm
        na = nx * ax + ny * ay + nz * az
        dx, dy, dz = -(nx - na * ax), -(ny - na * ay), -(nz - na * az)
        dn = math.sqrt(dx * dx + dy * dy + dz * dz)
        if dn > 1e-6:
            dx, dy, dz = dx / dn, dy / dn, dz / dn
        else:
            # lying flat: every rim point is as low; take the rolling direction
            # (axle x z_base), which lies in the disc
            fx_b, fy_b = aby, -abx      # (cos delta, sin delta, 0): the rolling direction
            dx = rot[0] * fx_b + rot[1] * fy_b
            dy = rot[3] * fx_b + rot[4] * fy_b
            dz = rot[6] * fx_b + rot[7] * fy_b
        px, py, pz = cx + r * dx, cy + r * dy, cz + r * dz
        pen = _wheel_point(px, py, pz, nz, RP, BUMPS)
        surface = True
        if has_ledge:
            if abs(ay) > 0.3:
                ys = cy - (ax * (lx - cx) + az * (lh - cz)) / ay
                ddx, ddy, ddz = cx - lx, cy - ys, cz - lh
                dist = math.sqrt(ddx * ddx + ddy * ddy + ddz * ddz)
                if ddz > 0.0 and dist > 1e-9:
                    pen_c = r - dist
                    if pen_c > pen:
                        pen = pen_c
                        px, py, pz = lx, ys, lh
                        dd = max(dist, 1e-9)
                        nx, ny, nz = ddx / dd, ddy / dd, ddz / dd
                        surface = False
        # the two other rim points of the disc's tripod (120 deg either side)
        ex, ey, ez = _cross(ax, ay, az, dx, dy, dz)
        q1x = cx + r * (-0.5 * dx + SIN120 * ex)
        q1y = cy + r * (-0.5 * dy + SIN120 * ey)
        q1z = cz + r * (-0.5 * dz + SIN120 * ez)
        q2x = cx + r * (-0.5 * dx - SIN120 * ex)
        q2y = cy + r * (-0.5 * dy - SIN120 * ey)
        q2z = cz + r * (-0.5 * dz - SIN120 * ez)
        gz = 1.0 / nrm
        pen1 = _wheel_point(q1x, q1y, q1z, gz, RP, BUMPS)
        pen2 = _wheel_point(q2x, q2y, q2z, gz, RP, BUMPS)
        pens[w] = max(pen, max(pen1, pen2))
        if pens[w] <= 0.0:
            continue
        # velocity of the wheel centre and the rotor's rate (world)
        swx, swy, swz = rot[2] * ddot[w], rot[5] * ddot[w], rot[8] * ddot[w]
        rwx = omw0 + swx + ws[w] * ax
        rwy = omw1 + swy + ws[w] * ay
        rwz = omw2 + swz + ws[w] * az
        ox, oy, oz = _cross(om[0], om[1], om[2], rbx, rby, rbz)
        ox += g[G_RHOD + 3 * w]
        oy += g[G_RHOD + 3 * w + 1]
        oz += g[G_RHOD + 3 * w + 2]
        vcx = y[VC] + rot[0] * ox + rot[1] * oy + rot[2] * oz
        vcy = y[VC + 1] + rot[3] * ox + rot[4] * oy + rot[5] * oz
        vcz = y[VC + 2] + rot[6] * ox + rot[7] * oy + rot[8] * oz
        sfx = sfy = sfz = 0.0
        for j in range(3):
            if j == 0:
                pj, qx_, qy_, qz_ = pen, px, py, pz
                mx, my, mz, srf = nx, ny, nz, surface
            elif j == 1:
                pj, qx_, qy_, qz_ = pen1, q1x, q1y, q1z
                mx, my, mz, srf = -slope / nrm, 0.0, gz, True
            else:
                pj, qx_, qy_, qz_ = pen2, q2x, q2y, q2z
                mx, my, mz, srf = -slope / nrm, 0.0, gz, True
            if pj <= 0.0:
                continue
            # velocity of the tyre material at the contact point
            lvx, lvy, lvz = qx_ - cx, qy_ - cy, qz_ - cz
            qx, qy, qz = _cross(rwx, rwy, rwz, lvx, lvy, lvz)
            fx, fy, fz = _contact_force(pj, vcx + qx, vcy + qy, vcz + qz, mx, my, mz, 0,
                                        srf, 0.0, RP)
            tx, ty, tz = _cross(lvx, lvy, lvz, fx, fy, fz)
            acc[6 + w] += tx * ax + ty * ay + tz * az
            _add_force(acc, fx, fy, fz, qx_ - xcx, qy_ - xcy, qz_ - xcz)
            sfx += fx
            sfy += fy
            sfz += fz
        pens[5 + w] = math.sqrt(sfx * sfx + sfy * sfy + sfz * sfz)
    # the body: chassis box, steering modules, tail pillar, handle (CHP rows)
    rcx, rcy, rcz = g[G_RC], g[G_RC + 1], g[G_RC + 2]
    rdx, rdy, rdz = g[G_RCD], g[G_RCD + 1], g[G_RCD + 2]
    bvx = y[VC] - (rot[0] * rdx + rot[1] * rdy + rot[2] * rdz)
    bvy = y[VC + 1] - (rot[3] * rdx + rot[4] * rdy + rot[5] * rdz)
    bvz = y[VC + 2] - (rot[6] * rdx + rot[7] * rdy + rot[8] * rdz)
    chassis = False
    npts = CHP.shape[0]
    nextra = 3 if has_ledge else 0
    hxc, hyc, czb, czt = RP[R_CHH], RP[R_CHH + 1], RP[R_CHZ], RP[R_CHZT]
    # the pad area of a box point: a ninth of the face that looks most down
    uxz, uyz, uzz = abs(rot[6]), abs(rot[7]), abs(rot[8])
    if uzz >= uxz and uzz >= uyz:
        box_area = RP[R_CHA]
    elif uyz >= uxz:
        box_area = RP[R_CHA2]
    else:
        box_area = RP[R_CHA3]
    for k in range(npts + nextra):
        nx, ny, nz = 0.0, 0.0, 1.0
        surface = True
        part = 0
        area = box_area
        if k < npts:
            ex, ey, ez = CHP[k, 0] - rcx, CHP[k, 1] - rcy, CHP[k, 2] - rcz
            pz = xcz + rot[6] * ex + rot[7] * ey + rot[8] * ez
            if pz > RP[R_TOP]:
                continue      # above the highest ground: no contact, as for the wheels
            px = xcx + rot[0] * ex + rot[1] * ey + rot[2] * ez
            pen = _height(px, RP, BUMPS) - pz
            if pen <= 0.0:
                continue
            py = xcy + rot[3] * ex + rot[4] * ey + rot[5] * ez
            part = int(CHP[k, 4])
            if CHP[k, 3] >= 0.0:
                area = CHP[k, 3]
        else:
            # the ledge's edge line inside the chassis box (three points across its
            # width): pushed out through the nearest face
            px, py, pz = lx, xcy + (k - npts - 1) * hyc, lh
            ex, ey, ez = px - xcx, py - xcy, pz - xcz
            cbx = rot[0] * ex + rot[3] * ey + rot[6] * ez + rcx
            cby = rot[1] * ex + rot[4] * ey + rot[7] * ez + rcy
            cbz = rot[2] * ex + rot[5] * ey + rot[8] * ez + rcz
            if not (abs(cbx) <= hxc and abs(cby) <= hyc + 1e-9 and czb < cbz < czt):
                continue
            pen = cbz - czb
            nx, ny, nz = rot[2], rot[5], rot[8]
            if czt - cbz < pen:
                pen = czt - cbz
                nx, ny, nz = -rot[2], -rot[5], -rot[8]
            if hxc - cbx < pen:
                pen = hxc - cbx
                nx, ny, nz = -rot[0], -rot[3], -rot[6]
            if hxc + cbx < pen:
                pen = hxc + cbx
                nx, ny, nz = rot[0], rot[3], rot[6]
            if hyc - cby < pen:
                pen = hyc - cby
                nx, ny, nz = -rot[1], -rot[4], -rot[7]
            if hyc + cby < pen:
                pen = hyc + cby
                nx, ny, nz = rot[1], rot[4], rot[7]
            if pen <= 0.0:
                continue
            surface = False
        chassis = True
        qx, qy, qz = _cross(omw0, omw1, omw2, px - xcx, py - xcy, pz - xcz)
        fx, fy, fz = _contact_force(pen, bvx + qx, bvy + qy, bvz + qz, nx, ny, nz, 1,
                                    surface, area, RP)
        _add_force(acc, fx, fy, fz, px - xcx, py - xcy, pz - xcz)
        pens[9 + part] += math.sqrt(fx * fx + fy * fy + fz * fz)
    pens[4] = 1.0 if chassis else 0.0


@njit(cache=True, fastmath=FASTMATH, error_model=ERRORS, inline='always')
def _may_touch(y, RP):
    return y[XC + 2] - RP[R_REACH] <= RP[R_TOP]


@njit(cache=True, fastmath=FASTMATH, error_model=ERRORS)
def _motor(mode, sp, speed, RP):
    tmax, w0 = RP[R_TMAX], RP[R_W0]
    tau = RP[R_KV] * (sp - speed) if mode == MODE_VELOCITY_F else sp
    tau = min(max(tau, -tmax), tmax)
    if tau * speed > 0.0:
        avail = tmax * min(max(1.0 - abs(speed) / w0, 0.0), 1.0)
        tau = min(max(tau, -avail), avail)
    return tau


@njit(cache=True, fastmath=FASTMATH, error_model=ERRORS, inline='always')
def _rates(y, delta, ddot, touch, g, RP, SP, SIDE, CHP, BUMPS, rot, om, ws, acc, pens):
    """Kinematics (rot, om, ws) and contact forces (acc, pens) of state y with steering delta."""
    _geometry(delta, ddot, g, RP, SP, SIDE)
    _kinematics(y, g, RP, rot, om, ws)
    for i in range(10):
        acc[i] = 0.0
    if touch:
        _contacts(y, ddot, g, rot, om, ws, RP, CHP, BUMPS, acc, pens)
    else:
        for w in range(4):
            pens[w] = -1.0
        for j in range(4, NPENS):
            pens[j] = 0.0


@njit(cache=True, fastmath=FASTMATH, error_model=ERRORS, inline='always')
def _deriv(y, cmd, RP, k, om, ws, acc):
    """Write the time derivative k of state y from its rates and contact forces (_rates)."""
    mt = RP[R_MT]
    k[XC], k[XC + 1], k[XC + 2] = y[VC], y[VC + 1], y[VC + 2]
    k[VC] = acc[0] / mt
    k[VC + 1] = acc[1] / mt
    k[VC + 2] = -RP[R_G] + acc[2] / mt
    qx, qy, qz, qw = y[Q], y[Q + 1], y[Q + 2], y[Q + 3]
    bx, by, bz = om[0], om[1], om[2]
    k[Q] = 0.5 * (qw * bx + qy * bz - qz * by)
    k[Q + 1] = 0.5 * (qw * by - qx * bz + qz * bx)
    k[Q + 2] = 0.5 * (qw * bz + qx * by - qy * bx)
    k[Q + 3] = 0.5 * (-qx * bx - qy * by - qz * bz)
    k[HW], k[HW + 1], k[HW + 2] = acc[3], acc[4], acc[5]
    for w in range(4):
        k[P + w] = _motor(cmd[0], cmd[1 + w], ws[w], RP) + acc[6 + w]
        k[WA + w] = ws[w]


@njit(cache=True, fastmath=FASTMATH, error_model=ERRORS, inline='always')
def _servo(delta, ddot, target, dt, RP, out):
    """Steering acceleration of the servos (Dynamics.servo_acceleration)."""
    amax, rmax, gain = RP[R_SACC], RP[R_SRATE], RP[R_SG]
    for w in range(4):
        tg = min(max(target[w], RP[R_SMIN]), RP[R_SMAX])
        err = tg - delta[w]
        brake = math.sqrt(2.0 * amax * abs(err))
        mag = min(min(brake, rmax), gain * abs(err))
        rate = mag if err > 0 else (-mag if err < 0 else 0.0)
        a = (rate - ddot[w]) / dt
        out[w] = min(max(a, -amax), amax)


@njit(cache=True, fastmath=FASTMATH, error_model=ERRORS, inline='always')
def _stage(y0, k, scale, tau, d0, dd0, acc, ys, delta, ddot):
    for i in range(NINT):
        ys[i] = y0[i] + scale * k[i]
    n = math.sqrt(ys[Q] ** 2 + ys[Q + 1] ** 2 + ys[Q + 2] ** 2 + ys[Q + 3] ** 2)
    for i in range(4):
        ys[Q + i] /= n
    for w in range(4):
        delta[w] = d0[w] + dd0[w] * tau + 0.5 * acc[w] * tau * tau
        ddot[w] = dd0[w] + acc[w] * tau


@njit(cache=True, fastmath=FASTMATH, error_model=ERRORS)
def _robot(i, Y, CMD, BK, RPS, SP, SIDE, CHP, BUMPS, step0, count, trace, work):
    """Advance robot i by count steps (the per-robot body of :func:`advance`).

    ``work`` (NWORK,) is scratch (its contents on entry do not matter); the caller keeps it
    alive. ``RPS`` holds every robot's parameter row; a robot whose ``BK[i, RETIRED]`` is set
    is not stepped at all (its state and bookkeeping stay as they are).
    """
    bk = BK[i]
    if bk[RETIRED] > 0.5:
        return
    work = _unowned(work)
    RP = RPS[i]
    dt = RP[R_DT]
    gacc = RP[R_G]
    g = work[W_G:W_G + NGEO]
    g[G_OK] = 0.0
    y0 = work[W_Y0:W_Y0 + NINT]
    ys = work[W_YS:W_YS + NINT]
    inc = work[W_INC:W_INC + NINT]
    k = work[W_K:W_K + NINT]
    d0 = work[W_D0:W_D0 + 4]
    dd0 = work[W_DD0:W_DD0 + 4]
    delta = work[W_DL:W_DL + 4]
    ddot = work[W_DD:W_DD + 4]
    sacc = work[W_SACC:W_SACC + 4]
    rot = work[W_ROT:W_ROT + 9]
    om = work[W_OM:W_OM + 3]
    ws = work[W_WS:W_WS + 4]
    acc = work[W_ACC:W_ACC + 10]
    pens = work[W_PENS:W_PENS + NPENS]
    cmd = CMD[i]
    row = Y[i]
    imu = (RP[R_IMU], RP[R_IMU + 1], RP[R_IMU + 2])
    fresh = False        # rot, om, ws, acc, pens hold the rates and forces of row
    for s in range(count):
        n_before = step0 + s
        t = (n_before + 1) * dt
        frozen = n_before * dt + 0.5 * dt < bk[HOLD]
        q_old0, q_old1, q_old2, q_old3 = row[Q], row[Q + 1], row[Q + 2], row[Q + 3]
        om_old0, om_old1, om_old2 = bk[OM], bk[OM + 1], bk[OM + 2]
        if frozen:
            bk[ACC] = bk[ACC + 1] = bk[ACC + 2] = 0.0
        else:
            touch = _may_touch(row, RP)
            for w in range(4):
                d0[w] = row[DL + w]
                dd0[w] = row[DD + w]
            _servo(d0, dd0, cmd[5:9], dt, RP, sacc)
            for j in range(NINT):
                y0[j] = row[j]
                inc[j] = 0.0
            # k1 at the step's start: the rates and forces of this state are those the last
            # step's bookkeeping computed (the same arithmetic on the same numbers)
            if not fresh:
                _rates(y0, d0, dd0, touch, g, RP, SP, SIDE, CHP, BUMPS, rot, om, ws, acc, pens)
            _deriv(y0, cmd, RP, k, om, ws, acc)
            for j in range(NINT):
                inc[j] += k[j]
            for st in range(3):               # k2, k3 at the midpoint, k4 at the end
                h = 0.5 * dt if st < 2 else dt
                _stage(y0, k, h, h, d0, dd0, sacc, ys, delta, ddot)
                _rates(ys, delta, ddot, touch, g, RP, SP, SIDE, CHP, BUMPS, rot, om, ws, acc,
                       pens)
                _deriv(ys, cmd, RP, k, om, ws, acc)
                if st < 2:
                    for j in range(NINT):
                        inc[j] += 2.0 * k[j]
                else:
                    for j in range(NINT):
                        inc[j] = (inc[j] + k[j]) * (dt / 6.0)
            _stage(y0, inc, 1.0, dt, d0, dd0, sacc, ys, delta, ddot)
            for j in range(NINT):
                row[j] = ys[j]
            smin, smax = RP[R_SMIN], RP[R_SMAX]
            for w in range(4):
                dl = min(max(delta[w], smin), smax)
                dd = ddot[w]
                if dl <= smin or dl >= smax:
                    dd = 0.0
                tg = min(max(cmd[5 + w], smin), smax)
                if abs(dl - tg) < 1e-6 and abs(dd) < 1e-4:
                    dl = tg
                    dd = 0.0
                row[DL + w] = dl
                row[DD + w] = dd
        # kinematics of the new state, the IMU point's velocity and acceleration
        for w in range(4):
            delta[w] = row[DL + w]
            ddot[w] = row[DD + w]
        touch = _may_touch(row, RP)
        _rates(row, delta, ddot, touch, g, RP, SP, SIDE, CHP, BUMPS, rot, om, ws, acc, pens)
        fresh = True
        ex, ey, ez = imu[0] - g[G_RC], imu[1] - g[G_RC + 1], imu[2] - g[G_RC + 2]
        cx, cy, cz = _cross(om[0], om[1], om[2], ex, ey, ez)
        cx -= g[G_RCD]
        cy -= g[G_RCD + 1]
        cz -= g[G_RCD + 2]
        vx = row[VC] + rot[0] * cx + rot[1] * cy + rot[2] * cz
        vy = row[VC + 1] + rot[3] * cx + rot[4] * cy + rot[5] * cz
        vz = row[VC + 2] + rot[6] * cx + rot[7] * cy + rot[8] * cz
        if not frozen:
            bk[ACC] = (vx - bk[VIMU]) / dt
            bk[ACC + 1] = (vy - bk[VIMU + 1]) / dt
            bk[ACC + 2] = (vz - bk[VIMU + 2]) / dt
            bk[VIMU], bk[VIMU + 1], bk[VIMU + 2] = vx, vy, vz
        for j in range(3):
            bk[OM + j] = om[j]
        for w in range(4):
            bk[WS + w] = ws[w]
        for j in range(9):
            bk[ROT + j] = rot[j]
        fwx, fwy, fwz = bk[ACC], bk[ACC + 1], bk[ACC + 2] + gacc
        fbx = rot[0] * fwx + rot[3] * fwy + rot[6] * fwz
        fby = rot[1] * fwx + rot[4] * fwy + rot[7] * fwz
        fbz = rot[2] * fwx + rot[5] * fwy + rot[8] * fwz
        bk[FB], bk[FB + 1], bk[FB + 2] = fbx, fby, fbz
        if trace.shape[0] > 0:
            tr = trace[s, i]
            tr[0], tr[1], tr[2] = fbx, fby, fbz
            tr[3], tr[4], tr[5] = om[0], om[1], om[2]
            for j in range(4):
                tr[6 + j] = row[Q + j]
        # touchdown bookkeeping (Simulation._track)
        chassis = pens[4] > 0.5
        any_touch = chassis
        was_touch = bk[CHC] > 0.5
        for w in range(4):
            if pens[w] > 0.0:
                any_touch = True
            if bk[INC + w] > 0.5:
                was_touch = True
        if (not any_touch and not frozen) and (was_touch or math.isnan(bk[AIR])):
            bk[AIR] = t - dt
        if frozen:
            bk[AIR] = np.nan
        landed = not math.isnan(bk[TD])
        if any_touch and not landed and not math.isnan(bk[AIR]) and not frozen:
            bk[REL] = bk[AIR]
            bk[TD] = t
            bk[ATT] = math.atan2(2 * (q_old3 * q_old0 + q_old1 * q_old2),
                                 1 - 2 * (q_old0 * q_old0 + q_old1 * q_old1))
            bk[ATT + 1] = math.asin(min(1.0, max(-1.0, 2 * (q_old3 * q_old1
                                                             - q_old2 * q_old0))))
            bk[RATE], bk[RATE + 1], bk[RATE + 2] = om_old0, om_old1, om_old2
            best = -1          # -1: a body part touched first, no wheel
            bestv = -np.inf
            for w in range(4):
                v = pens[w] if pens[w] > 0.0 else -np.inf
                if v > bestv:
                    bestv = v
                    best = w
            bk[FIRST] = best
        landed = not math.isnan(bk[TD])
        maxpen = pens[0]
        for w in range(4):
            if landed and pens[w] > 0.0 and math.isnan(bk[CT + w]):
                bk[CT + w] = t
            maxpen = max(maxpen, pens[w])
            bk[INC + w] = 1.0 if pens[w] > 0.0 else 0.0
        if landed:
            fgx, fgy, fgz = bk[ACC], bk[ACC + 1], bk[ACC + 2] + gacc
            fg = math.sqrt(fgx * fgx + fgy * fgy + fgz * fgz) / gacc
            bk[PEAK] = max(bk[PEAK], fg)
            bk[MAXPEN] = max(bk[MAXPEN], maxpen)
            for j in range(4):
                bk[WF + j] = max(bk[WF + j], pens[5 + j])
            for j in range(NPART):
                bk[BF + j] = max(bk[BF + j], pens[9 + j])
        bk[CHC] = 1.0 if chassis else 0.0


@njit(cache=True, fastmath=FASTMATH, error_model=ERRORS)
def advance(Y, CMD, BK, RP, SP, SIDE, CHP, BUMPS, step0, count, trace):
    """Advance every robot by ``count`` physics steps from step number ``step0``."""
    work = np.zeros(NWORK)
    y, cmd, bk, rp, sp = _unowned(Y), _unowned(CMD), _unowned(BK), _unowned(RP), _unowned(SP)
    side, chp, bumps, tr = _unowned(SIDE), _unowned(CHP), _unowned(BUMPS), _unowned(trace)
    for i in range(Y.shape[0]):
        _robot(i, y, cmd, bk, rp, sp, side, chp, bumps, step0, count, tr, work)


@njit(cache=True, parallel=True, fastmath=FASTMATH, error_model=ERRORS)
def advance_parallel(Y, CMD, BK, RP, SP, SIDE, CHP, BUMPS, step0, count, trace):
    """:func:`advance` with the robots spread over numba's threads."""
    for i in prange(Y.shape[0]):
        work = np.zeros(NWORK)
        _robot(i, Y, CMD, BK, RP, SP, SIDE, CHP, BUMPS, step0, count, trace, work)
