"""Wheel-steering kinematics of AGRO's four independent modules (no ROS imports).

Conventions (docs/MODEL.md): wheel order front_right, front_left, rear_left,
rear_right; steering angle ``delta_i`` turns the rolling direction about +z away from +x;
wheel torque ``tau_i`` is positive in the drive-forward sense.

In flight, with the steering held, motor i puts ``-tau_i n_i`` on the base, where
``n_i = (-sin delta_i, cos delta_i, 0)`` is the axle, so the base torque is

    tau_x = sum_i tau_i sin(delta_i)          tau_y = -sum_i tau_i cos(delta_i)

i.e. ``[tau_x, tau_y] = B(delta) tau`` with the 2x4 matrix of :func:`reaction_matrix`.

The paper's parametrisation: ``delta_1 = delta_3 = beta + alpha`` and
``delta_2 = delta_4 = beta - alpha``. With the paper's symmetric application written in
the drive-forward convention (``tau_1 = tau_3 = u1``, ``tau_2 = tau_4 = u2``):

    [tau_x, tau_y] = [[ 2 sin(alpha+beta), -2 sin(alpha-beta)],
                      [-2 cos(alpha+beta), -2 cos(alpha-beta)]] [u1, u2]

which is the paper's J_tau' with the column of its left-side ``tau_2`` sign-flipped (its
left-wheel frames are turned by pi). ``det = -4 sin(2 alpha)``: singular at alpha = 0
(wheels along x, no roll authority) and alpha = +-pi/2 (wheels along y, no pitch
authority). The paper's third row, ``tau_z = 4 tau_delta``, is the steering's reaction.
"""
from __future__ import annotations

import math

import numpy as np

from agro_common.robot_model import Floats, RobotParams, as_array


def reaction_matrix(steering_rad: Floats) -> np.ndarray:
    """B(delta): base roll/pitch torque per unit wheel torque, shape (2, 4) [N m / N m].

    :param steering_rad: the four steering angles delta_i [rad], wheel order FR, FL, RL, RR.
    """
    delta = as_array(steering_rad)
    return np.vstack([np.sin(delta), -np.cos(delta)])


def axle_directions(steering_rad: Floats) -> np.ndarray:
    """Return the rotors' spin axes n_i = (-sin delta_i, cos delta_i, 0) in base_link, (4, 3).

    A wheel torque tau_i puts ``-tau_i n_i`` on the base (:func:`reaction_matrix` is
    ``-n_xy`` transposed).
    """
    delta = as_array(steering_rad)
    return np.stack([-np.sin(delta), np.cos(delta), np.zeros(4)], axis=1)


def flight_inertia(params: RobotParams, steering_rad: Floats) -> np.ndarray:
    """Return the inertia the wheel torques act against in flight, steering held [kg m^2].

    ``J_sys(delta) - J_spin sum n_i n_i^T`` (the simulator's rate matrix; base plus modules
    about the system centre of mass).
    """
    axle = axle_directions(steering_rad)
    r_w = params.steering_positions_m + (params.axle_side * params.steering_offset_m)[:, None] \
        * axle
    r_c = params.wheel_module_mass_kg / params.total_mass_kg * r_w.sum(axis=0)
    rho = r_w - r_c
    eye = np.eye(3)
    nn = axle.T @ axle
    return (np.diag(params.base_inertia_kg_m2)
            + params.base_mass_kg * (r_c @ r_c * eye - np.outer(r_c, r_c))
            + params.wheel_module_mass_kg * (np.einsum('wi,wi->', rho, rho) * eye
                                             - rho.T @ rho)
            + params.wheel_diametral_inertia_kg_m2 * (4.0 * eye - nn))


def base_torque(wheel_torque_nm: Floats, steering_rad: Floats) -> np.ndarray:
    """Reaction torque (tau_x, tau_y) on the base [N m] from four wheel torques [N m]."""
    return reaction_matrix(steering_rad) @ as_array(wheel_torque_nm)


def steering_from_alpha_beta(alpha_rad: float, beta_rad: float) -> np.ndarray:
    """Return the four steering angles [rad] of the paper's submovements.

    delta_1 = delta_3 = beta + alpha (FR, RL), delta_2 = delta_4 = beta - alpha (FL, RR).
    """
    return np.array([beta_rad + alpha_rad, beta_rad - alpha_rad,
                     beta_rad + alpha_rad, beta_rad - alpha_rad])


def alpha_beta_from_steering(steering_rad: Floats) -> tuple[float, float]:
    """Return the paper's (alpha, beta) [rad] of any four steering angles.

    Its definitions: alpha = ((d1 + d3) - (d2 + d4)) / 4, beta = ((d1 + d3) + (d2 + d4))
    / 4.
    """
    d = as_array(steering_rad)
    s13, s24 = d[0] + d[2], d[1] + d[3]
    return float((s13 - s24) / 4.0), float((s13 + s24) / 4.0)


def j_tau(alpha_rad: float, beta_rad: float) -> np.ndarray:
    """Return the paper's J_tau (3x3) in the drive-forward convention.

    [tau_x, tau_y, tau_z] from [u1, u2, tau_delta], with tau_1 = tau_3 = u1, tau_2 = tau_4 =
    u2 [N m] and the common steering torque tau_delta [N m] (docs/MODEL.md explains the sign
    flip of the u2 column).
    """
    sp, cp = math.sin(alpha_rad + beta_rad), math.cos(alpha_rad + beta_rad)
    sm, cm = math.sin(alpha_rad - beta_rad), math.cos(alpha_rad - beta_rad)
    return np.array([[2.0 * sp, -2.0 * sm, 0.0],
                     [-2.0 * cp, -2.0 * cm, 0.0],
                     [0.0, 0.0, 4.0]])


def j_tau_inverse(alpha_rad: float, beta_rad: float, damping_nm: float) -> np.ndarray:
    """Return a bounded inverse of :func:`j_tau` (3x3).

    Damped least squares on the 2x2 wheel block, ``J^T (J J^T + damping^2 I)^-1``, which
    equals the exact inverse far from the singular configurations (alpha = 0, +-pi/2)
    and stays finite at them, where it gives zero on the direction that has no authority
    instead of dividing by zero.

    :param damping_nm: damping [N m per unit wheel torque]; 0 gives the plain inverse
        (and raises at a singular configuration).
    """
    j = j_tau(alpha_rad, beta_rad)
    jw = j[:2, :2]
    if damping_nm > 0.0:
        inv_w = jw.T @ np.linalg.inv(jw @ jw.T + damping_nm ** 2 * np.eye(2))
    else:
        inv_w = np.linalg.inv(jw)
    out = np.zeros((3, 3))
    out[:2, :2] = inv_w
    out[2, 2] = 0.25
    return out


def damped_allocation(steering_rad: Floats, torque_nm: Floats,
                      damping_nm: float) -> np.ndarray:
    """Unbounded four-wheel allocation [N m].

    The damped minimum-norm solution of ``B(delta) tau = torque``, ``B^T (B B^T + damping^2
    I)^-1 torque``. With pairwise equal steering it reproduces the paper's symmetric
    application (tau_1 = tau_3, tau_2 = tau_4); near a singular configuration it stays
    finite (large on the weak axis, never inf).
    """
    b = reaction_matrix(steering_rad)
    t = np.asarray(torque_nm, dtype=float).reshape(2)
    g = b @ b.T + damping_nm ** 2 * np.eye(2)
    return b.T @ np.linalg.solve(g, t)


def wrap_angle(angle_rad: float) -> float:
    """Angle wrapped into [-pi, pi) [rad]."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def wheel_ground_velocities(params: RobotParams, vx_m_s: float, vy_m_s: float,
                            wz_rad_s: float) -> np.ndarray:
    """Ground velocity (vx_i, vy_i) [m/s] of each steering point for a base twist, shape (4, 2).

    v_i = (vx - wz * y_i, vy + wz * x_i).
    """
    pos = params.steering_positions_m
    return np.column_stack([vx_m_s - wz_rad_s * pos[:, 1], vy_m_s + wz_rad_s * pos[:, 0]])


def inverse_kinematics(params: RobotParams, vx_m_s: float, vy_m_s: float, wz_rad_s: float,
                       current_steering_rad: Floats) -> tuple[np.ndarray, np.ndarray]:
    """Four-wheel independent steering.

    Steering angles [rad] and wheel spin speeds [rad/s] for a base twist (vx, vy [m/s],
    wz [rad/s]).

    For each wheel the rolling direction atan2(vy_i, vx_i) of its steering axis and the
    reverse direction (pi away, wheel spinning backwards) give the same motion; the one
    taken is inside the steering range [steering_min_rad, steering_max_rad] and, of those,
    the one nearer the current angle (so a wheel never turns by more than 90 deg when the
    other way round is in range). A wheel whose steering axis has no ground speed keeps its
    current angle.

    The wheel rolls at its centre, ``c = steering_offset_m`` out along the axle
    ``n_i`` from the steering axis (docs/MODEL.md): that point moves at
    ``v_i + wz z x (s_i c n_i)``, whose component across the wheel is that of the steering
    axis (so the angle is the axis's), and whose component along the rolling direction
    ``d_i`` is ``v_i . d_i - s_i c wz`` (``z x n_i = -d_i``; ``s_i`` = :attr:`axle_side`).
    That is the wheel's ground speed: turning in place, the wheels roll c wz faster than
    their steering axes move.
    """
    current = as_array(current_steering_rad)
    vel = wheel_ground_velocities(params, vx_m_s, vy_m_s, wz_rad_s)
    offset_speed = -params.axle_side * params.steering_offset_m * wz_rad_s   # (4,) [m/s]
    angles = np.empty(4)
    speeds = np.empty(4)
    lo, hi = params.steering_min_rad, params.steering_max_rad
    for i in range(4):
        vxi, vyi = float(vel[i, 0]), float(vel[i, 1])
        if vxi == 0.0 and vyi == 0.0:
            angles[i] = current[i]
        else:
            ahead = math.atan2(vyi, vxi)
            # same motion: ahead + k pi, with the wheel reversed for odd k (on a tie the
            # first listed wins: spinning forward)
            candidates = [(ahead + k * math.pi, -1.0 if k % 2 else 1.0)
                          for k in (0, -1, 1, -2, 2)]
            inside = [c for c in candidates if lo <= c[0] <= hi]
            if inside:
                angles[i] = min(inside, key=lambda c: abs(c[0] - current[i]))[0]
            else:
                # range narrower than pi and no representation in it: steer to the nearer
                # end stop; the wheel rolls at the component of the motion along it
                angle = min(candidates,
                            key=lambda c: min(abs(c[0] - lo), abs(c[0] - hi)))[0]
                angles[i] = lo if abs(angle - lo) < abs(angle - hi) else hi
        # rolling speed of the wheel centre along its rolling direction d(angle)
        along = vxi * math.cos(angles[i]) + vyi * math.sin(angles[i]) + offset_speed[i]
        speeds[i] = along / params.wheel_radius_m
    return angles, speeds
