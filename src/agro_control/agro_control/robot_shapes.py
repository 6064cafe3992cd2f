"""The robot as a few solid shapes posed in the world (no ROS imports).

For 3D views and animations.

One function, :func:`robot_shapes`, places the chassis, the four steering brackets, the
four wheels and a spoke on each wheel (so that wheel spin shows), the tail pillar and the
carry handle from a base pose, the
steering angles and the wheel spin angles. The simulator draws its ground truth with it,
the attitude controller what it believes (orientation from the IMU, position unknown),
and ``agro throw --animate`` the recorded throw. Dimensions come from the robot parameters;
the only display-only figure (the wheel width) is a keyword argument.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Optional, Sequence

import numpy as np

from agro_common.robot_model import WHEEL_NAMES, RobotParams
from agro_common.rotations import quat_from_euler, quat_multiply, rotate


@dataclasses.dataclass(frozen=True)
class Shape:
    """A box or a cylinder, posed in the world.

    A box: ``size_m`` its full edge lengths along its local x, y, z. A cylinder:
    ``size_m`` = diameter, diameter, length; its axis along local z.

    :param kind: ``'box'`` or ``'cylinder'``.
    :param part: ``'chassis'``, ``'bracket'``, ``'wheel'``, ``'spoke'``, ``'pillar'`` or
        ``'handle'``.
    :param wheel: index in WHEEL_NAMES, or -1 for the chassis, pillar and handle.
    """

    name: str
    kind: str
    part: str
    wheel: int
    centre_m: np.ndarray
    quat_xyzw: np.ndarray
    size_m: np.ndarray


def _about(axis: str, angle_rad: float) -> np.ndarray:
    r = p = y = 0.0
    if axis == 'x':
        r = angle_rad
    elif axis == 'y':
        p = angle_rad
    else:
        y = angle_rad
    return quat_from_euler(r, p, y)


def robot_shapes(robot: RobotParams, position_m: Sequence[float], quat_xyzw: Sequence[float],
                 steering_rad: Sequence[float], wheel_angle_rad: Sequence[float], *,
                 chassis_height_m: Optional[float] = None,
                 wheel_width_m: float = 0.06) -> list[Shape]:
    """Return the chassis, brackets, wheels, spokes, tail pillar and handle for one pose.

    :param position_m: base_link origin in the world [m].
    :param quat_xyzw: base_link orientation in the world (x, y, z, w).
    :param steering_rad: the four steering angles (wheel order of WHEEL_NAMES) [rad].
    :param wheel_angle_rad: the four wheel spin angles (drive-forward positive) [rad].
    :param chassis_height_m: None: the collision box's (chassis_bottom_m + chassis_top_m).
    :param wheel_width_m: display only.
    """
    x_b = np.asarray(position_m, dtype=float)
    q_b = np.asarray(quat_xyzw, dtype=float)
    q_b = q_b / np.linalg.norm(q_b)
    delta = np.asarray(steering_rad, dtype=float)
    spin = np.asarray(wheel_angle_rad, dtype=float)
    if x_b.shape != (3,) or q_b.shape != (4,) or delta.shape != (4,) or spin.shape != (4,):
        raise ValueError('robot_shapes needs a 3-vector, a quaternion and four angles twice')
    half = np.asarray(robot.chassis_half_size_m, dtype=float)
    bottom = robot.chassis_bottom_m
    if chassis_height_m is None:
        chassis_height_m = bottom + robot.chassis_top_m
    chassis_centre_b = np.array([0.0, 0.0, -bottom + 0.5 * chassis_height_m])
    shapes = [Shape('chassis', 'box', 'chassis', -1, x_b + rotate(q_b, chassis_centre_b), q_b,
                    np.array([2 * half[0], 2 * half[1], chassis_height_m]))]
    c = robot.steering_offset_m
    r = robot.wheel_radius_m
    for i, name in enumerate(WHEEL_NAMES):
        s_b = robot.steering_positions_m[i]
        side = robot.axle_side[i]
        axle_b = np.array([-math.sin(delta[i]), math.cos(delta[i]), 0.0])
        q_mod = quat_multiply(q_b, _about('z', delta[i]))          # module frame: x rolls
        centre_b = s_b + side * c * axle_b
        bracket_b = s_b + 0.5 * side * c * axle_b
        shapes.append(Shape(f'{name}_bracket', 'box', 'bracket', i,
                            x_b + rotate(q_b, bracket_b), q_mod,
                            np.array([0.04, max(c, 0.01), 0.04])))
        # the wheel: a cylinder whose axis (local z) lies along the axle (module y)
        q_wheel = quat_multiply(q_mod, _about('x', -0.5 * math.pi))
        centre_w = x_b + rotate(q_b, centre_b)
        shapes.append(Shape(f'{name}_wheel', 'cylinder', 'wheel', i, centre_w, q_wheel,
                            np.array([2 * r, 2 * r, wheel_width_m])))
        # a spoke in the wheel's plane, turned by the spin angle about the axle
        q_spoke = quat_multiply(q_mod, _about('y', spin[i]))
        shapes.append(Shape(f'{name}_spoke', 'box', 'spoke', i,
                            centre_w + rotate(q_b, side * 0.5 * wheel_width_m * axle_b),
                            q_spoke, np.array([1.8 * r, 0.01, 0.02])))
    # on top: the tail pillar (from the chassis top) and the carry handle's bar
    px, py = robot.tail_pillar_position_m
    top, z0 = robot.tail_pillar_top_m, robot.chassis_top_m
    shapes.append(Shape('tail_pillar', 'box', 'pillar', -1,
                        x_b + rotate(q_b, np.array([px, py, 0.5 * (top + z0)])), q_b,
                        np.array([2 * robot.tail_pillar_half_size_m] * 2 + [top - z0])))
    bar = 0.02
    shapes.append(Shape('handle', 'box', 'handle', -1,
                        x_b + rotate(q_b, np.array([0.0, 0.0, robot.handle_top_m - 0.5 * bar])),
                        q_b, np.array([2 * robot.handle_half_length_m, bar, bar])))
    return shapes


def box_corners(shape: Shape) -> np.ndarray:
    """Return the 8 corners of a box shape in the world, (8, 3) [m] (for drawing)."""
    half = 0.5 * shape.size_m
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return shape.centre_m + rotate(np.broadcast_to(shape.quat_xyzw, (8, 4)), signs * half)


def cylinder_rims(shape: Shape, segments: int = 16) -> np.ndarray:
    """Return the two rim circles of a cylinder shape in the world, (2, segments, 3) [m]."""
    a = np.linspace(0.0, 2.0 * math.pi, segments, endpoint=False)
    radius, length = 0.5 * shape.size_m[0], shape.size_m[2]
    rims = []
    for z in (-0.5 * length, 0.5 * length):
        local = np.stack([radius * np.cos(a), radius * np.sin(a), np.full_like(a, z)], axis=-1)
        rims.append(shape.centre_m + rotate(np.broadcast_to(shape.quat_xyzw, (segments, 4)),
                                            local))
    return np.stack(rims)
