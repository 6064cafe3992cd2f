"""A UM7-like IMU on the base (no ROS imports).

White noise, constant bias, latency and the sensor's full-scale range on the true
specific force, body rate and orientation.

The noise levels in sim.yaml follow the public UM7 ROS driver's covariance settings
(accel 4e-3 g, gyro 0.06 deg/s); orientation noise is small because the UM7's EKF smooths
it. Each accelerometer and gyro axis saturates at its full-scale range (``imu.*_range_*``):
a landing harder than the range reads as the range, and :attr:`ImuModel.accel_clipped` /
``gyro_clipped`` say that it happened (the simulator's true peak is
``Simulation.peak_accel_g``). All are parameters of the sim node.
"""
from __future__ import annotations

import collections
import dataclasses
import math
from typing import Deque, Optional

import numpy as np

from agro_common.rotations import quat_multiply


@dataclasses.dataclass(frozen=True)
class ImuNoise:
    """IMU error model: standard deviations of white noise, constant biases, latency.

    The defaults live in agro_sim.sim_params (``imu.*``, see :meth:`from_config`).
    """

    enabled: bool
    accel_stddev_m_s2: float
    gyro_stddev_rad_s: float
    orientation_stddev_rad: float
    accel_bias_m_s2: tuple[float, ...]   # three values (checked below)
    gyro_bias_rad_s: tuple[float, ...]
    latency_s: float
    accel_range_m_s2: float = math.inf      # full-scale range of each accelerometer axis
    gyro_range_rad_s: float = math.inf      # full-scale range of each gyro axis

    def __post_init__(self) -> None:
        for name in ('accel_stddev_m_s2', 'gyro_stddev_rad_s', 'orientation_stddev_rad',
                     'latency_s'):
            if getattr(self, name) < 0:
                raise ValueError(f'IMU {name} must be >= 0')
        for name in ('accel_range_m_s2', 'gyro_range_rad_s'):
            if not getattr(self, name) > 0:
                raise ValueError(f'IMU {name} must be > 0')
        if len(self.accel_bias_m_s2) != 3 or len(self.gyro_bias_rad_s) != 3:
            raise ValueError('IMU biases must be three numbers each')

    @classmethod
    def from_mapping(cls, values: dict) -> 'ImuNoise':
        """From ``{'imu.noise': .., 'imu.accel_stddev_m_s2': .., ...}`` (other keys ignored).

        The ranges, when not given, are the sim node's defaults (agro_sim.sim_params).
        """
        v = {k.split('.', 1)[1]: x for k, x in values.items() if k.startswith('imu.')}
        ranges = ('accel_range_m_s2', 'gyro_range_rad_s')
        if any(r not in v for r in ranges):
            from agro_sim.sim_params import imu_defaults
            defaults = imu_defaults()
            for r in ranges:
                v.setdefault(r, defaults[f'imu.{r}'])
        try:
            return cls(enabled=bool(v['noise']),
                       accel_stddev_m_s2=float(v['accel_stddev_m_s2']),
                       gyro_stddev_rad_s=float(v['gyro_stddev_rad_s']),
                       orientation_stddev_rad=float(v['orientation_stddev_rad']),
                       accel_bias_m_s2=tuple(float(x) for x in v['accel_bias_m_s2']),
                       gyro_bias_rad_s=tuple(float(x) for x in v['gyro_bias_rad_s']),
                       latency_s=float(v['latency_s']),
                       accel_range_m_s2=float(v['accel_range_m_s2']),
                       gyro_range_rad_s=float(v['gyro_range_rad_s']))
        except KeyError as exc:
            raise ValueError(f'IMU parameter imu.{exc.args[0]} missing') from None

    @classmethod
    def from_config(cls) -> 'ImuNoise':
        """Return the default ``imu.*`` values (the sim node's table, agro_sim.sim_params)."""
        from agro_sim.sim_params import imu_defaults
        return cls.from_mapping(imu_defaults())


@dataclasses.dataclass
class ImuSample:
    """One IMU reading.

    Specific force [m/s^2], body rate [rad/s] (base_link), orientation [x, y, z, w]
    (base_link to world), all shape (N, ...).
    """

    linear_acceleration: np.ndarray
    angular_velocity: np.ndarray
    orientation: np.ndarray


class ImuModel:
    """Delays and corrupts the true IMU quantities recorded every physics step.

    :param noise: the error model.
    :param physics_dt_s: the physics step, the resolution of the latency.
    :param seed: random seed (the same seed gives the same noise).
    """

    def __init__(self, noise: ImuNoise, physics_dt_s: float, seed: int = 0) -> None:
        self.noise = noise
        self.delay_steps = int(round(noise.latency_s / physics_dt_s))
        self._line: Deque[tuple[np.ndarray, np.ndarray, np.ndarray]] = collections.deque(
            maxlen=self.delay_steps + 1)
        self._rng = np.random.default_rng(seed)
        self.gyro_bias_rad_s = np.asarray(noise.gyro_bias_rad_s, dtype=float)
        self.accel_clipped = False      # some reading so far hit the accelerometer's range
        self.gyro_clipped = False       # some reading so far hit the gyro's range

    def record(self, specific_force_b: np.ndarray, rate_b: np.ndarray, q: np.ndarray) -> None:
        """Record the truth of one physics step."""
        self._line.append((specific_force_b, rate_b, q))

    def zero_gyros(self, true_rate_b: Optional[np.ndarray] = None) -> None:
        """Like the UM7's ZERO_GYROS at rest: removes the gyro bias."""
        self.gyro_bias_rad_s = np.zeros(3)

    @property
    def clipped(self) -> bool:
        """True once any accelerometer or gyro reading has saturated."""
        return self.accel_clipped or self.gyro_clipped

    def read(self) -> ImuSample:
        """Return the reading the sensor reports now.

        Truth from ``latency_s`` ago, corrupted and limited to the full-scale ranges.
        """
        if not self._line:
            raise RuntimeError('no IMU truth recorded yet')
        f, w, q = self._line[0]
        nz = self.noise
        if nz.enabled:
            rng = self._rng
            f = f + np.asarray(nz.accel_bias_m_s2) + rng.normal(0.0, nz.accel_stddev_m_s2,
                                                                 f.shape)
            w = w + self.gyro_bias_rad_s + rng.normal(0.0, nz.gyro_stddev_rad_s, w.shape)
            half = 0.5 * rng.normal(0.0, nz.orientation_stddev_rad, q.shape[:-1] + (3,))
            dq = np.concatenate([half, np.ones(q.shape[:-1] + (1,))], axis=-1)
            dq /= np.linalg.norm(dq, axis=-1, keepdims=True)
            q = quat_multiply(q, dq)
        else:
            f, w, q = f.copy(), w.copy(), q.copy()
        fr, wr = nz.accel_range_m_s2, nz.gyro_range_rad_s
        if np.any(np.abs(f) > fr):
            self.accel_clipped = True
            f = np.clip(f, -fr, fr)
        if np.any(np.abs(w) > wr):
            self.gyro_clipped = True
            w = np.clip(w, -wr, wr)
        return ImuSample(f, w, q)
