"""A batch of simulated throws: initial states from scenarios, the fixed-step loop, IMU
truth and touchdown bookkeeping (no ROS imports). The sim node runs N = 1; Monte Carlo
sweeps run N in one go through the same code.
"""
from __future__ import annotations

import dataclasses
from typing import Optional, Sequence

import numpy as np

from agro_control.robot_model import RobotParams, STANDARD_GRAVITY_M_S2, WHEEL_NAMES
from agro_control.rotations import euler_from_quat, quat_from_euler
from agro_sim.dynamics import ContactParams, Dynamics, MODE_TORQUE, State, to_base, to_world
from agro_sim.scenarios import Scenario
from agro_sim.terrain import Terrain


@dataclasses.dataclass
class Touchdown:
    """What happened at one robot's first landing after release (sim time in s)."""

    release_time_s: float
    touchdown_time_s: float
    roll_rad: float
    pitch_rad: float
    angular_velocity_rad_s: tuple[float, float, float]
    first_wheel: int
    contact_time_s: tuple[float, float, float, float]   # NaN: that wheel never touched
    peak_accel_g: float
    max_penetration_m: float

    @property
    def first_wheel_name(self) -> str:
        """Name of the first wheel to touch."""
        return WHEEL_NAMES[self.first_wheel]

    @property
    def contact_spread_s(self) -> float:
        """Last minus first wheel contact time (NaN while a wheel has not touched)."""
        return float(np.max(self.contact_time_s) - np.min(self.contact_time_s))


def terrain_of(sc: Scenario) -> Terrain:
    """The ground a scenario lands on."""
    return Terrain(ledge_height_m=sc.ledge_height_m, ledge_edge_x_m=sc.ledge_edge_x_m,
                   bumps=sc.bumps)


class Simulation:
    """N robots stepping together at a fixed physics rate.

    :param robot: robot parameters.
    :param scenarios: one scenario per robot (all must share one terrain).
    :param contact: floor contact and actuator-loop settings.
    :param physics_rate_hz: integration rate (1 kHz or finer).
    """

    def __init__(self, robot: RobotParams, scenarios: Sequence[Scenario],
                 contact: Optional[ContactParams] = None,
                 physics_rate_hz: float = 1000.0) -> None:
        if not scenarios:
            raise ValueError('at least one scenario')
        terrains = {terrain_of(sc) for sc in scenarios}
        if len(terrains) != 1:
            raise ValueError('every scenario of one batch must share its terrain')
        if physics_rate_hz < 1000.0:
            raise ValueError('physics_rate_hz must be 1000 or more')
        self.robot = robot
        self.scenarios = list(scenarios)
        self.dyn = Dynamics(robot, contact, terrains.pop())
        self.dt_s = 1.0 / physics_rate_hz
        self.step_count = 0
        self.state = self._initial_state()
        n = self.n
        self.hold_until_s = np.array([0.0 if sc.on_ground else sc.hold_time_s
                                      for sc in self.scenarios])
        self.mode = np.full(n, MODE_TORQUE, dtype=int)
        self.setpoint = np.zeros((n, 4))
        self.steering_target = self.state.delta.copy()
        kin = self.dyn.kinematics(self.state)
        self.kin = kin
        self._imu_velocity_w = self.dyn.point_velocity_w(self.state, kin, self.dyn.imu_b)
        self.accel_w = np.zeros((n, 3))
        # touchdown bookkeeping
        self.in_contact = self._touching(self.state, kin)
        self.chassis_contact = np.zeros(n, dtype=bool)
        self.airborne_since_s = np.where(self.in_contact.any(axis=1), np.nan, 0.0)
        self.release_time_s = np.full(n, np.nan)
        self.touchdown_time_s = np.full(n, np.nan)
        self.contact_time_s = np.full((n, 4), np.nan)
        self.touch_attitude = np.zeros((n, 2))
        self.touch_rate = np.zeros((n, 3))
        self.first_wheel = np.full(n, -1, dtype=int)
        self.peak_accel_g = np.zeros(n)
        self.max_penetration_m = np.zeros(n)

    @property
    def n(self) -> int:
        """Number of robots."""
        return len(self.scenarios)

    @property
    def time_s(self) -> float:
        """Sim time [s] (an integer count of physics steps, so it never drifts)."""
        return self.step_count * self.dt_s

    # ----------------------------------------------------------------- start
    def _initial_state(self) -> State:
        dyn = self.dyn
        n = self.n
        sc = self.scenarios
        delta = np.array([s.steering_rad for s in sc], dtype=float)
        zeros3 = np.zeros((n, 3))
        q = quat_from_euler(np.array([s.roll_rad for s in sc]), np.array([s.pitch_rad
                                                                            for s in sc]),
                            np.array([s.yaw_rad for s in sc]))
        st = State(x_c=zeros3.copy(), v_c=np.array([s.velocity_m_s for s in sc], dtype=float),
                   q=q, h_w=zeros3.copy(), p=np.zeros((n, 4)), wheel_angle=np.zeros((n, 4)),
                   delta=delta, delta_dot=np.zeros((n, 4)))
        kin = dyn.kinematics(st)
        # place the lowest rim point: height_m above the floor, or resting on the ground
        centres = dyn.wheel_centres_w(st, kin)
        axle_w = to_world(kin.rot, kin.axle_b)
        down = -(np.array([0.0, 0.0, 1.0]) - axle_w[..., 2:3] * axle_w)
        down /= np.linalg.norm(down, axis=-1, keepdims=True)
        lowest = (centres + dyn.r_wheel_m * down)[..., 2].min(axis=1)
        base_x = np.array([s.start_x_m for s in sc])
        ground = dyn.terrain.height_m(base_x)
        sag = self.robot.total_mass_kg * STANDARD_GRAVITY_M_S2 / (
            4.0 * dyn.contact.stiffness_n_m)
        height = np.array([-sag if s.on_ground else s.height_m for s in sc])
        st.x_c[:, 0] = base_x
        st.x_c[:, 2] = ground + height - lowest
        rate = np.array([s.rate_rad_s for s in sc], dtype=float)
        speed = np.array([s.wheel_speed_rad_s for s in sc], dtype=float)
        if any(s.on_ground for s in sc):
            # rolling on the ground: wheel speeds match the CoM speed
            v_fwd = np.array([s.velocity_m_s[0] for s in sc]) / dyn.r_wheel_m
            speed = np.where(np.array([s.on_ground for s in sc])[:, None], v_fwd[:, None],
                             speed)
        st.p = dyn.rotor_momenta(kin.axle_b, rate, speed)
        st.h_w = dyn.angular_momentum_w(st, rate, speed)
        return st

    def _touching(self, st: State, kin) -> np.ndarray:
        _, _, pen, _, _ = self.dyn.contacts(st, kin)
        return pen > 0.0

    # ----------------------------------------------------------------- commands
    def set_wheel_command(self, mode: np.ndarray | int, setpoint: np.ndarray) -> None:
        """Hold a wheel command (MODE_TORQUE N m or MODE_VELOCITY rad/s), shape (N, 4)."""
        self.mode = np.broadcast_to(np.asarray(mode, dtype=int), (self.n,)).copy()
        self.setpoint = np.broadcast_to(np.asarray(setpoint, dtype=float), (self.n, 4)).copy()

    def set_steering_command(self, angle_rad: np.ndarray) -> None:
        """Hold steering angle commands [rad], shape (N, 4)."""
        self.steering_target = np.broadcast_to(np.asarray(angle_rad, dtype=float),
                                               (self.n, 4)).copy()

    # ----------------------------------------------------------------- stepping
    def frozen(self) -> np.ndarray:
        """(N,) True while a robot is still held by its fixture."""
        return self.time_s + 0.5 * self.dt_s < self.hold_until_s

    def step(self, count: int = 1) -> None:
        """Advance every robot by ``count`` physics steps."""
        for _ in range(count):
            frozen = self.frozen()
            if frozen.all():          # every robot on its fixture: nothing moves
                self.step_count += 1
                self.accel_w = np.zeros_like(self.accel_w)
                self._track(frozen, (self.state.q, self.kin.omega_b))
                continue
            new = self.dyn.step(self.state, self.dt_s, self.mode, self.setpoint,
                                self.steering_target, frozen, self.kin)
            self.step_count += 1
            kin = self.dyn.kinematics(new)
            v_imu = self.dyn.point_velocity_w(new, kin, self.dyn.imu_b)
            self.accel_w = (v_imu - self._imu_velocity_w) / self.dt_s
            self._imu_velocity_w = v_imu
            before = (self.state.q, self.kin.omega_b)
            self.state, self.kin = new, kin
            self._track(frozen, before)

    def _track(self, frozen: np.ndarray, before: tuple[np.ndarray, np.ndarray]) -> None:
        """Contact bookkeeping after a step; ``before`` is (q, omega_b) at its start, the
        last contact-free instant of a landing step."""
        t = self.time_s
        chassis = np.zeros(self.n, dtype=bool)
        if self.dyn.may_touch(self.state):
            _, _, pen, _, _ = self.dyn.contacts(self.state, self.kin)
            chassis = (self.dyn.chassis_contacts(self.state, self.kin)[2] > 0.0).any(axis=1)
        else:
            pen = np.full((self.n, 4), -1.0)
        touching = pen > 0.0
        any_touch = touching.any(axis=1) | chassis
        was_touch = self.in_contact.any(axis=1) | self.chassis_contact
        # airborne starts when the last contact ends or the fixture lets go
        start = (~any_touch & ~frozen) & (was_touch | np.isnan(self.airborne_since_s))
        # the last contact (or the fixture) was there at the start of this step
        self.airborne_since_s = np.where(start, t - self.dt_s, self.airborne_since_s)
        self.airborne_since_s = np.where(frozen, np.nan, self.airborne_since_s)
        landed = np.isfinite(self.touchdown_time_s)
        new_td = any_touch & ~landed & np.isfinite(self.airborne_since_s) & ~frozen
        if new_td.any():
            att = euler_from_quat(before[0])
            self.release_time_s = np.where(new_td, self.airborne_since_s, self.release_time_s)
            self.touchdown_time_s = np.where(new_td, t, self.touchdown_time_s)
            self.touch_attitude = np.where(new_td[:, None], att[:, :2], self.touch_attitude)
            self.touch_rate = np.where(new_td[:, None], before[1], self.touch_rate)
            self.first_wheel = np.where(new_td, np.argmax(np.where(touching, pen, -np.inf),
                                                          axis=1), self.first_wheel)
        landed = np.isfinite(self.touchdown_time_s)
        first = landed[:, None] & touching & np.isnan(self.contact_time_s)
        self.contact_time_s = np.where(first, t, self.contact_time_s)
        f_g = np.linalg.norm(self.accel_w - self.dyn.gravity_w, axis=1) / STANDARD_GRAVITY_M_S2
        self.peak_accel_g = np.where(landed, np.maximum(self.peak_accel_g, f_g),
                                     self.peak_accel_g)
        self.max_penetration_m = np.where(landed, np.maximum(self.max_penetration_m,
                                                             pen.max(axis=1)),
                                          self.max_penetration_m)
        self.in_contact = touching
        self.chassis_contact = chassis

    # ----------------------------------------------------------------- readings
    def imu_truth(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """True specific force (base_link, m/s^2), body rate (rad/s) and orientation.

        Specific force is the IMU point's mean acceleration over the last physics step
        less gravity, in the base frame: +9.81 on z at rest, about 0 in free fall.
        """
        f_w = self.accel_w - self.dyn.gravity_w
        f_b = to_base(self.kin.rot, f_w)
        return f_b, self.kin.omega_b.copy(), self.state.q.copy()

    def touchdown(self, i: int = 0) -> Optional[Touchdown]:
        """Robot i's landing record, or None before it has touched down."""
        if not np.isfinite(self.touchdown_time_s[i]):
            return None
        return Touchdown(
            release_time_s=float(self.release_time_s[i]),
            touchdown_time_s=float(self.touchdown_time_s[i]),
            roll_rad=float(self.touch_attitude[i, 0]), pitch_rad=float(self.touch_attitude[i, 1]),
            angular_velocity_rad_s=tuple(float(v) for v in self.touch_rate[i]),
            first_wheel=int(self.first_wheel[i]),
            contact_time_s=tuple(float(v) for v in self.contact_time_s[i]),
            peak_accel_g=float(self.peak_accel_g[i]),
            max_penetration_m=float(self.max_penetration_m[i]))

    def total_angular_momentum_w(self) -> np.ndarray:
        """Angular momentum about the CoM recomputed from the rates (a check on h_w)."""
        return self.dyn.angular_momentum_w(self.state, self.kin.omega_b, self.kin.wheel_speed)

    def base_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Base CoM position and velocity in the world (N, 3)."""
        return self.dyn.base_pose(self.state, self.kin)
