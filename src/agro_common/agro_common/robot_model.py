"""The robot's physical parameters and geometry (no ROS imports).

Conventions (docs/MODEL.md): ``base_link`` is x forward, y left, z up with its
origin at the base centre of mass; wheel modules are always ordered front_right,
front_left, rear_left, rear_right; steering angle ``delta_i`` turns the rolling direction
about +z away from +x; wheel spin and torque are positive in the sense that drives the
robot forward at ``delta_i = 0`` (the "drive-forward" convention).

The numbers themselves live in one file only, ``agro_bringup/config/robot.yaml``: this
module holds their names, units and plausible ranges (:data:`ROBOT_PARAMS`, every entry
required, no default) and never opens a file; nodes declare the table as ``robot.*``
parameters and the bringup layer passes the file to them.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping, Optional, Sequence, Union

import numpy as np

from agro_common.param_spec import Param, ParamError, validate

WHEEL_NAMES: tuple[str, ...] = ('front_right', 'front_left', 'rear_left', 'rear_right')
"""Wheel order everywhere: arrays, joint names, ODrive axes."""

STANDARD_GRAVITY_M_S2 = 9.80665
"""Standard gravity [m/s^2] (a definition, not a robot parameter)."""


def _required(description: str, unit: str, low: float, high: float, length: Optional[int] = None
              ) -> Param:
    return Param(None, description, unit, low, high, length=length,
                 type='float' if length is None else 'float[]')


ROBOT_PARAMS: dict[str, Param] = {
    'total_mass_kg': _required('total mass of the robot', 'kg', 1.0, 200.0),
    'wheel_module_mass_kg': _required('one wheel module: hub motor, servo, bracket', 'kg',
                                      0.1, 20.0),
    'wheelbase_m': _required('a: front-rear steering-axis distance', 'm', 0.05, 3.0),
    'track_m': _required('b: left-right steering-axis distance', 'm', 0.05, 3.0),
    'steering_offset_m': _required('c: steering axis to wheel centre along the axle', 'm',
                                   0.0, 0.5),
    'base_inertia_kg_m2': _required('J_B diagonal (x, y, z) about the base centre of mass',
                                    'kg m^2', 1e-4, 100.0, length=3),
    'wheel_radius_m': _required('wheel radius', 'm', 0.01, 1.0),
    'wheel_spin_inertia_kg_m2': _required('rotor inertia about its axle', 'kg m^2',
                                          1e-6, 10.0),
    'wheel_diametral_inertia_kg_m2': _required('wheel module inertia about a diameter',
                                               'kg m^2', 1e-6, 10.0),
    'motor_torque_limit_nm': _required('hub motor torque limit per wheel (the ODrive clamp)',
                                       'N m', 0.01, 100.0),
    'motor_no_load_speed_rad_s': _required('wheel speed where the torque tapers to 0 '
                                           '(back-EMF); the speed clamp', 'rad/s', 1.0, 1000.0),
    'steering_rate_limit_rad_s': _required('steering servo rate limit', 'rad/s', 0.01, 100.0),
    'steering_accel_limit_rad_s2': _required('steering servo acceleration limit', 'rad/s^2',
                                             0.1, 1e5),
    'steering_min_rad': _required('steering range, lower end', 'rad', -math.pi, 0.0),
    'steering_max_rad': _required('steering range, upper end', 'rad', 0.0, math.pi),
    'imu_position_m': _required('UM7 position in base_link (x, y, z)', 'm', -1.0, 1.0,
                                length=3),
    'chassis_bottom_m': _required('chassis underside below base_link', 'm', 0.0, 0.5),
    'chassis_half_size_m': _required('chassis underside half length x, half width y', 'm',
                                     0.01, 2.0, length=2),
    'chassis_top_m': _required('chassis top above base_link (the box from -chassis_bottom_m '
                               'to here)', 'm', 0.0, 1.0),
    'steering_module_half_size_m': _required('steering servo housing at each steering axis: '
                                             'half its size in x and y', 'm', 0.005, 0.5),
    'steering_module_top_m': _required('steering servo housing top above base_link', 'm',
                                       -0.5, 1.0),
    'steering_module_bottom_m': _required('steering servo housing underside below base_link',
                                          'm', -0.5, 1.0),
    'tail_pillar_position_m': _required('tail pillar (controller and receiver) axis in '
                                        'base_link (x, y)', 'm', -2.0, 2.0, length=2),
    'tail_pillar_half_size_m': _required('tail pillar half width (square section)', 'm',
                                         0.005, 0.5),
    'tail_pillar_top_m': _required('tail pillar top above base_link', 'm', 0.0, 2.0),
    'handle_half_length_m': _required('carry handle: half its length along x (at y = 0)',
                                      'm', 0.005, 1.0),
    'handle_top_m': _required('carry handle top above base_link', 'm', 0.0, 2.0),
    'wheel_rated_force_n': _required('largest contact force one wheel (hub motor, axle, '
                                     'bracket) is taken to survive', 'N', 1.0, 1e6),
}
"""The ``robot.*`` parameters: names, units and plausible ranges (a value outside is a typo
or a unit mix-up, refused with a one-line error). All are required: the values are in
``agro_bringup/config/robot.yaml`` only."""

ROBOT_PREFIX = 'robot.'
"""The parameters of :data:`ROBOT_PARAMS` are declared as ``robot.<name>``."""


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
    chassis_top_m: float
    steering_module_half_size_m: float
    steering_module_top_m: float
    steering_module_bottom_m: float
    tail_pillar_position_m: tuple[float, float]
    tail_pillar_half_size_m: float
    tail_pillar_top_m: float
    handle_half_length_m: float
    handle_top_m: float
    wheel_rated_force_n: float

    def __post_init__(self) -> None:
        positive = ('total_mass_kg', 'wheel_module_mass_kg', 'wheelbase_m', 'track_m',
                    'wheel_radius_m', 'wheel_spin_inertia_kg_m2',
                    'wheel_diametral_inertia_kg_m2', 'motor_torque_limit_nm',
                    'motor_no_load_speed_rad_s', 'steering_rate_limit_rad_s',
                    'steering_accel_limit_rad_s2')
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise ParamError(
                    f'robot parameter {name} must be a positive number, got {value!r}')
        if self.base_mass_kg <= 0:
            raise ParamError('robot parameters: four wheel modules weigh more than the robot '
                             f'({4 * self.wheel_module_mass_kg} kg >= {self.total_mass_kg} kg)')
        if len(self.base_inertia_kg_m2) != 3 or min(self.base_inertia_kg_m2) <= 0:
            raise ParamError('robot parameter base_inertia_kg_m2 must be three positive numbers')
        if len(self.chassis_half_size_m) != 2 or min(self.chassis_half_size_m) <= 0:
            raise ParamError('robot parameter chassis_half_size_m must be two positive numbers')
        if not 0.0 <= self.chassis_bottom_m:
            raise ParamError('robot parameter chassis_bottom_m must not be negative')
        if not -self.chassis_bottom_m < self.chassis_top_m:
            raise ParamError('robot parameter chassis_top_m must be above the underside '
                             '(-chassis_bottom_m)')
        if not -self.steering_module_bottom_m < self.steering_module_top_m:
            raise ParamError('robot parameter steering_module_top_m must be above '
                             '-steering_module_bottom_m')
        if len(self.tail_pillar_position_m) != 2:
            raise ParamError('robot parameter tail_pillar_position_m must be two numbers')
        if len(self.imu_position_m) != 3:
            raise ParamError('robot parameter imu_position_m must be three numbers')
        if not self.steering_min_rad < 0 < self.steering_max_rad:
            raise ParamError('robot parameters: steering range must contain 0')
        if self.steering_offset_m < 0:
            raise ParamError('robot parameter steering_offset_m must not be negative')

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
        """+1 for left wheels, -1 for right.

        The wheel centre lies at steering point + side * c * n_i, outward along the
        axle (shape (4,)).
        """
        return np.array([-1.0, 1.0, 1.0, -1.0])

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> 'RobotParams':
        """Build from a flat mapping of field name to value.

        Each value is checked against :data:`ROBOT_PARAMS`. A missing, unknown, non-finite or
        out-of-range value raises :class:`~agro_common.param_spec.ParamError`, one line naming
        ``robot.<name>``.
        """
        checked = validate(ROBOT_PARAMS, values, prefix=ROBOT_PREFIX)
        kwargs: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v
                                  for k, v in checked.items()}
        return cls(**kwargs)

    def as_dict(self) -> dict[str, Any]:
        """Field name to value (tuples as lists), the inverse of from_mapping."""
        return {k: (list(v) if isinstance(v, tuple) else v)
                for k, v in dataclasses.asdict(self).items()}


Floats = Union[Sequence[float], np.ndarray]
"""Numbers given as a sequence or a numpy array (what :func:`as_array` takes)."""


def as_array(values: Floats, n: int = 4) -> np.ndarray:
    """Return a float array of exactly ``n`` values, or ValueError naming what was wrong."""
    arr = np.asarray(values, dtype=float)
    if arr.shape != (n,):
        raise ValueError(f'expected {n} values, got shape {arr.shape}')
    return arr
