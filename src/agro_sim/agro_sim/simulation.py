"""A batch of simulated throws.

Initial states from scenarios, the fixed-step loop, IMU truth and touchdown
bookkeeping (no ROS imports). The sim node runs N = 1; Monte Carlo sweeps run N in one
go through the same code.

Two engines step the same equations: ``numba`` (agro_sim.kernel, compiled, the default) and
``numpy`` (agro_sim.dynamics, the vectorised reference the tests hold the kernel against).
The state and the bookkeeping live in packed arrays either way; ``state``, ``kin`` and the
touchdown arrays are read from them.
"""
from __future__ import annotations

import dataclasses
import os
from typing import Optional, Sequence

import numpy as np

from agro_common.robot_model import RobotParams, STANDARD_GRAVITY_M_S2, WHEEL_NAMES
from agro_common.rotations import euler_from_quat, quat_from_euler
from agro_control.landing_outcome import REST_WINDOW_S, TRUE_REST_RATE_RAD_S, TRUE_REST_SPEED_M_S
from agro_sim import kernel as K
from agro_sim.dynamics import (ContactParams, Dynamics, Kinematics, MODE_TORQUE, PAD_NEWTON_STEPS,
                               PART_NAMES, State, to_base, to_world)
from agro_sim.scenarios import Scenario
from agro_sim.terrain import PAD_STRAIN_CAP, PadParams, Terrain


@dataclasses.dataclass
class Touchdown:
    """What happened at one robot's first landing after release (sim time in s)."""

    release_time_s: float
    touchdown_time_s: float
    roll_rad: float
    pitch_rad: float
    angular_velocity_rad_s: tuple[float, float, float]
    first_wheel: int                                    # -1: a body part touched first
    contact_time_s: tuple[float, float, float, float]   # NaN: that wheel never touched
    peak_accel_g: float
    max_penetration_m: float
    peak_wheel_force_n: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    """Each wheel's peak contact force since touchdown [N] (wheel order)."""
    peak_part_force_n: tuple[float, ...] = (0.0,) * len(PART_NAMES)
    """Each body part's peak contact force since touchdown [N] (order of PART_NAMES)."""

    @property
    def body_strike(self) -> Optional[tuple[str, float]]:
        """The body part (not a tyre) that struck hardest and its peak force [N], or None."""
        k = int(np.argmax(self.peak_part_force_n))
        force = float(self.peak_part_force_n[k])
        return (PART_NAMES[k], force) if force > 0.0 else None

    @property
    def first_wheel_name(self) -> str:
        """Name of the first wheel to touch ('' when a body part touched first)."""
        return WHEEL_NAMES[self.first_wheel] if 0 <= self.first_wheel < 4 else ''

    @property
    def contact_spread_s(self) -> float:
        """Last minus first wheel contact time (NaN while a wheel has not touched)."""
        return float(np.max(self.contact_time_s) - np.min(self.contact_time_s))


def terrain_of(sc: Scenario, kind: Optional[str] = None,
               pad: Optional[PadParams] = None) -> Terrain:
    """Return the ground a scenario lands on.

    Its ledge and bumps, on the floor type ``kind`` (``rigid`` or ``pad``; None takes
    the scenario's ``terrain``, rigid if it has none).
    """
    kind = kind or getattr(sc, 'terrain', None) or 'rigid'
    return Terrain(ledge_height_m=sc.ledge_height_m, ledge_edge_x_m=sc.ledge_edge_x_m,
                   bumps=sc.bumps, kind=kind, pad=pad)


ENGINES = ('numba', 'numpy')
assert K.NPART == len(PART_NAMES), 'the kernel keeps one peak force per body part'
_STATE_SLICES = {'x_c': (K.XC, 3), 'v_c': (K.VC, 3), 'q': (K.Q, 4), 'h_w': (K.HW, 3),
                 'p': (K.P, 4), 'wheel_angle': (K.WA, 4), 'delta': (K.DL, 4),
                 'delta_dot': (K.DD, 4)}


def kernel_params(dyn: Dynamics, dt_s: float) -> tuple[np.ndarray, ...]:
    """Return the scalar and geometry arrays :func:`agro_sim.kernel.advance` takes for ``dyn``."""
    r, cp, t = dyn.robot, dyn.contact, dyn.terrain
    rp = np.zeros(K.NRP)
    rp[K.R_MB], rp[K.R_MW], rp[K.R_MT] = dyn.m_base_kg, dyn.m_wheel_kg, dyn.m_total_kg
    rp[K.R_JB:K.R_JB + 3] = np.diag(dyn.j_base)
    rp[K.R_CM], rp[K.R_RW], rp[K.R_JS], rp[K.R_JD] = dyn.c_m, dyn.r_wheel_m, dyn.j_spin, \
        dyn.j_diam
    rp[K.R_IMU:K.R_IMU + 3] = dyn.imu_b
    rp[K.R_TMAX], rp[K.R_W0] = r.motor_torque_limit_nm, r.motor_no_load_speed_rad_s
    rp[K.R_SMIN], rp[K.R_SMAX] = r.steering_min_rad, r.steering_max_rad
    rp[K.R_SRATE], rp[K.R_SACC] = r.steering_rate_limit_rad_s, r.steering_accel_limit_rad_s2
    rp[K.R_K], rp[K.R_C], rp[K.R_RAMP] = cp.stiffness_n_m, cp.damping_n_s_m, cp.damping_ramp_m
    rp[K.R_MU], rp[K.R_FD] = cp.friction_coefficient, cp.friction_damping_n_s_m
    rp[K.R_KV], rp[K.R_SG] = cp.wheel_velocity_gain_nm_s_rad, cp.servo_position_gain_1_s
    rp[K.R_LH], rp[K.R_LX], rp[K.R_HASL] = t.ledge_height_m, t.ledge_edge_x_m, float(t.has_ledge)
    rp[K.R_REACH], rp[K.R_TOP] = dyn._reach_m, dyn._top_m
    rp[K.R_PAD] = float(t.is_pad)
    if t.is_pad:
        rp[K.R_PADP:K.R_PADP + 8] = t.pad_params.as_array()
    else:
        rp[K.R_PADP:K.R_PADP + 8] = 1.0          # unused, but finite
    rp[K.R_CHA], rp[K.R_CHA2], rp[K.R_CHA3] = dyn.box_face_area_m2
    rp[K.R_CHZ], rp[K.R_CHZT] = dyn.chassis_z_b, dyn.chassis_top_b
    rp[K.R_CHH:K.R_CHH + 2] = dyn.chassis_half
    rp[K.R_G], rp[K.R_DT] = -dyn.gravity_w[2], dt_s
    rp[K.R_NEWTON], rp[K.R_CAP] = PAD_NEWTON_STEPS, PAD_STRAIN_CAP
    bumps = np.asarray(t.bumps, dtype=float).reshape(-1, 3)
    return (rp, np.ascontiguousarray(dyn.steer_pos_b, dtype=float),
            np.ascontiguousarray(dyn.side, dtype=float),
            np.ascontiguousarray(np.column_stack([dyn.body_points_b, dyn.body_area_m2,
                                                  dyn.body_part]), dtype=float), bumps)


class Simulation:
    """N robots stepping together at a fixed physics rate.

    :param robot: robot parameters.
    :param scenarios: one scenario per robot (all must share one terrain).
    :param contact: floor contact and actuator-loop settings.
    :param physics_rate_hz: integration rate (1 kHz or finer).
    :param terrain: floor type ``rigid`` or ``pad`` for every robot (None: each scenario's
        ``terrain``, rigid if it has none).
    :param pad: the pad's numbers (None: sim.yaml's ``pad.*``).
    :param engine: ``numba`` (compiled kernel) or ``numpy`` (the reference); None: the
        environment's ``AGRO_SIM_ENGINE``, else numba.
    :param parallel: spread the robots over numba's threads (None: for N >= 256).
    :param plants: one robot per scenario when the robots of the batch differ (the Monte
        Carlo's draws: inertias, motor and servo limits; None: every robot is ``robot``).
        Each robot's throw is then the one it would make alone in a batch of one (the
        kernel keeps a parameter row per robot). The numba engine only.
    """

    def __init__(self, robot: RobotParams, scenarios: Sequence[Scenario],
                 contact: Optional[ContactParams] = None,
                 physics_rate_hz: float = 1000.0, terrain: Optional[str] = None,
                 pad: Optional[PadParams] = None, engine: Optional[str] = None,
                 parallel: Optional[bool] = None,
                 plants: Optional[Sequence[RobotParams]] = None) -> None:
        if not scenarios:
            raise ValueError('at least one scenario')
        terrains = {terrain_of(sc, terrain, pad) for sc in scenarios}
        if len(terrains) != 1:
            raise ValueError('every scenario of one batch must share its terrain')
        if physics_rate_hz < 1000.0:
            raise ValueError('physics_rate_hz must be 1000 or more')
        engine = engine or os.environ.get('AGRO_SIM_ENGINE') or (
            'numba' if K.HAVE_NUMBA else 'numpy')
        if engine not in ENGINES:
            raise ValueError(f"engine '{engine}' unknown (choose from {', '.join(ENGINES)})")
        if engine == 'numba' and not K.HAVE_NUMBA:
            raise ValueError("engine 'numba' needs the numba package (requirements.lock)")
        self.engine = engine
        self.robot = robot
        self.scenarios = list(scenarios)
        ground = terrains.pop()
        self.dyn = Dynamics(robot, contact, ground)
        self.dt_s = 1.0 / physics_rate_hz
        self.step_count = 0
        n = self.n
        if plants is not None and len(plants) != n:
            raise ValueError(f'{len(plants)} plants for {n} scenarios: one each')
        # robots that share a plant share a Dynamics (the numpy arithmetic of the start)
        self._groups: list[tuple[np.ndarray, Dynamics]] = []
        if plants is None:
            self._groups.append((np.arange(n), self.dyn))
        else:
            reps: list[RobotParams] = []
            members: list[list[int]] = []
            for i, pl in enumerate(plants):
                for g, rep in enumerate(reps):
                    if rep is pl or rep == pl:
                        members[g].append(i)
                        break
                else:
                    reps.append(pl)
                    members.append([i])
            for rep, idx in zip(reps, members):
                dyn = self.dyn if rep == robot else Dynamics(rep, contact, ground)
                self._groups.append((np.array(idx), dyn))
        if len(self._groups) > 1 and engine != 'numba':
            raise ValueError("robots with different plants run on the 'numba' engine only")
        self.parallel = (n >= 256) if parallel is None else bool(parallel)
        self._y = np.zeros((n, K.NY))
        self._cmd = np.zeros((n, 9))
        self._bk = np.zeros((n, K.NBK))
        rp = np.zeros((n, K.NRP))
        bk = self._bk
        bk[:, K.HOLD] = [0.0 if sc.on_ground else sc.hold_time_s for sc in self.scenarios]
        bk[:, K.REL] = bk[:, K.TD] = np.nan
        bk[:, K.CT:K.CT + 4] = np.nan
        bk[:, K.FIRST] = -1
        for rows, dyn in self._groups:
            st = self._initial_state(dyn, [self.scenarios[i] for i in rows])
            self._y[rows] = self._packed_state(st)
            self._cmd[rows, 5:9] = st.delta
            kin = dyn.kinematics(st)
            touching = self._touching(dyn, st, kin)
            bk[rows, K.INC:K.INC + 4] = touching
            bk[rows, K.AIR] = np.where(touching.any(axis=1), np.nan, 0.0)
            bk[rows, K.VIMU:K.VIMU + 3] = dyn.point_velocity_w(st, kin, dyn.imu_b)
            bk[rows, K.OM:K.OM + 3] = kin.omega_b
            bk[rows, K.WS:K.WS + 4] = kin.wheel_speed
            bk[rows, K.ROT:K.ROT + 9] = kin.rot.reshape(-1, 9)
            args = kernel_params(dyn, self.dt_s)
            rp[rows] = args[0]
        self._cmd[:, 0] = MODE_TORQUE
        self._kin: Optional[Kinematics] = None
        self._kin_step = 0
        self._kernel_args = (rp,) + kernel_params(self.dyn, self.dt_s)[1:]
        self._no_trace = np.zeros((0, n, 10))
        self._rest_since = np.full(n, np.nan)

    # ----------------------------------------------------------------- rest
    def at_rest(self) -> np.ndarray:
        """(N,) the truth at rest now: the IMU point and the base nearly still.

        Bounds :data:`agro_control.landing_outcome.TRUE_REST_SPEED_M_S` and
        ``TRUE_REST_RATE_RAD_S``.
        """
        v = np.linalg.norm(self._bk[:, K.VIMU:K.VIMU + 3], axis=1)
        w = np.linalg.norm(self._bk[:, K.OM:K.OM + 3], axis=1)
        return (v < TRUE_REST_SPEED_M_S) & (w < TRUE_REST_RATE_RAD_S)

    def note_rest(self) -> np.ndarray:
        """Update and return (N,) since when each robot has been at rest [s] (NaN: moving).

        Call it once per sample (the sim node's IMU period, the closed loop's).
        """
        rest = self.at_rest()
        self._rest_since = np.where(rest, np.where(np.isnan(self._rest_since), self.time_s,
                                                   self._rest_since), np.nan)
        return self._rest_since.copy()

    @property
    def rest_since_s(self) -> np.ndarray:
        """(N,) since when each robot has been at rest [s], as of the last :meth:`note_rest`."""
        return self._rest_since.copy()

    def landing_over(self, limit_s: float) -> np.ndarray:
        """Return (N,) whether the landing is over.

        Touched down and at rest for REST_WINDOW_S (see :meth:`note_rest`), or ``limit_s``
        after the first contact.
        """
        td = self._bk[:, K.TD]
        t = self.time_s + 1e-9
        rested = np.isfinite(self._rest_since) & (t - self._rest_since >= REST_WINDOW_S)
        return np.isfinite(td) & (rested | (t >= td + limit_s))

    @property
    def n(self) -> int:
        """Number of robots."""
        return len(self.scenarios)

    @property
    def time_s(self) -> float:
        """Sim time [s] (an integer count of physics steps, so it never drifts)."""
        return self.step_count * self.dt_s

    # ----------------------------------------------------------------- packed arrays
    def _write_state(self, st: State) -> None:
        self._y[:] = self._packed_state(st)

    @staticmethod
    def _packed_state(st: State) -> np.ndarray:
        y = np.zeros((st.n, K.NY))
        for name, (col, width) in _STATE_SLICES.items():
            y[:, col:col + width] = getattr(st, name)
        return y

    @property
    def mixed(self) -> bool:
        """True when the robots of the batch have different plants (``plants``)."""
        return len(self._groups) > 1

    def _one_dyn(self, what: str) -> Dynamics:
        if self.mixed:
            raise ValueError(f'{what}: the robots of this batch have different plants')
        return self.dyn

    @property
    def state(self) -> State:
        """The batch state (a copy: stepping does not change it)."""
        return State(**{name: self._y[:, col:col + width].copy()
                        for name, (col, width) in _STATE_SLICES.items()})

    def _store_kin(self, kin: Kinematics) -> None:
        self._bk[:, K.OM:K.OM + 3] = kin.omega_b
        self._bk[:, K.WS:K.WS + 4] = kin.wheel_speed
        self._bk[:, K.ROT:K.ROT + 9] = kin.rot.reshape(-1, 9)

    @property
    def kin(self) -> Kinematics:
        """Rates, wheel speeds and geometry of the current state."""
        if self._kin is None or self._kin_step != self.step_count:
            st = self.state
            if not self.mixed:
                self._kin = self.dyn.kinematics(st)
            else:
                parts = [(idx, dyn.kinematics(_subset(st, idx))) for idx, dyn in self._groups]
                fields = {}
                for f in dataclasses.fields(Kinematics):
                    first = getattr(parts[0][1], f.name)
                    out = np.zeros((self.n,) + first.shape[1:])
                    for idx, k in parts:
                        out[idx] = getattr(k, f.name)
                    fields[f.name] = out
                self._kin = Kinematics(**fields)
            self._kin_step = self.step_count
        return self._kin

    @property
    def wheel_speed(self) -> np.ndarray:
        """(N, 4) wheel speeds of the current state [rad/s] (a copy).

        As the last step computed them (each robot with its own plant), what a wheel's
        encoder reads; cheaper than :attr:`kin` for a batch of different plants.
        """
        return self._bk[:, K.WS:K.WS + 4].copy()

    def retire(self, which: np.ndarray) -> None:
        """Stop stepping the robots ``which`` (N,) bool: their state and records stay.

        A batch runs until its last robot is done; a robot that is done no longer costs
        kernel time and its touchdown record (peak g, contact times) no longer changes, so
        it is the record it would have alone. The numba engine only skips them; the numpy
        reference still steps them.
        """
        self._bk[np.asarray(which, dtype=bool), K.RETIRED] = 1.0

    def _col(self, c: int, width: int = 0) -> np.ndarray:
        return self._bk[:, c] if width == 0 else self._bk[:, c:c + width]

    hold_until_s = property(lambda self: self._col(K.HOLD),
                            doc='(N,) sim time each robot is released [s]; a view: '
                            '``sim.hold_until_s[:] = t`` moves the release')
    airborne_since_s = property(lambda self: self._col(K.AIR).copy(),
                                doc='(N,) start of the current flight [s] (NaN: none)')
    release_time_s = property(lambda self: self._col(K.REL).copy(),
                              doc='(N,) release time of the first flight [s]')
    touchdown_time_s = property(lambda self: self._col(K.TD).copy(),
                                doc='(N,) first touchdown [s] (NaN: still airborne)')
    contact_time_s = property(lambda self: self._col(K.CT, 4).copy(),
                              doc='(N, 4) first contact of each wheel after touchdown [s]')
    touch_attitude = property(lambda self: self._col(K.ATT, 2).copy(),
                              doc='(N, 2) roll and pitch just before touchdown [rad]')
    touch_rate = property(lambda self: self._col(K.RATE, 3).copy(),
                          doc='(N, 3) body rate just before touchdown [rad/s]')
    first_wheel = property(lambda self: self._col(K.FIRST).astype(int),
                           doc='(N,) index of the first wheel down (-1: not yet, or a body part '
                           'touched first)')
    peak_accel_g = property(lambda self: self._col(K.PEAK).copy(),
                            doc='(N,) true peak specific force since touchdown [g]')
    peak_wheel_force_n = property(lambda self: self._col(K.WF, 4).copy(),
                                  doc='(N, 4) peak contact force of each wheel since '
                                  'touchdown [N]')
    peak_part_force_n = property(lambda self: self._col(K.BF, K.NPART).copy(),
                                 doc='(N, parts) peak contact force of each body part '
                                 '(PART_NAMES) since touchdown [N]')
    max_penetration_m = property(lambda self: self._col(K.MAXPEN).copy(),
                                 doc='(N,) deepest wheel penetration since touchdown [m]')
    in_contact = property(lambda self: self._col(K.INC, 4) > 0.5,
                          doc='(N, 4) wheels touching the ground now')
    chassis_contact = property(lambda self: self._col(K.CHC) > 0.5,
                               doc='(N,) chassis touching the ground now')
    accel_w = property(lambda self: self._col(K.ACC, 3).copy(),
                       doc="(N, 3) the IMU point's mean acceleration over the last step")

    @property
    def mode(self) -> np.ndarray:
        """(N,) wheel command modes held."""
        return self._cmd[:, 0].astype(int)

    @property
    def setpoint(self) -> np.ndarray:
        """(N, 4) wheel setpoints held (N m or rad/s)."""
        return self._cmd[:, 1:5].copy()

    @property
    def steering_target(self) -> np.ndarray:
        """(N, 4) steering commands held [rad]."""
        return self._cmd[:, 5:9].copy()

    # ----------------------------------------------------------------- start
    def _initial_state(self, dyn: Dynamics, sc: Sequence[Scenario]) -> State:
        n = len(sc)
        delta = np.array([s.steering_rad for s in sc], dtype=float)
        zeros3 = np.zeros((n, 3))
        q = quat_from_euler(np.array([s.roll_rad for s in sc]), np.array([s.pitch_rad
                                                                            for s in sc]),
                            np.array([s.yaw_rad for s in sc]))
        st = State(x_c=zeros3.copy(), v_c=np.array([s.velocity_m_s for s in sc], dtype=float),
                   q=q, h_w=zeros3.copy(), p=np.zeros((n, 4)), wheel_angle=np.zeros((n, 4)),
                   delta=delta, delta_dot=np.zeros((n, 4)))
        kin = dyn.kinematics(st)
        # place the lowest point of the robot (wheel discs and body): height_m above the
        # floor, or resting on the ground
        lowest = self.lowest_point_m(st, kin, dyn)
        base_x = np.array([s.start_x_m for s in sc])
        ground = dyn.terrain.height_m(base_x)
        sag = self._static_sag_m(dyn)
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

    def lowest_point_m(self, st: State, kin: Kinematics,
                       dyn: Optional[Dynamics] = None) -> np.ndarray:
        """Return the (N,) lowest world z of any wheel disc or body point of a state [m].

        ``dyn``: the robots' dynamics (default the batch's nominal one).
        """
        dyn = self.dyn if dyn is None else dyn
        centres = dyn.wheel_centres_w(st, kin)
        axle_w = to_world(kin.rot, kin.axle_b)
        down = -(np.array([0.0, 0.0, 1.0]) - axle_w[..., 2:3] * axle_w)
        norm = np.linalg.norm(down, axis=-1, keepdims=True)
        down /= np.where(norm > 0.0, norm, 1.0)           # a flat disc: its centre plane
        wheels = (centres + dyn.r_wheel_m * down)[..., 2].min(axis=1)
        rel_b = dyn.body_points_b[None] - kin.r_c_b[:, None, :]
        body = (st.x_c[:, None, :] + to_world(kin.rot, rel_b))[..., 2].min(axis=1)
        return np.minimum(wheels, body)

    @staticmethod
    def _static_sag_m(dyn: Dynamics) -> float:
        """How far a wheel sinks at rest carrying a quarter of the weight [m]."""
        load = dyn.robot.total_mass_kg * STANDARD_GRAVITY_M_S2 / 4.0
        if not dyn.terrain.is_pad:
            return load / dyn.contact.stiffness_n_m
        lo, hi = 0.0, dyn.terrain.pad_params.thickness_m
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            f = dyn.pad_wheel_force(np.array([mid]), np.array([0.0]))[0]
            lo, hi = (mid, hi) if f < load else (lo, mid)
        return 0.5 * (lo + hi)

    @staticmethod
    def _touching(dyn: Dynamics, st: State, kin) -> np.ndarray:
        _, _, pen, _, _ = dyn.contacts(st, kin)
        return pen > 0.0

    # ----------------------------------------------------------------- commands
    def set_wheel_command(self, mode: np.ndarray | int, setpoint: np.ndarray) -> None:
        """Hold a wheel command (MODE_TORQUE N m or MODE_VELOCITY rad/s), shape (N, 4)."""
        self._cmd[:, 0] = np.broadcast_to(np.asarray(mode, dtype=int), (self.n,))
        self._cmd[:, 1:5] = np.broadcast_to(np.asarray(setpoint, dtype=float), (self.n, 4))

    def set_steering_command(self, angle_rad: np.ndarray) -> None:
        """Hold steering angle commands [rad], shape (N, 4)."""
        self._cmd[:, 5:9] = np.broadcast_to(np.asarray(angle_rad, dtype=float), (self.n, 4))

    # ----------------------------------------------------------------- stepping
    def frozen(self) -> np.ndarray:
        """(N,) True while a robot is still held by its fixture."""
        return self.time_s + 0.5 * self.dt_s < self._bk[:, K.HOLD]

    def step(self, count: int = 1) -> None:
        """Advance every robot by ``count`` physics steps."""
        self._advance(int(count), self._no_trace)

    def step_traced(self, count: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance ``count`` steps and return the IMU truth after each (see :meth:`imu_truth`).

        Specific force (count, N, 3), rate (count, N, 3), q (count, N, 4).
        """
        trace = np.zeros((int(count), self.n, 10))
        self._advance(int(count), trace)
        return trace[..., 0:3], trace[..., 3:6], trace[..., 6:10]

    def _advance(self, count: int, trace: np.ndarray) -> None:
        if count <= 0:
            return
        if self.engine == 'numba':
            fn = K.advance_parallel if self.parallel else K.advance
            fn(self._y, self._cmd, self._bk, *self._kernel_args, self.step_count, count, trace)
            self.step_count += count
            self._kin = None
            return
        for s in range(count):
            self._step_numpy()
            if trace.shape[0]:
                trace[s, :, 0:3] = self._bk[:, K.FB:K.FB + 3]
                trace[s, :, 3:6] = self._bk[:, K.OM:K.OM + 3]
                trace[s, :, 6:10] = self._y[:, K.Q:K.Q + 4]

    def _step_numpy(self) -> None:
        """One step on the numpy reference (agro_sim.dynamics)."""
        bk = self._bk
        frozen = self.frozen()
        st, kin = self.state, self.kin
        before = (st.q, kin.omega_b)
        if frozen.all():          # every robot on its fixture: nothing moves
            self.step_count += 1
            bk[:, K.ACC:K.ACC + 3] = 0.0
            self._kin_step = self.step_count
        else:
            new = self.dyn.step(st, self.dt_s, self.mode, self.setpoint,
                                self.steering_target, frozen, kin)
            self.step_count += 1
            kin = self.dyn.kinematics(new)
            v_imu = self.dyn.point_velocity_w(new, kin, self.dyn.imu_b)
            bk[:, K.ACC:K.ACC + 3] = (v_imu - bk[:, K.VIMU:K.VIMU + 3]) / self.dt_s
            bk[:, K.VIMU:K.VIMU + 3] = v_imu
            self._write_state(new)
            self._kin, self._kin_step = kin, self.step_count
            st = new
        self._store_kin(kin)
        f_w = bk[:, K.ACC:K.ACC + 3] - self.dyn.gravity_w
        bk[:, K.FB:K.FB + 3] = to_base(kin.rot, f_w)
        self._track(st, kin, frozen, before)

    def _track(self, st: State, kin: Kinematics, frozen: np.ndarray,
               before: tuple[np.ndarray, np.ndarray]) -> None:
        """Contact bookkeeping after a step.

        ``before`` is (q, omega_b) at its start, the last contact-free instant of a
        landing step.
        """
        bk = self._bk
        t = self.time_s
        n = self.n
        chassis = np.zeros(n, dtype=bool)
        wheel_f = np.zeros((n, 4))
        part_f = np.zeros((n, len(PART_NAMES)))
        if self.dyn.may_touch(st):
            _, force, pen, _, _ = self.dyn.contacts(st, kin)
            _, c_force, c_pen, parts = self.dyn.chassis_contacts(st, kin)
            chassis = (c_pen > 0.0).any(axis=1)
            wheel_f = self.dyn.wheel_force_n(force)
            part_f = self.dyn.part_force_n(c_force, parts)
        else:
            pen = np.full((n, 4), -1.0)
        touching = pen > 0.0
        any_touch = touching.any(axis=1) | chassis
        was_touch = self.in_contact.any(axis=1) | self.chassis_contact
        airborne = bk[:, K.AIR]
        # airborne starts when the last contact ends or the fixture lets go
        start = (~any_touch & ~frozen) & (was_touch | np.isnan(airborne))
        # the last contact (or the fixture) was there at the start of this step
        airborne = np.where(start, t - self.dt_s, airborne)
        bk[:, K.AIR] = np.where(frozen, np.nan, airborne)
        landed = np.isfinite(bk[:, K.TD])
        new_td = any_touch & ~landed & np.isfinite(bk[:, K.AIR]) & ~frozen
        if new_td.any():
            att = euler_from_quat(before[0])
            bk[:, K.REL] = np.where(new_td, bk[:, K.AIR], bk[:, K.REL])
            bk[:, K.TD] = np.where(new_td, t, bk[:, K.TD])
            bk[:, K.ATT:K.ATT + 2] = np.where(new_td[:, None], att[:, :2],
                                              bk[:, K.ATT:K.ATT + 2])
            bk[:, K.RATE:K.RATE + 3] = np.where(new_td[:, None], before[1],
                                                bk[:, K.RATE:K.RATE + 3])
            first = np.where(touching.any(axis=1),
                             np.argmax(np.where(touching, pen, -np.inf), axis=1), -1)
            bk[:, K.FIRST] = np.where(new_td, first, bk[:, K.FIRST])
        landed = np.isfinite(bk[:, K.TD])
        ct = bk[:, K.CT:K.CT + 4]
        bk[:, K.CT:K.CT + 4] = np.where(landed[:, None] & touching & np.isnan(ct), t, ct)
        f_g = np.linalg.norm(bk[:, K.ACC:K.ACC + 3] - self.dyn.gravity_w,
                             axis=1) / STANDARD_GRAVITY_M_S2
        bk[:, K.PEAK] = np.where(landed, np.maximum(bk[:, K.PEAK], f_g), bk[:, K.PEAK])
        bk[:, K.MAXPEN] = np.where(landed, np.maximum(bk[:, K.MAXPEN], pen.max(axis=1)),
                                   bk[:, K.MAXPEN])
        bk[:, K.WF:K.WF + 4] = np.where(landed[:, None], np.maximum(bk[:, K.WF:K.WF + 4],
                                                                    wheel_f), bk[:, K.WF:K.WF + 4])
        bk[:, K.BF:K.BF + K.NPART] = np.where(
            landed[:, None], np.maximum(bk[:, K.BF:K.BF + K.NPART], part_f),
            bk[:, K.BF:K.BF + K.NPART])
        bk[:, K.INC:K.INC + 4] = touching
        bk[:, K.CHC] = chassis

    # ----------------------------------------------------------------- readings
    def imu_truth(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return the true specific force (base_link, m/s^2), body rate (rad/s), orientation.

        Specific force is the IMU point's mean acceleration over the last physics step
        less gravity, in the base frame: +9.81 on z at rest, about 0 in free fall.
        """
        if self.step_count == 0:
            f_w = self._bk[:, K.ACC:K.ACC + 3] - self.dyn.gravity_w
            return to_base(self.kin.rot, f_w), self.kin.omega_b.copy(), \
                self._y[:, K.Q:K.Q + 4].copy()
        return (self._bk[:, K.FB:K.FB + 3].copy(), self._bk[:, K.OM:K.OM + 3].copy(),
                self._y[:, K.Q:K.Q + 4].copy())

    def touchdown(self, i: int = 0) -> Optional[Touchdown]:
        """Robot i's landing record, or None before it has touched down."""
        bk = self._bk[i]
        if not np.isfinite(bk[K.TD]):
            return None
        rate = [float(v) for v in bk[K.RATE:K.RATE + 3]]
        ct = [float(v) for v in bk[K.CT:K.CT + 4]]
        wf = [float(v) for v in bk[K.WF:K.WF + 4]]
        return Touchdown(
            release_time_s=float(bk[K.REL]), touchdown_time_s=float(bk[K.TD]),
            roll_rad=float(bk[K.ATT]), pitch_rad=float(bk[K.ATT + 1]),
            angular_velocity_rad_s=(rate[0], rate[1], rate[2]),
            first_wheel=int(bk[K.FIRST]),
            contact_time_s=(ct[0], ct[1], ct[2], ct[3]),
            peak_accel_g=float(bk[K.PEAK]), max_penetration_m=float(bk[K.MAXPEN]),
            peak_wheel_force_n=(wf[0], wf[1], wf[2], wf[3]),
            peak_part_force_n=tuple(float(v) for v in bk[K.BF:K.BF + K.NPART]))

    def total_angular_momentum_w(self) -> np.ndarray:
        """Angular momentum about the CoM recomputed from the rates (a check on h_w)."""
        kin = self.kin
        return self._one_dyn('total_angular_momentum_w').angular_momentum_w(
            self.state, kin.omega_b, kin.wheel_speed)

    def base_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the base CoM position and velocity in the world (N, 3)."""
        return self._one_dyn('base_pose').base_pose(self.state, self.kin)

    def mechanical_energy_j(self) -> np.ndarray:
        """Return the (N,) kinetic plus gravitational energy [J].

        The floor is at z = 0; the energy stored in a compressed tyre or pad is not
        included. With the steering still the kinetic energy is 1/2 m v^2 + 1/2 (Omega .
        h_b + sum omega_i p_i).
        """
        st, kin = self.state, self.kin
        m = self._one_dyn('mechanical_energy_j').m_total_kg
        h_b = to_base(kin.rot, st.h_w)
        rot_e = 0.5 * (np.einsum('ni,ni->n', kin.omega_b, h_b)
                       + np.einsum('nw,nw->n', kin.wheel_speed, st.p))
        return (0.5 * m * np.einsum('ni,ni->n', st.v_c, st.v_c) + rot_e
                + m * STANDARD_GRAVITY_M_S2 * st.x_c[:, 2])


def _subset(st: State, idx: np.ndarray) -> State:
    return State(**{f.name: getattr(st, f.name)[idx] for f in dataclasses.fields(State)})


def warm_up(robot: RobotParams) -> float:
    """Compile (or load from the cache) the kernel's serial path now; returns the seconds it took.

    A setup step can call it so that the first simulated throw does not pay the one-off
    compile (``python -c 'from agro_bringup.param_files import robot_params;
    from agro_sim.simulation import warm_up; warm_up(robot_params())'``).
    """
    import time
    from agro_sim.scenarios import get_scenario
    t0 = time.perf_counter()
    if K.HAVE_NUMBA:
        Simulation(robot, [get_scenario('drop')]).step(1)
    return time.perf_counter() - t0
