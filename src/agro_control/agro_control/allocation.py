"""Wheel-torque allocation under the motors' limits (no ROS imports, no scipy).

Problem: find the four wheel torques ``tau`` [N m], each inside its limits, whose reaction
torque ``B(delta) tau`` (:func:`agro_control.kinematics.reaction_matrix`, 2x4, evaluated at
the steering angles the wheels actually have) comes closest to the commanded base torque
``t``; then spend the freedom left (B has a 2-D null space) on keeping the wheel speeds away
from their no-load limit. Both are one strictly convex box-constrained QP,

    minimise  |B tau - t|^2 + eps |tau - tau_pref|^2     subject to  lo <= tau <= hi

with a tiny ``eps`` (so the torque error is the primary objective, up to O(eps) N m) and
``tau_pref = -gain * tau_max * omega / omega_noload``: among the torques that give the best
base torque, the ones that slow the fastest wheels. It is solved exactly by a primal
active-set method (finite; at most a handful of 4x4 solves).

Why not clip or scale an unbounded solution: while the steering swings through small
alpha, roll authority is tiny, so the minimum-norm roll torques are huge. Clipping each
wheel distorts the direction arbitrarily; scaling the whole vector down to the limits
shrinks the pitch torque by the same huge factor. The bounded least-squares answer gives the
full pitch torque the wheels can deliver and whatever roll is left (tests compare all three).

Limits (back-EMF taper): a wheel spinning at ``omega > 0`` delivers at most
``tau_max (1 - omega / omega_noload)`` forward (zero past no-load) and ``tau_max`` backward
(braking); mirrored for ``omega < 0``.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Optional

import numpy as np

from agro_control.kinematics import damped_allocation
from agro_common.robot_model import Floats, RobotParams, as_array

_MAX_ITERATIONS_PER_VARIABLE = 8
"""Active-set iterations allowed per variable before giving up (the method terminates in
far fewer; the cap only guards against round-off cycling)."""


def wheel_torque_limits(w_rad_s: float, tau_max_nm: float,
                        no_load_rad_s: float) -> tuple[float, float]:
    """Return the (lower, upper) torque [N m] of one hub motor spinning at ``w_rad_s``.

    Back-EMF taper in the direction of motion, the full limit for braking.
    """
    taper = min(max(1.0 - abs(w_rad_s) / no_load_rad_s, 0.0), 1.0)
    return (-tau_max_nm * taper if w_rad_s < 0.0 else -tau_max_nm,
            tau_max_nm * taper if w_rad_s > 0.0 else tau_max_nm)


def wheel_torque_bounds(params: RobotParams,
                        wheel_speed_rad_s: Floats) -> tuple[np.ndarray, np.ndarray]:
    """Per-wheel torque limits (lower, upper) [N m] at the given spin speeds [rad/s]."""
    limits = [wheel_torque_limits(w, params.motor_torque_limit_nm,
                                  params.motor_no_load_speed_rad_s)
              for w in as_array(wheel_speed_rad_s).tolist()]
    return np.array([lo for lo, _ in limits]), np.array([hi for _, hi in limits])


def _solve_spd(a: list[list[float]], b: list[float]) -> list[float]:
    """Solve a small symmetric positive definite system by Cholesky.

    Plain floats: for n <= 4 this is several times faster than numpy's per-call
    overhead.
    """
    n = len(b)
    low = [[0.0] * n for _ in range(n)]
    for i in range(n):
        for j in range(i + 1):
            acc = a[i][j]
            for k in range(j):
                acc -= low[i][k] * low[j][k]
            low[i][j] = acc ** 0.5 if i == j else acc / low[j][j]
    y = [0.0] * n
    for i in range(n):
        acc = b[i]
        for k in range(i):
            acc -= low[i][k] * y[k]
        y[i] = acc / low[i][i]
    x = [0.0] * n
    for i in reversed(range(n)):
        acc = y[i]
        for k in range(i + 1, n):
            acc -= low[k][i] * x[k]
        x[i] = acc / low[i][i]
    return x


def solve_box_qp(h: list[list[float]], c: list[float], lo: list[float], hi: list[float],
                 start: Optional[list[float]] = None,
                 tol: float = 1e-10) -> tuple[list[float], int]:
    """Minimise ``0.5 x^T H x + c^T x`` subject to ``lo <= x <= hi``.

    H is symmetric positive definite. By a primal active-set method. Plain float lists in and
    out (it runs once per IMU sample; numpy's per-call overhead would dominate). Returns (x,
    iterations).

    Each iteration moves from a feasible point towards the minimiser on the current face
    (variables in the working set fixed at their bounds) and either stops at the first bound
    met (which joins the working set) or reaches it, and then releases the fixed variable
    whose multiplier has the wrong sign, if any; strict convexity makes this finite.

    :param start: a starting point (clipped into the box); default: the box centre.
    :param tol: relative tolerance on the bound multipliers (units of the gradient).
    """
    n = len(c)
    x0 = [0.5 * (lo[i] + hi[i]) for i in range(n)] if start is None else start
    x = [min(max(x0[i], lo[i]), hi[i]) for i in range(n)]
    work = [0] * n  # -1 fixed at lower, +1 fixed at upper, 0 free
    iterations = 0
    for iterations in range(1, _MAX_ITERATIONS_PER_VARIABLE * n + 1):
        free = [i for i in range(n) if work[i] == 0]
        target = list(x)
        if free:
            rhs = [-(c[i] + sum(h[i][j] * x[j] for j in range(n) if work[j] != 0))
                   for i in free]
            sol = _solve_spd([[h[i][j] for j in free] for i in free], rhs)
            for k, i in enumerate(free):
                target[i] = sol[k]
        # longest feasible step towards the face minimiser, blocking at the first bound met
        alpha, block, side = 1.0, -1, 0
        for i in free:
            step = target[i] - x[i]
            if step < 0.0:
                a = (lo[i] - x[i]) / step
                if a < alpha:
                    alpha, block, side = a, i, -1
            elif step > 0.0:
                a = (hi[i] - x[i]) / step
                if a < alpha:
                    alpha, block, side = a, i, 1
        if block >= 0:
            alpha = max(alpha, 0.0)
            x = [x[i] + alpha * (target[i] - x[i]) for i in range(n)]
            work[block] = side
            x[block] = lo[block] if side < 0 else hi[block]
            continue
        x = target
        # x minimises on its face: optimal when no fixed variable wants to leave its bound
        grad = [sum(h[i][j] * x[j] for j in range(n)) + c[i] for i in range(n)]
        scale = 1.0 + max(abs(g) for g in grad)
        worst, worst_mult = -1, -tol * scale
        for i in range(n):
            if work[i] != 0:
                mult = grad[i] if work[i] < 0 else -grad[i]
                if mult < worst_mult:
                    worst, worst_mult = i, mult
        if worst < 0:
            return x, iterations
        work[worst] = 0
    return [min(max(x[i], lo[i]), hi[i]) for i in range(n)], iterations


@dataclasses.dataclass(frozen=True)
class AllocationResult:
    """One allocation. Torques [N m], wheel order FR, FL, RL, RR."""

    wheel_torque_nm: np.ndarray       # (4,) within the limits
    achieved_torque_nm: np.ndarray    # (2,) tau_x, tau_y the wheel torques give
    unsaturated_nm: np.ndarray        # (4,) damped minimum-norm solution, no limits
    lower_nm: np.ndarray              # (4,) limits used
    upper_nm: np.ndarray              # (4,)
    saturated: bool                   # any wheel at one of its limits
    iterations: int                   # active-set iterations taken


class TorqueAllocator:
    """Bounded least-squares wheel-torque allocation (see the module docstring).

    :param params: robot parameters (torque limit, no-load speed).
    :param regularization: eps, weight of the secondary objective relative to the torque
        error [(N m)^2 per (N m)^2]; small and positive.
    :param speed_balance_gain: gain of the preferred torque ``-gain tau_max omega/omega_0``
        (dimensionless); 0 picks the minimum-norm torques among the best ones.
    :param damping_nm: damping of the unbounded (reported) allocation [N m].
    """

    def __init__(self, params: RobotParams, regularization: float,
                 speed_balance_gain: float, damping_nm: float) -> None:
        if not regularization > 0.0:
            raise ValueError('allocation regularization must be positive')
        if speed_balance_gain < 0.0 or damping_nm < 0.0:
            raise ValueError('allocation gains must not be negative')
        self.params = params
        self.regularization = float(regularization)
        self.speed_balance_gain = float(speed_balance_gain)
        self.damping_nm = float(damping_nm)
        self._last: Optional[list[float]] = None

    @classmethod
    def from_mapping(cls, params: RobotParams, values) -> 'TorqueAllocator':
        """From the attitude controller's parameters (control.yaml names)."""
        return cls(params, float(values['allocation_regularization']),
                   float(values['speed_balance_gain']), float(values['allocation_damping_nm']))

    def reset(self) -> None:
        """Forget the warm start (a new flight)."""
        self._last = None

    def allocate(self, torque_nm: Floats, steering_rad: Floats,
                 wheel_speed_rad_s: Floats) -> AllocationResult:
        """Return wheel torques for the commanded base torque (tau_x, tau_y) [N m].

        At the given steering angles [rad] and wheel speeds [rad/s].
        """
        if len(torque_nm) != 2:
            raise ValueError(f'expected (tau_x, tau_y), got {len(torque_nm)} values')
        tx, ty = float(torque_nm[0]), float(torque_nm[1])
        w = as_array(wheel_speed_rad_s).tolist()
        delta = as_array(steering_rad).tolist()
        if not all(math.isfinite(v) for v in [tx, ty, *w, *delta]):
            # never solve on NaN/inf (the nodes drop such samples first): zero torque
            zero4 = np.zeros(4)
            return AllocationResult(wheel_torque_nm=zero4, achieved_torque_nm=np.zeros(2),
                                    unsaturated_nm=zero4.copy(), lower_nm=zero4.copy(),
                                    upper_nm=zero4.copy(), saturated=False, iterations=0)
        row_x = [math.sin(d) for d in delta]   # rows of B(delta)
        row_y = [-math.cos(d) for d in delta]
        tau_max = self.params.motor_torque_limit_nm
        w0 = self.params.motor_no_load_speed_rad_s
        lower, upper, pref = [0.0] * 4, [0.0] * 4, [0.0] * 4
        for i in range(4):
            lower[i], upper[i] = wheel_torque_limits(w[i], tau_max, w0)
            pref[i] = min(max(-self.speed_balance_gain * tau_max * w[i] / w0, lower[i]),
                          upper[i])
        eps = self.regularization
        hessian = [[row_x[i] * row_x[j] + row_y[i] * row_y[j] + (eps if i == j else 0.0)
                    for j in range(4)] for i in range(4)]
        linear = [-(row_x[i] * tx + row_y[i] * ty + eps * pref[i]) for i in range(4)]
        start = self._last if self._last is not None else pref
        tau_list, iterations = solve_box_qp(hessian, linear, lower, upper, start)
        tau = np.array(tau_list)
        self._last = tau_list
        tol = 1e-9 * tau_max
        saturated = any(tau_list[i] <= lower[i] + tol or tau_list[i] >= upper[i] - tol
                        for i in range(4))
        achieved = np.array([sum(r * v for r, v in zip(row_x, tau_list)),
                             sum(r * v for r, v in zip(row_y, tau_list))])
        # unbounded damped minimum-norm solution, for the record (2x2 solve by hand)
        d2 = self.damping_nm ** 2
        gxx = sum(r * r for r in row_x) + d2
        gyy = sum(r * r for r in row_y) + d2
        gxy = sum(a * b for a, b in zip(row_x, row_y))
        det = gxx * gyy - gxy * gxy
        if det > 0.0:
            lx, ly = (gyy * tx - gxy * ty) / det, (gxx * ty - gxy * tx) / det
        else:  # undamped and exactly singular: least-norm via numpy
            lx, ly = np.linalg.pinv(np.array([[gxx, gxy], [gxy, gyy]])) @ np.array([tx, ty])
        unsaturated = np.array([row_x[i] * lx + row_y[i] * ly for i in range(4)])
        return AllocationResult(
            wheel_torque_nm=tau, achieved_torque_nm=achieved,
            unsaturated_nm=unsaturated,
            lower_nm=np.array(lower), upper_nm=np.array(upper), saturated=saturated,
            iterations=iterations)


def clip_allocation(params: RobotParams, torque_nm: Floats,
                    steering_rad: Floats, wheel_speed_rad_s: Floats,
                    damping_nm: float) -> np.ndarray:
    """Baseline for comparison only: the unbounded solution clipped wheel by wheel [N m]."""
    lower, upper = wheel_torque_bounds(params, wheel_speed_rad_s)
    return np.clip(damped_allocation(steering_rad, torque_nm, damping_nm), lower, upper)


def scale_allocation(params: RobotParams, torque_nm: Floats,
                     steering_rad: Floats, wheel_speed_rad_s: Floats,
                     damping_nm: float) -> np.ndarray:
    """Baseline for comparison only.

    The unbounded solution scaled down as a whole until every wheel is inside its
    limits (direction kept) [N m].
    """
    lower, upper = wheel_torque_bounds(params, wheel_speed_rad_s)
    tau = damped_allocation(steering_rad, torque_nm, damping_nm)
    scale = 1.0
    for i in range(4):
        if tau[i] > upper[i]:
            scale = min(scale, upper[i] / tau[i])
        elif tau[i] < lower[i]:
            scale = min(scale, lower[i] / tau[i])
    return scale * tau
