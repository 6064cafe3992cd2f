"""Throw scenarios as data, and the one table of their overrides (no ROS imports).

Airborne scenarios hold the robot still for ``hold_time_s`` (a fixture: pose, steering
and wheel speeds frozen, so the IMU reads 1 g and the graph settles in GROUND), then
release it with ``height_m`` between its lowest point and the floor, so an uncontrolled
drop from h touches down at sqrt(2 h / g). Ground scenarios start at rest on the ground.

A scenario with ``swing_peak_accel_g`` > 0 is thrown, not dropped: for the last
:attr:`HandSwing.duration_s` of the hold a hand swings the robot from rest up to its
release velocity and body rates (:class:`HandSwing`), so the IMU sees the arm's several g
before the free fall, as on a real throw.

:data:`OVERRIDES` is the one place a scenario value can be changed from outside: each
:class:`Override` is an ``agro throw`` option, a parameter of the sim node and a key of
:func:`apply_overrides`, with its unit and physical range. Adding one is one entry there.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable, Mapping, Optional

import numpy as np

from agro_control.kinematics import steering_from_alpha_beta
from agro_common.robot_model import STANDARD_GRAVITY_M_S2
from agro_common.rotations import quat_from_euler, quat_multiply

FREEFALL_ALPHA_RAD = math.pi / 4
"""The steering alpha a robot is held at before release: the paper's isotropic
configuration, the attitude controller's default ``freefall_alpha_rad`` (a test keeps the
two equal). beta = 0: delta = (a, -a, a, -a)."""

FREEFALL_STEERING_RAD: tuple[float, float, float, float] = tuple(
    float(d) for d in steering_from_alpha_beta(FREEFALL_ALPHA_RAD, 0.0))  # type: ignore
DRIVING_STEERING_RAD = (0.0, 0.0, 0.0, 0.0)

TERRAINS = ('rigid', 'pad')
"""Ground types a scenario can land on: the rigid floor, a compliant landing pad."""

SUPPORTED_TERRAINS = ('rigid', 'pad')
"""Those this simulator has (the pad is refused with a clear message until it exists)."""


@dataclasses.dataclass(frozen=True)
class Scenario:
    """One throw: where and how the robot starts, and the ground it lands on."""

    name: str
    description: str
    height_m: float = 0.0                          # lowest point above the floor at release
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0
    rate_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0)   # body rates at release
    velocity_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)  # world CoM velocity
    steering_rad: tuple[float, float, float, float] = FREEFALL_STEERING_RAD
    wheel_speed_rad_s: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)  # at release
    # (0 for the paper's cases: with the steering at 45 deg, far from the driving angle,
    # the ground drive holds the wheels still, so the operator's speed does not spin them)
    hold_time_s: float = 0.5                       # on the fixture after arming
    on_ground: bool = False                        # start at rest on the ground instead
    start_x_m: float = 0.0                         # world x of the base at the start
    ledge_height_m: float = 0.0                    # raised floor for x < ledge_edge_x_m
    ledge_edge_x_m: float = 0.0
    bumps: tuple[tuple[float, float, float], ...] = ()  # (start_x_m, length_m, height_m)
    operator_speed_m_s: float = 0.0                # /cmd_vel forward speed the operator holds
    terrain: str = 'rigid'                         # one of TERRAINS (the pad: sim pad.*)
    swing_peak_accel_g: float = 0.0                # hand swing before release (0: none)

    def __post_init__(self) -> None:
        if self.height_m < 0 or self.hold_time_s < 0 or self.swing_peak_accel_g < 0:
            raise ValueError(f'scenario {self.name}: height_m, hold_time_s and '
                             'swing_peak_accel_g must be >= 0')
        if self.terrain not in TERRAINS:
            raise ValueError(f"scenario {self.name}: terrain '{self.terrain}' is not one of "
                             f"{', '.join(TERRAINS)}")
        if len(self.steering_rad) != 4 or len(self.wheel_speed_rad_s) != 4:
            raise ValueError(f'scenario {self.name}: four steering angles and wheel speeds')


def _deg(v: float) -> float:
    return math.radians(v)


SCENARIOS: dict[str, Scenario] = {
    'drop': Scenario(
        name='drop', description="the paper's drop experiment: 0.85 m, roll 16 deg, "
        'pitch -23 deg, at rest, wheels at alpha = 45 deg',
        height_m=0.85, roll_rad=_deg(16.0), pitch_rad=_deg(-23.0)),
    'pad-drop': Scenario(
        name='pad-drop', description="the paper's drop experiment as it was run: 0.85 m, "
        'roll 16 deg, pitch -23 deg, at rest, wheels at alpha = 45 deg, onto a foam pad',
        height_m=0.85, roll_rad=_deg(16.0), pitch_rad=_deg(-23.0), terrain='pad'),
    'ledge': Scenario(
        name='ledge', description="the paper's ledge simulation: 1.2 m, 2.5 m/s forward, "
        'roll -25 deg, pitch 25 deg, wheels at alpha = 45 deg, operator still asking 2.5 m/s',
        height_m=1.2, roll_rad=_deg(-25.0), pitch_rad=_deg(25.0), velocity_m_s=(2.5, 0.0, 0.0),
        operator_speed_m_s=2.5),
    'drive-off': Scenario(
        name='drive-off', description='level driving at 2.5 m/s off a 1.2 m ledge, '
        'steering at 0 as the wheels leave the edge',
        on_ground=True, hold_time_s=0.0, steering_rad=DRIVING_STEERING_RAD, start_x_m=-2.0,
        ledge_height_m=1.2, ledge_edge_x_m=0.0, operator_speed_m_s=2.5),
    'flat-drop': Scenario(
        name='flat-drop', description='a level drop from 0.85 m, wheels at alpha = 45 deg',
        height_m=0.85),
    'ground': Scenario(
        name='ground', description='at rest on a flat floor', on_ground=True, hold_time_s=0.0,
        steering_rad=DRIVING_STEERING_RAD),
    # 5 cm humps 0.5 m long (a speed-bump profile). Shorter 5 cm bumps taken at 2.5 m/s
    # throw the robot into real hops of 30-50 ms, which no accelerometer test can tell from
    # the first 50 ms of a fall.
    'bumps': Scenario(
        name='bumps', description='on a floor with 5 cm x 0.5 m bumps every 1.5 m from x = 1 m',
        on_ground=True, hold_time_s=0.0, steering_rad=DRIVING_STEERING_RAD,
        bumps=tuple((1.0 + 1.5 * i, 0.5, 0.05) for i in range(12))),
    # A person throwing AGRO over a garden wall: released from the hand at 1.8 m (above a
    # 1.6 m wall), rising at 2 m/s, 2 m/s forward and spinning about all three axes, after
    # an arm swing peaking at 3 g; it lands on the far side, below the release point. (At
    # three times these rates the rotors saturate for the whole fall and it lands 30 deg
    # off: docs/SIMULATOR.md, "Throws as thrown".)
    'throw': Scenario(
        name='throw', description='thrown over a wall: a 3 g arm swing, released at 1.8 m '
        'rising at 2 m/s, 2 m/s forward, roll 10 deg, pitch -15 deg, spinning 20/-30/45 '
        'deg/s (roll/pitch/yaw)',
        height_m=1.8, roll_rad=_deg(10.0), pitch_rad=_deg(-15.0),
        rate_rad_s=(_deg(20.0), _deg(-30.0), _deg(45.0)), velocity_m_s=(2.0, 0.0, 2.0),
        swing_peak_accel_g=3.0, hold_time_s=1.0),
}


def scenario_names() -> list[str]:
    """Names of the built-in scenarios."""
    return list(SCENARIOS)


def get_scenario(name: str) -> Scenario:
    """Return a built-in scenario by name; ValueError listing the names otherwise."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ValueError(f"unknown scenario '{name}' (choose from {', '.join(SCENARIOS)})") \
            from None



# ----------------------------------------------------------------------------- the hand
@dataclasses.dataclass(frozen=True)
class HandSwing:
    """A hand throwing the robot.

    From rest on the fixture to the scenario's release velocity and body rates,
    rigidly held (kinematics only, no ROS imports).

    The hand's acceleration follows a raised-cosine pulse, a(u) = 2 sin^2(pi u) v_rel / T
    over u = (t - t0) / T in [0, 1]: it starts and ends at zero (a hand lets go near its top
    speed) and peaks at ``peak_accel_g``, which fixes T = 2 |v_rel| / a_peak. The body rates
    ramp up the same way about a fixed body axis, so the attitude at release is the
    scenario's and the gyro sees the wrist's spin-up. Times are relative to release (t <= 0).
    """

    velocity_w: np.ndarray        # release velocity of the CoM, world [m/s]
    rate_b: np.ndarray            # release body rates [rad/s]
    q_release: np.ndarray         # attitude at release [x, y, z, w]
    imu_b: np.ndarray             # IMU position in base_link [m]
    peak_accel_g: float

    @classmethod
    def of(cls, sc: 'Scenario', imu_position_m) -> Optional['HandSwing']:
        """Return the scenario's swing, or None when it is dropped.

        None: no swing, or nothing to accelerate to.
        """
        v = np.asarray(sc.velocity_m_s, dtype=float)
        if sc.swing_peak_accel_g <= 0.0 or not np.any(v) and not np.any(sc.rate_rad_s):
            return None
        q = quat_from_euler(np.array([sc.roll_rad]), np.array([sc.pitch_rad]),
                            np.array([sc.yaw_rad]))[0]
        return cls(v, np.asarray(sc.rate_rad_s, dtype=float), q,
                   np.asarray(imu_position_m, dtype=float), float(sc.swing_peak_accel_g))

    @property
    def duration_s(self) -> float:
        """T: how long the swing lasts (at least 50 ms, for a pure spin-up)."""
        a = self.peak_accel_g * STANDARD_GRAVITY_M_S2
        return max(0.05, 2.0 * float(np.linalg.norm(self.velocity_w)) / a)

    def _phase(self, t_s: float) -> tuple[float, float, float]:
        """(s, ds/du, integral of s from u to 1) of the velocity ramp at time t."""
        u = min(1.0, max(0.0, 1.0 + t_s / self.duration_s))
        two_pi = 2.0 * math.pi
        s = u - math.sin(two_pi * u) / two_pi
        p = 2.0 * math.sin(math.pi * u) ** 2
        # integral of s from u to 1 (s(u) = u - sin(2 pi u) / (2 pi))
        rest = 0.5 * (1.0 - u * u) + (1.0 - math.cos(two_pi * u)) / (two_pi ** 2)
        return s, p, rest

    def imu_truth(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return specific force, body rate and attitude at the IMU at t_s <= 0 before release.

        Specific force at the IMU [m/s^2, base_link], body rate [rad/s] and attitude [x,
        y, z, w] (t_s before the swing: at rest).
        """
        T = self.duration_s
        s, p, rest = self._phase(t_s)
        rate = self.rate_b * s
        alpha = self.rate_b * p / T
        # attitude: the release attitude turned back about the fixed body axis by the angle
        # still to come, |w_rel| T * integral_u^1 s
        norm = float(np.linalg.norm(self.rate_b))
        if norm > 0.0:
            back = -norm * T * rest
            axis = self.rate_b / norm
            dq = np.concatenate([axis * math.sin(0.5 * back), [math.cos(0.5 * back)]])
            q = quat_multiply(self.q_release[None], dq[None])[0]
        else:
            q = self.q_release.copy()
        x, y, z, w = q
        rot = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        a_w = self.velocity_w * p / T
        g_w = np.array([0.0, 0.0, -STANDARD_GRAVITY_M_S2])
        r = self.imu_b
        f_b = rot.T @ (a_w - g_w) + np.cross(alpha, r) + np.cross(rate, np.cross(rate, r))
        return f_b, rate, q


# ----------------------------------------------------------------------------- overrides
TOP_SPEED_M_S = 11.4
"""The robot's top speed on the ground (the paper's 11.4 m/s; robot.yaml's no-load speed
times the wheel radius, which a test keeps equal): the limit of the horizontal speeds."""

MAX_HEIGHT_M = 4.0
"""Highest release (or ledge) a scenario may have: a hand above a wall or a first-floor
window; 4 m falls in 0.9 s and lands at 8.9 m/s."""

MAX_RATE_DEG_S = 720.0
"""Fastest body rate at release: two turns a second, a hard wrist spin (the UM7 gyro's
full scale is 2000 deg/s)."""

MAX_UP_SPEED_M_S = 5.0
"""Fastest vertical release speed: 5 m/s up climbs 1.3 m more before it falls."""

MAX_SWING_G = 10.0
"""Strongest arm swing before release [g]."""

MAX_HOLD_S = 60.0
"""Longest time on the fixture after arming before release [s]."""


def _airborne(sc: 'Scenario') -> Optional[str]:
    return 'starts at rest on the ground' if sc.on_ground else None


def _ledge_or_airborne(sc: 'Scenario') -> Optional[str]:
    if sc.on_ground and sc.ledge_height_m <= 0.0:
        return 'starts on a flat floor (no ledge, no release height)'
    return None


def _anywhere(sc: 'Scenario') -> Optional[str]:
    return None


def _set_component(field: str, i: int, convert: Callable[[float], float]
                   ) -> Callable[['Scenario', float], dict]:
    """Make an override that sets component ``i`` of the vector ``field`` to ``convert(v)``."""
    def apply(sc: 'Scenario', v: float) -> dict:
        values = list(getattr(sc, field))
        values[i] = convert(v)
        return {field: tuple(values)}
    return apply


def _set_rate(i: int) -> Callable[['Scenario', float], dict]:
    return _set_component('rate_rad_s', i, _deg)


def _set_velocity(i: int) -> Callable[['Scenario', float], dict]:
    return _set_component('velocity_m_s', i, float)


def _forward(sc: 'Scenario', v: float) -> dict:
    out = {'operator_speed_m_s': float(v)}
    if not sc.on_ground:
        out.update(_set_velocity(0)(sc, v))
    return out


def _height(sc: 'Scenario', v: float) -> dict:
    return {'ledge_height_m': float(v)} if sc.on_ground else {'height_m': float(v)}


def _terrain(sc: 'Scenario', v: str) -> dict:
    if v not in SUPPORTED_TERRAINS:
        raise ValueError(f"the '{v}' terrain is not in this simulator yet (have: "
                         f"{', '.join(SUPPORTED_TERRAINS)})")
    return {'terrain': v}


@dataclasses.dataclass(frozen=True)
class Override:
    """One value of a scenario that can be changed from outside.

    An ``agro throw`` option (``flag``), a read-only parameter of the sim node
    (``name``) and a key of :func:`apply_overrides`, with its unit and physical range.

    :param kind: 'float' (a number in [low, high]), 'bool' (a switch, false keeps the
        scenario) or 'choice' (one of ``choices``).
    :param applies: None when the override makes sense for a scenario, else why not.
    :param apply: the scenario fields it changes, from the checked value.
    """

    name: str
    flag: str
    help: str
    apply: Callable[['Scenario', Any], dict]
    unit: str = ''
    low: Optional[float] = None
    high: Optional[float] = None
    kind: str = 'float'
    choices: tuple[str, ...] = ()
    metavar: Optional[str] = None
    applies: Callable[['Scenario'], Optional[str]] = _anywhere

    def range_text(self) -> str:
        """Return the allowed values, for help texts and errors."""
        if self.kind == 'float':
            return f'[{self.low:g}, {self.high:g}] {self.unit}'.rstrip()
        if self.kind == 'choice':
            return ' or '.join(self.choices)
        return 'true or false'

    def check(self, value: Any, label: Optional[str] = None) -> Any:
        """Return the value, normalised, or a one-line ValueError.

        The error names ``label`` (default: the parameter name) and the allowed values.
        """
        label = label or self.name
        if self.kind == 'bool':
            if not isinstance(value, bool):
                raise ValueError(f'{label} {value!r}: must be true or false')
            return value
        if self.kind == 'choice':
            if value not in self.choices:
                raise ValueError(f'{label} {value!r}: must be one of {self.range_text()}')
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f'{label} {value!r}: must be a number')
        value = float(value)
        if not math.isfinite(value) or not self.low <= value <= self.high:
            raise ValueError(f'{label} {value:g}: must be within {self.range_text()}')
        return value


OVERRIDES: tuple[Override, ...] = (
    Override('from_driving', '--from-driving', 'start with the steering at 0 (driving) '
             'instead of the freefall configuration', kind='bool',
             apply=lambda sc, v: {'steering_rad': DRIVING_STEERING_RAD} if v else {}),
    Override('height_m', '--height', 'height of the lowest point above the floor at '
             'release (the ledge height for drive-off)', unit='m', low=0.0,
             high=MAX_HEIGHT_M, metavar='M', apply=_height, applies=_ledge_or_airborne),
    Override('roll_deg', '--roll', 'roll at release', unit='deg', low=-180.0, high=180.0,
             metavar='DEG', apply=lambda sc, v: {'roll_rad': _deg(v)}, applies=_airborne),
    Override('pitch_deg', '--pitch', 'pitch at release', unit='deg', low=-90.0, high=90.0,
             metavar='DEG', apply=lambda sc, v: {'pitch_rad': _deg(v)}, applies=_airborne),
    Override('roll_rate_deg_s', '--roll-rate', 'body roll rate at release', unit='deg/s',
             low=-MAX_RATE_DEG_S, high=MAX_RATE_DEG_S, metavar='DEG_S', apply=_set_rate(0),
             applies=_airborne),
    Override('pitch_rate_deg_s', '--pitch-rate', 'body pitch rate at release',
             unit='deg/s', low=-MAX_RATE_DEG_S, high=MAX_RATE_DEG_S, metavar='DEG_S',
             apply=_set_rate(1), applies=_airborne),
    Override('yaw_rate_deg_s', '--yaw-rate', 'body yaw rate at release', unit='deg/s',
             low=-MAX_RATE_DEG_S, high=MAX_RATE_DEG_S, metavar='DEG_S', apply=_set_rate(2),
             applies=_airborne),
    Override('forward_speed_m_s', '--forward-speed', 'forward speed at release (world x) '
             "and the operator's /cmd_vel", unit='m/s', low=-TOP_SPEED_M_S,
             high=TOP_SPEED_M_S, metavar='M_S', apply=_forward),
    Override('side_speed_m_s', '--side-speed', 'sideways speed at release (world y, left '
             'positive)', unit='m/s', low=-TOP_SPEED_M_S, high=TOP_SPEED_M_S,
             metavar='M_S', apply=_set_velocity(1), applies=_airborne),
    Override('up_speed_m_s', '--up-speed', 'vertical speed at release (up positive)',
             unit='m/s', low=-MAX_UP_SPEED_M_S, high=MAX_UP_SPEED_M_S, metavar='M_S',
             apply=_set_velocity(2), applies=_airborne),
    Override('swing_accel_g', '--swing', 'peak acceleration of the arm swing before '
             'release (0: dropped, no swing)', unit='g', low=0.0, high=MAX_SWING_G,
             metavar='G', apply=lambda sc, v: {'swing_peak_accel_g': float(v)},
             applies=_airborne),
    Override('hold_time_s', '--hold-time', 'time on the fixture after arming before '
             'release', unit='s', low=0.0, high=MAX_HOLD_S, metavar='S',
             apply=lambda sc, v: {'hold_time_s': float(v)}, applies=_airborne),
    Override('terrain', '--terrain', 'what the robot lands on: the rigid floor or a '
             'compliant landing pad', kind='choice', choices=TERRAINS, apply=_terrain),
)
"""Every scenario override, in the order of ``agro throw --help``."""

OVERRIDES_BY_NAME: dict[str, Override] = {o.name: o for o in OVERRIDES}


def apply_overrides(sc: Scenario, values: Mapping[str, Any], *,
                    label: Callable[[Override], str] = lambda o: o.name) -> Scenario:
    """Return the scenario with ``values`` ({override name: value}) applied.

    Each is checked against its range and against the scenario. A one-line ValueError
    names the first bad one by ``label(override)`` (the CLI passes the flag).
    """
    unknown = [n for n in values if n not in OVERRIDES_BY_NAME]
    if unknown:
        raise ValueError(f"unknown scenario override '{unknown[0]}' (known: "
                         f"{', '.join(OVERRIDES_BY_NAME)})")
    changes: dict = {}
    for o in OVERRIDES:                 # table order: the result does not depend on theirs
        if o.name not in values:
            continue
        value = o.check(values[o.name], label(o))
        reason = o.applies(sc)
        if reason is not None:
            raise ValueError(f"{label(o)} does not apply to scenario '{sc.name}': it {reason}")
        try:
            changes.update(o.apply(dataclasses.replace(sc, **changes), value))
        except ValueError as exc:
            raise ValueError(f'{label(o)} {value}: {exc}') from None
    out = dataclasses.replace(sc, **changes)
    swing = HandSwing.of(out, (0.0, 0.0, 0.0))
    if swing is not None and swing.duration_s > out.hold_time_s + 1e-9:
        raise ValueError(f"scenario '{sc.name}': the {swing.duration_s:.3f} s arm swing does "
                         f'not fit in the {out.hold_time_s:g} s hold; hold longer or swing '
                         'harder')
    return out
