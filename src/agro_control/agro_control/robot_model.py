"""The robot's physical parameters and geometry (no ROS imports).

Conventions (shared/reference/model.md): ``base_link`` is x forward, y left, z up with its
origin at the base centre of mass; wheel modules are always ordered front_right,
front_left, rear_left, rear_right; steering angle ``delta_i`` turns the rolling direction
about +z away from +x; wheel spin and torque are positive in the sense that drives the
robot forward at ``delta_i = 0`` (the "drive-forward" convention).

The numbers themselves live in one file only: ``agro_bringup/config/robot.yaml``.
"""
from __future__ import annotations

import dataclasses
import os
from typing import Any, Mapping, Optional, Sequence

import numpy as np

WHEEL_NAMES: tuple[str, ...] = ('front_right', 'front_left', 'rear_left', 'rear_right')
"""Wheel order everywhere: arrays, joint names, ODrive axes."""

STANDARD_GRAVITY_M_S2 = 9.80665
"""Standard gravity [m/s^2] (a definition, not a robot parameter)."""


@dataclasses.dataclass(frozen=True)
class RobotParams:
    """Mass properties, geometry and actuator limits of AGRO. Units are in the names."""

    total_mass_kg: float
    wheel_module_mass_kg: float
    wheelbase_m: float
    track_m: float
    steering_offset_m: float
    base_inertia_kg_m2: tuple[float, float, float]
    wheel_radius_m: float
    wheel_spin_inertia_kg_m2: float
    wheel_diametral_inertia_kg_m2: float
    motor_torque_limit_nm: float
    motor_no_load_speed_rad_s: float
    steering_rate_limit_rad_s: float
    steering_accel_limit_rad_s2: float
    steering_min_rad: float
    steering_max_rad: float
    imu_position_m: tuple[float, float, float]
    chassis_bottom_m: float
    chassis_half_size_m: tuple[float, float]

    def __post_init__(self) -> None:
        positive = ('total_mass_kg', 'wheel_module_mass_kg', 'wheelbase_m', 'track_m',
                    'wheel_radius_m', 'wheel_spin_inertia_kg_m2',
                    'wheel_diametral_inertia_kg_m2', 'motor_torque_limit_nm',
                    'motor_no_load_speed_rad_s', 'steering_rate_limit_rad_s',
                    'steering_accel_limit_rad_s2')
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise ValueError(
                    f'robot parameter {name} must be a positive number, got {value!r}')
        if self.base_mass_kg <= 0:
            raise ValueError('robot parameters: four wheel modules weigh more than the robot '
                             f'({4 * self.wheel_module_mass_kg} kg >= {self.total_mass_kg} kg)')
        if len(self.base_inertia_kg_m2) != 3 or min(self.base_inertia_kg_m2) <= 0:
            raise ValueError('robot parameter base_inertia_kg_m2 must be three positive numbers')
        if len(self.chassis_half_size_m) != 2 or min(self.chassis_half_size_m) <= 0:
            raise ValueError('robot parameter chassis_half_size_m must be two positive numbers')
        if not 0.0 <= self.chassis_bottom_m:
            raise ValueError('robot parameter chassis_bottom_m must not be negative')
        if len(self.imu_position_m) != 3:
            raise ValueError('robot parameter imu_position_m must be three numbers')
        if not self.steering_min_rad < 0 < self.steering_max_rad:
            raise ValueError('robot parameters: steering range must contain 0')
        if self.steering_offset_m < 0:
            raise ValueError('robot parameter steering_offset_m must not be negative')

    @property
    def base_mass_kg(self) -> float:
        """Mass of the base alone [kg]: total less four wheel modules."""
        return self.total_mass_kg - 4.0 * self.wheel_module_mass_kg

    @property
    def steering_positions_m(self) -> np.ndarray:
        """Steering-axis positions r_BS_i in base_link, shape (4, 3) [m]."""
        a2, b2 = self.wheelbase_m / 2.0, self.track_m / 2.0
        return np.array([[a2, -b2, 0.0], [a2, b2, 0.0], [-a2, b2, 0.0], [-a2, -b2, 0.0]])

    @property
    def axle_side(self) -> np.ndarray:
        """+1 for left wheels, -1 for right: the wheel centre lies at steering point +
        side * c * n_i, outward along the axle (shape (4,))."""
        return np.array([-1.0, 1.0, 1.0, -1.0])

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> 'RobotParams':
        """Build from a flat mapping of field name to value; unknown or missing names raise."""
        names = {f.name for f in dataclasses.fields(cls)}
        missing = sorted(names - set(values))
        unknown = sorted(set(values) - names)
        if missing or unknown:
            raise ValueError(f'robot parameters: missing {missing}, unknown {unknown}')
        kwargs: dict[str, Any] = {}
        for f in dataclasses.fields(cls):
            v = values[f.name]
            if f.name in ('base_inertia_kg_m2', 'imu_position_m', 'chassis_half_size_m'):
                kwargs[f.name] = tuple(float(x) for x in v)
            else:
                kwargs[f.name] = float(v)
        return cls(**kwargs)

    def as_dict(self) -> dict[str, Any]:
        """Field name to value (tuples as lists), the inverse of from_mapping."""
        return {k: (list(v) if isinstance(v, tuple) else v)
                for k, v in dataclasses.asdict(self).items()}


def field_names() -> tuple[str, ...]:
    """Names of every robot parameter, in declaration order."""
    return tuple(f.name for f in dataclasses.fields(RobotParams))


def config_file(name: str) -> str:
    """Path of a file in agro_bringup's ``config`` directory (e.g. ``'control.yaml'``): the
    installed share directory, or the source tree's copy when running from a checkout."""
    try:
        from ament_index_python.packages import get_package_share_directory
        path = os.path.join(get_package_share_directory('agro_bringup'), 'config', name)
        if os.path.isfile(path):
            return path
    except Exception:  # noqa: BLE001 - no ament index: fall back to the checkout
        pass
    here = os.path.dirname(os.path.abspath(__file__))
    for up in (os.path.join(here, '..', '..'), os.path.join(here, '..', '..', '..', '..', 'src')):
        path = os.path.normpath(os.path.join(up, 'agro_bringup', 'config', name))
        if os.path.isfile(path):
            return path
    raise FileNotFoundError(f'{name} not found: build the workspace (./agro setup)')


def default_robot_file() -> str:
    """Path of the robot parameter file (:func:`config_file` ``'robot.yaml'``)."""
    return config_file('robot.yaml')


def node_defaults(file_name: str, node_name: str) -> dict[str, Any]:
    """The ``ros__parameters`` of ``node_name`` in agro_bringup's ``config/file_name``,
    flattened (the defaults the AGRO nodes declare; a parameter file or overrides given to
    the node still take precedence)."""
    return read_ros_params_file(config_file(file_name), node_name)


def read_ros_params_file(path: str, node_name: Optional[str] = None) -> dict[str, Any]:
    """Flatten the ``ros__parameters`` of a ROS 2 parameter file into ``{'a.b': value}``.

    Sections for ``/**`` apply to every node; a section for ``node_name`` (with or without
    a leading slash) is merged over it.
    """
    import yaml

    with open(path, encoding='utf-8') as f:
        doc = yaml.safe_load(f) or {}
    if not isinstance(doc, dict):
        raise ValueError(f'{path}: not a ROS 2 parameter file')
    out: dict[str, Any] = {}

    def flatten(prefix: str, value: Any) -> None:
        if isinstance(value, dict):
            for k, v in value.items():
                flatten(f'{prefix}.{k}' if prefix else str(k), v)
        else:
            out[prefix] = value

    keys = ['/**', '**']
    if node_name:
        keys += [node_name.lstrip('/'), '/' + node_name.lstrip('/')]
    for key in keys:
        section = doc.get(key)
        if isinstance(section, dict):
            params = section.get('ros__parameters', {})
            if not isinstance(params, dict):
                raise ValueError(f'{path}: {key}.ros__parameters must be a mapping')
            flatten('', params)
    return out


def load_robot_params(path: Optional[str] = None) -> RobotParams:
    """Read the robot parameter file (default: :func:`default_robot_file`)."""
    flat = read_ros_params_file(path or default_robot_file())
    values = {k[len('robot.'):]: v for k, v in flat.items() if k.startswith('robot.')}
    return RobotParams.from_mapping(values)


def as_array(values: Sequence[float], n: int = 4) -> np.ndarray:
    """A float array of exactly ``n`` values, or ValueError naming what was wrong."""
    arr = np.asarray(values, dtype=float)
    if arr.shape != (n,):
        raise ValueError(f'expected {n} values, got shape {arr.shape}')
    return arr
