#!/usr/bin/env python3
"""Measure how fast the freefall detector can be without firing on the ground (issue 13.5).

Two parts, both on the simulator core with IMU noise on (no ROS):

1. **Ground drives.** Teleop over bumps with hard stops (the whole-graph bumps test's
   schedule: full speed, stop, full speed, stop, reverse), the stop times jittered by the
   drive's seed so the brakes bite at every phase of a bump, at several speeds, bump heights
   and lengths. The IMU stream of each drive is recorded once; the candidate detectors run
   on it afterwards (exact: on the ground the mode manager's command does not depend on the
   detector until it fires). For each detector and drive: whether it fired, and the
   margin (how much longer the statistic would have had to hold to fire). The longest
   true flight (all wheels and the chassis off the floor, from the simulator) is printed
   beside it: a trigger during a flight longer than the detection delay is a real fall.
2. **Throws.** Debounces of 40, 35 and 30 ms (and ``--threshold``/``--debounce``) in the
   batch closed loop (the graph's nodes' core classes, ``agro_bringup.closed_loop``, the
   ``pd`` law): detection delay (from the release the IMU shows, and from the simulator's
   true release) and the touchdown attitude, on the drop, the ledge (both also from
   driving), the drive-off and the hand throw; a FREEFALL before the release (during the
   arm swing) is reported as EARLY.

``--latency-s`` and ``--accel-bias-m-s2`` set the simulated IMU's latency and
accelerometer bias (every axis) for both parts, for a real sensor's figures.

3. **The still hold** (the mode manager's default since issue 13.5): a fall that starts
   after 0.2 s of standing still waits 10 ms, any other 40 ms. On the same drives: whether
   it fired where the 40 ms alone does not, and how long the robot had been still up to
   any dip below the threshold; and, on a synthetic hand held still and then pulled down
   (the simulator has no hand), the weakest pull that fires, beside the 40 ms alone.

Detectors of part 1 (each on |f|, the measured specific force, 200 Hz samples):

- ``debounce T D``: |f| < T on every sample for D, timed from the first sample below T
  (the mode manager's ModeMachine; T 3.0 m/s^2, D 40 ms before issue 13).
- ``mean T W``: the mean of |f| over the last W samples below T.
- ``cusum K H``: S = max(0, S + K - |f|) per sample, fires at S >= H (a CUSUM for a drop
  of the mean of |f| below K).

    eval "$(./agro env)" && . install/local_setup.bash   # from the repository root
    python tools/detector_study.py [--quick] [--seeds 8] [--throw-seeds 3] [--json FILE]

``--quick``: the test's own bumps at 2.5 m/s only, three seeds, and the throws.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import time
from typing import Callable, Optional, Sequence

import numpy as np

from agro_bringup.closed_loop import LoopConfig, run_batch
from agro_bringup.envelope import default_setting, scenario_of
from agro_control.ground_drive import GroundDrive, GroundDriveConfig, ModeCommander
from agro_control.mode_machine import ModeState
from agro_common.robot_model import RobotParams
from agro_sim.dynamics import ContactParams
from agro_sim.imu_model import ImuModel, ImuNoise
from agro_sim.scenarios import get_scenario
from agro_sim.simulation import Simulation

DRIVE_S = 10.0
OPERATOR_EVERY = 10          # /cmd_vel at 20 Hz on 200 Hz samples
JOINT_EVERY = 5              # steering state at 40 Hz


# ------------------------------------------------------------------------------ drives
@dataclasses.dataclass(frozen=True)
class Drive:
    """One teleop drive over bumps: speed, bump shape, the seed that jitters the stops."""

    speed_m_s: float
    bump_height_m: float
    bump_length_m: float
    seed: int

    def label(self) -> str:
        return (f'{self.speed_m_s:.1f} m/s, bumps {self.bump_height_m * 100:.0f} cm x '
                f'{self.bump_length_m:.1f} m')

    def schedule(self) -> Callable[[float], float]:
        """Operator's forward speed: the bumps test's, stops moved by up to 0.75 s (seed > 0)."""
        rng = np.random.default_rng(self.seed)
        j1, j2 = (0.0, 0.0) if self.seed == 0 else rng.uniform(-0.75, 0.75, 2)
        t1, t3, v = 3.0 + j1, 7.5 + j2, self.speed_m_s

        def s(t: float) -> float:
            if t < t1:
                return v
            if t < t1 + 1.5:
                return 0.0
            if t < t3:
                return v
            if t < t3 + 1.0:
                return 0.0
            return -0.6 * v
        return s


def record_drives(drives: Sequence[Drive], setting,
                  with_rate: bool = False) -> tuple[np.ndarray, ...]:
    """Drive them (one batch per bump shape); return |f| (K, N) and the true flight (K, N).

    With ``with_rate`` also |body rate| (K, N) [rad/s], as the IMU measured it, last.
    """
    robot = RobotParams.from_mapping(setting.robot)
    p = setting.sim
    per_s = 1.0 / p['imu_rate_hz']
    sub = int(round(p['physics_rate_hz'] / p['imu_rate_hz']))
    k_total = int(round(DRIVE_S / per_s))
    f_all = np.zeros((k_total, len(drives)))
    air_all = np.zeros((k_total, len(drives)), dtype=bool)
    w_all = np.zeros((k_total, len(drives)))
    shapes = sorted({(d.bump_height_m, d.bump_length_m) for d in drives})
    for shape in shapes:
        idx = [i for i, d in enumerate(drives) if (d.bump_height_m, d.bump_length_m) == shape]
        h, length = shape
        sc = dataclasses.replace(get_scenario('bumps'),
                                 bumps=tuple((1.0 + 1.5 * i, length, h) for i in range(60)))
        n = len(idx)
        sim = Simulation(robot, [sc] * n, ContactParams.from_mapping(p), p['physics_rate_hz'],
                         parallel=False)
        imu = ImuModel(ImuNoise.from_mapping(p), sim.dt_s, seed=1000 + idx[0])
        imu.record(*sim.imu_truth())
        gcfg = GroundDriveConfig.from_mapping(setting.mode)
        cmds = [ModeCommander(GroundDrive(robot, gcfg)) for _ in range(n)]
        for c in cmds:
            c.on_transition(ModeState.GROUND, ModeState.GROUND, True)
        schedules = [drives[i].schedule() for i in idx]
        for k in range(k_total):
            f_tr, w_tr, q_tr = sim.step_traced(sub)
            for j in range(sub):
                imu.record(f_tr[j], w_tr[j], q_tr[j])
            t = (k + 1) * per_s
            reading = imu.read()
            f_all[k, idx] = np.linalg.norm(reading.linear_acceleration, axis=1)
            w_all[k, idx] = np.linalg.norm(reading.angular_velocity, axis=1)
            air_all[k, idx] = ~sim._touching(sim.dyn, sim.state, sim.kin).any(axis=1)
            if (k + 1) % JOINT_EVERY == 0:
                for i, c in enumerate(cmds):
                    c.measured_steering_rad = sim.state.delta[i].copy()
            mode = np.zeros(n, dtype=int)
            setpoint = np.zeros((n, 4))
            steer = sim.state.delta.copy()
            for i, c in enumerate(cmds):
                cmd = c.command(ModeState.GROUND, True, t)
                mode[i], setpoint[i] = int(cmd.wheel_mode), cmd.wheel_setpoint
                if not cmd.hold_steering:
                    steer[i] = cmd.steering_rad
            if (k + 1) % OPERATOR_EVERY == 0:
                for i, c in enumerate(cmds):
                    c.drive.set_cmd_vel(t, float(schedules[i](t)), 0.0, 0.0)
            sim.set_wheel_command(mode, setpoint)
            sim.set_steering_command(steer)
    return (f_all, air_all, w_all) if with_rate else (f_all, air_all)


def longest_run(b: np.ndarray) -> np.ndarray:
    """Longest run of True down axis 0, per column (samples)."""
    best = np.zeros(b.shape[1], dtype=int)
    cur = np.zeros(b.shape[1], dtype=int)
    for row in b:
        cur = np.where(row, cur + 1, 0)
        best = np.maximum(best, cur)
    return best


# --------------------------------------------------------------------------- detectors
@dataclasses.dataclass(frozen=True)
class Detector:
    """A freefall statistic on |f| and its trigger level (see the module text)."""

    kind: str          # debounce | mean | cusum
    a: float           # T [m/s^2] (debounce, mean) or K [m/s^2] (cusum)
    b: float           # D [s] (debounce), W [samples] (mean), H [m/s^2 samples] (cusum)

    def label(self) -> str:
        if self.kind == 'debounce':
            return f'debounce |f| < {self.a:g} for {self.b * 1e3:.0f} ms'
        if self.kind == 'mean':
            return f'mean of {self.b:.0f} |f| < {self.a:g}'
        return f'cusum K {self.a:g} H {self.b:g}'

    def delay_s(self, period_s: float) -> float:
        """Delay from the first free-fall sample to the trigger, for |f| ~ 0 [s]."""
        if self.kind == 'debounce':
            return math.ceil(self.b / period_s - 1e-6) * period_s
        if self.kind == 'mean':
            return (self.b - 1) * period_s
        return (math.ceil(self.b / self.a - 1e-9) - 1) * period_s

    def margin(self, f: np.ndarray) -> np.ndarray:
        """Per column: the statistic's peak as a fraction of its trigger level (>= 1 fires)."""
        if self.kind == 'debounce':
            # held time of the longest run, in samples, against the debounce in samples
            held = np.maximum(longest_run(f < self.a) - 1, 0).astype(float)
            need = math.ceil(self.b / PERIOD_S - 1e-6)
            return held / need if need else np.where(held > 0, np.inf, 0.0)
        if self.kind == 'mean':
            w = int(self.b)
            c = np.cumsum(np.vstack([np.zeros((1, f.shape[1])), f]), axis=0)
            mean = (c[w:] - c[:-w]) / w
            # fraction of the way from g down to the threshold
            g = 9.80665
            return (g - mean.min(axis=0)) / (g - self.a)
        s = np.zeros(f.shape[1])
        peak = np.zeros(f.shape[1])
        for row in f:
            s = np.maximum(0.0, s + self.a - row)
            peak = np.maximum(peak, s)
        return peak / self.b


PERIOD_S = 0.005


# ------------------------------------------------------------------------------ throws
THROWS = (
    ('drop', {'scenario': 'drop'}),
    ('drop, from driving', {'scenario': 'drop', 'from_driving': True}),
    ('ledge', {'scenario': 'ledge'}),
    ('ledge, from driving', {'scenario': 'ledge', 'from_driving': True}),
    ('drive-off', {'scenario': 'drive-off'}),
    ('throw (arm swing)', {'scenario': 'throw'}),
)


def run_throws(setting, mode: dict, seeds: Sequence[int]) -> list[dict]:
    """Run the throws with the pd law and these mode parameters; one row per throw and seed."""
    cfg_base = dict(robot=RobotParams.from_mapping(setting.robot),
                    control={**setting.control, 'enabled': True},
                    mode={**setting.mode, **mode}, sim=setting.sim)
    rows = []
    for seed in seeds:
        cfg = LoopConfig(**cfg_base, seed=seed, after_touchdown_s=0.3, max_sim_time_s=8.0)
        # one terrain per batch: the drive-off has a ledge, the others a flat floor
        for group in ([t for t in THROWS if t[1]['scenario'] != 'drive-off'],
                      [t for t in THROWS if t[1]['scenario'] == 'drive-off']):
            figs = run_batch(cfg, [scenario_of(c) for _, c in group])
            for (name, _), f in zip(group, figs):
                td = f.get('true_touchdown') or {}
                d_imu = f.get('detection_delay_s')
                true = None
                if d_imu is not None and td.get('release_time_s') is not None:
                    true = f['release_time_s'] + d_imu - td['release_time_s']
                seq = f.get('mode_sequence') or []
                rows.append({'throw': name, 'seed': seed, 'delay_imu_s': d_imu,
                             'delay_true_s': true, 'angle_deg': _angle(td),
                             'early': seq.count('FREEFALL') != 1 or true is None or true < 0,
                             'mode_sequence': seq})
    return rows


def _angle(td: dict) -> Optional[float]:
    if not td:
        return None
    return math.degrees(max(abs(td['roll_rad']), abs(td['pitch_rad'])))


# -------------------------------------------------------------------------------- main
TEST_DRIVE = Drive(2.5, 0.05, 0.5, 0)
"""test/test_ground.py's bumps drive: the bumps scenario, its schedule (seed 0: no jitter)."""


def sweep_drives(quick: bool, seeds: int) -> list[Drive]:
    """Return the drives: the bumps test's own, then faster, higher and shorter bumps."""
    if quick:
        return [Drive(2.5, 0.05, 0.5, s) for s in range(3)]
    out = []
    for h, length in ((0.05, 0.5), (0.04, 0.5), (0.06, 0.5), (0.05, 0.3)):
        for v in (2.0, 2.5, 3.0, 3.5):
            out += [Drive(v, h, length, s) for s in range(seeds)]
    return out


def candidates() -> list[Detector]:
    out = [Detector('debounce', t, d * 1e-3) for t in (3.0, 2.0, 1.5, 1.0)
           for d in range(10, 45, 5)]
    out += [Detector('mean', t, w) for t in (3.0, 1.5) for w in range(3, 10)]
    out += [Detector('cusum', k, k * n) for k in (3.0, 2.0) for n in range(3, 10)]
    return out


BASELINE = Detector('debounce', 3.0, 0.04)


def ground_report(drives: Sequence[Drive], f: np.ndarray, air: np.ndarray) -> dict:
    """Print and return the hops of each kind of drive and what each detector makes of them."""
    flights_ms = longest_run(air) * PERIOD_S * 1e3
    groups: dict[str, list[int]] = {}
    for i, d in enumerate(drives):
        groups.setdefault(d.label(), []).append(i)
    runs = {t: longest_run(f < t) for t in THRESHOLDS}
    print('\nGround drives, IMU noise on (worst over the seeds): the longest true flight, the '
          'longest run of |f| < T [samples of 5 ms] and so the shortest debounce that rides '
          "it out; the 40 ms detector's peak (held / needed, >= 1 fires)")
    base = BASELINE.margin(f)
    doc: dict = {'drives': [dataclasses.asdict(d) for d in drives],
                 'flight_ms': flights_ms.tolist(), 'groups': [], 'candidates': []}
    for label, idx in groups.items():
        r = {t: int(runs[t][idx].max()) for t in THRESHOLDS}
        cells = ', '.join(f'|f| < {t:g}: {r[t]} -> {r[t] * PERIOD_S * 1e3:.0f} ms'
                          for t in THRESHOLDS)
        print(f'  {label} ({len(idx)} drives): flight {flights_ms[idx].max():.0f} ms; {cells}; '
              f'40 ms at {base[idx].max():.2f}')
        doc['groups'].append({'drive': label, 'drives': len(idx),
                              'flight_ms': float(flights_ms[idx].max()),
                              'runs': {str(t): r[t] for t in THRESHOLDS},
                              'baseline_peak': float(base[idx].max())})
    quiet = base < 1.0          # the drives the 40 ms detector rides out
    print(f'\nThe {int(quiet.sum())} drives (of {len(drives)}) the 40 ms detector rides out: '
          'the fastest detector of each kind that rides them all out too (delay for |f| ~ 0)')
    best: dict[str, tuple[Detector, float]] = {}
    for det in candidates():
        m = det.margin(f)
        worst = float(m[quiet].max()) if quiet.any() else 0.0
        doc['candidates'].append({'detector': det.label(), 'delay_s': det.delay_s(PERIOD_S),
                                  'fired_on_quiet': int((m[quiet] >= 1).sum()),
                                  'fired': int((m >= 1).sum()), 'worst_quiet': worst})
        key = f'{det.kind} {det.a:g}'
        if worst < 1.0 and (key not in best or det.delay_s(PERIOD_S)
                            < best[key][0].delay_s(PERIOD_S)):
            best[key] = (det, worst)
    for det, worst in best.values():
        print(f'  {det.label():<34} {det.delay_s(PERIOD_S) * 1e3:3.0f} ms (peak {worst:.2f})')
    return doc


THRESHOLDS = (3.0, 1.5)


def machine_fires(mode: dict, f: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Per drive: whether the mode machine (these mode parameters, armed) entered FREEFALL."""
    from agro_control.batch_mode_machine import FREEFALL, BatchModeMachine
    from agro_control.mode_machine import ModeConfig
    n = f.shape[1]
    m = BatchModeMachine(ModeConfig.from_mapping(mode), n, armed=True)
    fired = np.zeros(n, dtype=bool)
    zeros = np.zeros(n)
    for k in range(f.shape[0]):
        changed, _ = m.update((k + 1) * PERIOD_S, np.stack([f[k], zeros, zeros], axis=1),
                              np.stack([w[k], zeros, zeros], axis=1))
        fired |= changed & (m.state == FREEFALL)
    return fired


STILL = {'freefall_still_time_s': 0.2, 'freefall_still_debounce_s': 0.01,
         'freefall_still_rate_rad_s': 0.2, 'freefall_still_accel_tolerance_m_s2': 1.0}
"""The still-hold detector measured here (mode manager parameters; the rest as configured)."""


def still_report(setting, drives: Sequence[Drive], f: np.ndarray, w: np.ndarray,
                 air: np.ndarray) -> dict:
    """Run the still-hold detector on every drive; how long was the robot still before a dip."""
    mode = {**setting.mode, **STILL}
    fired = machine_fires(mode, f, w)
    base = machine_fires({**setting.mode, 'freefall_still_time_s': 0.0}, f, w)
    # the longest still run that ended at the start of a run of |f| < threshold
    g = 9.80665
    still = (w < STILL['freefall_still_rate_rad_s']) & \
        (np.abs(f - g) < STILL['freefall_still_accel_tolerance_m_s2'])
    below = f < setting.mode['freefall_threshold_m_s2']
    run = np.zeros(f.shape[1], dtype=int)
    worst = np.zeros(f.shape[1], dtype=int)
    for k in range(f.shape[0]):
        starts = below[k] & (k > 0) & ~below[k - 1] if k else below[k]
        worst = np.where(starts, np.maximum(worst, run), worst)
        run = np.where(still[k], run + 1, 0)
    print(f"\nStill-hold detector ({', '.join(f'{k} {v:g}' for k, v in STILL.items())}): fired on "
          f'{int(fired.sum())} of {len(drives)} drives ({int((fired & ~base).sum())} that the '
          f'same without the still hold rides out); the longest still run before any dip '
          f'below the threshold: {worst.max() * PERIOD_S * 1e3:.0f} ms (needed '
          f"{STILL['freefall_still_time_s'] * 1e3:.0f} ms)")
    return {'fired': int(fired.sum()), 'fired_more': int((fired & ~base).sum()),
            'longest_still_before_dip_s': float(worst.max() * PERIOD_S)}


def backswing_report(setting) -> dict:
    """Find the weakest pull down of a hand held still (a back swing) that fires.

    Synthetic (the simulator has no hand): 0.5 s still, then a downward hand acceleration
    a(u) = a_peak sin^2(pi u) over T, no rotation, UM7-like noise on |f|.
    """
    from agro_control.mode_machine import ModeConfig, ModeMachine, ModeState
    g = 9.80665
    rng = np.random.default_rng(0)
    out = {}
    print('\nA hand held still, then pulled down over T (synthetic): the weakest peak pull [g] '
          'that fires')
    for name, mode in (('40 ms', {**setting.mode, 'freefall_still_time_s': 0.0}),
                       ('still hold', {**setting.mode, **STILL})):
        cfg = ModeConfig.from_mapping(mode)
        cells = []
        for dur in (0.1, 0.2, 0.3):
            weakest = None
            for peak in np.arange(0.60, 1.50, 0.01):
                m = ModeMachine(cfg, armed=True)
                t = 0.0
                fired = False
                for k in range(int((0.5 + dur) / PERIOD_S)):
                    t = (k + 1) * PERIOD_S
                    u = (t - 0.5) / dur
                    a = peak * g * math.sin(math.pi * u) ** 2 if 0.0 <= u <= 1.0 else 0.0
                    fz = g - a + rng.normal(0.0, 0.0392)
                    tr = m.update(t, (rng.normal(0.0, 0.0392), rng.normal(0.0, 0.0392), fz),
                                  (0.0, 0.0, 0.0))
                    if tr is not None and tr.state == ModeState.FREEFALL:
                        fired = True
                        break
                if fired:
                    weakest = float(peak)
                    break
            cells.append(weakest)
            out[f'{name}, T {dur:g} s'] = weakest
        print(f'  {name}: ' + ', '.join(f'T {d:g} s: {c:.2f} g' if c else f'T {d:g} s: none'
                                        for d, c in zip((0.1, 0.2, 0.3), cells)))
    return out


def throw_report(setting, modes: dict[str, dict], seeds: Sequence[int]) -> dict:
    """Print and return the throws for each named set of mode parameters."""
    doc = {}
    rows = {name: run_throws(setting, m, seeds) for name, m in modes.items()}
    names = list(modes)
    print(f'\nThrows, pd law, IMU noise on, seeds {list(seeds)}: detection delay from the '
          'IMU release / from the true release [ms], touchdown max(|roll|, |pitch|) [deg] '
          '(mean over the seeds)')
    print('  ' + ' | '.join(['throw'] + names))
    for throw, _ in THROWS:
        cells = []
        for name in names:
            r = [x for x in rows[name] if x['throw'] == throw]
            early = sum(x['early'] for x in r)
            ok = [x for x in r if not x['early']]

            def mean(key: str) -> float:
                return float(np.mean([x[key] for x in ok])) if ok else float('nan')
            cells.append(f"{mean('delay_imu_s') * 1e3:.1f} / {mean('delay_true_s') * 1e3:.1f} ms,"
                         f" {mean('angle_deg'):.2f} deg" + (f' ({early} EARLY)' if early else ''))
        print('  ' + ' | '.join([throw] + cells))
    for name in names:
        doc[name] = rows[name]
    return doc


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--quick', action='store_true', help="the test's bumps only, 3 seeds")
    ap.add_argument('--seeds', type=int, default=8, help='drives per speed and bump shape')
    ap.add_argument('--throw-seeds', type=int, default=3, help='IMU seeds per throw')
    ap.add_argument('--threshold', type=float, default=None,
                    help='another detector to throw with, beside 40, 35 and 30 ms at 3 m/s^2: '
                    'freefall_threshold_m_s2 [m/s^2]')
    ap.add_argument('--debounce', type=float, default=None,
                    help='... and freefall_debounce_s [s]')
    ap.add_argument('--latency-s', type=float, default=None, help='IMU latency [s]')
    ap.add_argument('--accel-bias-m-s2', type=float, default=None,
                    help='accelerometer bias on every axis [m/s^2]')
    ap.add_argument('--json', help='write everything measured to this file')
    args = ap.parse_args(argv)
    t0 = time.monotonic()
    setting = default_setting(noise=True)
    if args.latency_s is not None:
        setting.sim['imu.latency_s'] = args.latency_s
    if args.accel_bias_m_s2 is not None:
        setting.sim['imu.accel_bias_m_s2'] = [args.accel_bias_m_s2] * 3
    drives = sweep_drives(args.quick, args.seeds)
    f, air, w = record_drives(drives, setting, with_rate=True)
    doc = {'ground': ground_report(drives, f, air)}
    doc['still'] = still_report(setting, drives, f, w, air)
    doc['backswing'] = backswing_report(setting)
    test = drives.index(TEST_DRIVE)
    print(f"\nThe bumps test's own drive ({TEST_DRIVE.label()}, its schedule): the 40 ms "
          f'detector peaked at {BASELINE.margin(f)[test]:.2f}, a true flight of '
          f"{doc['ground']['flight_ms'][test]:.0f} ms")
    settings = {f'{d * 1e3:.0f} ms': {'freefall_threshold_m_s2': 3.0, 'freefall_debounce_s': d,
                                      'freefall_still_time_s': 0.0}
                for d in (0.04, 0.035, 0.03)}
    settings['still hold'] = {'freefall_threshold_m_s2': 3.0, 'freefall_debounce_s': 0.04,
                              **STILL}
    if args.debounce is not None or args.threshold is not None:
        t = args.threshold if args.threshold is not None else 3.0
        d = args.debounce if args.debounce is not None else 0.04
        settings[f'{t:g} m/s^2, {d * 1e3:.0f} ms'] = {'freefall_threshold_m_s2': t,
                                                      'freefall_debounce_s': d,
                                                      'freefall_still_time_s': 0.0}
    doc['throws'] = throw_report(setting, settings, range(args.throw_seeds))
    print(f'\n{time.monotonic() - t0:.0f} s wall')
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as fh:
            json.dump(doc, fh, indent=1, default=float)
    return 0


if __name__ == '__main__':
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'bench'))
    from results import run_recorded
    sys.exit(run_recorded('detector_study', main))
