"""``agro envelope``: which throws and drive-offs AGRO survives, and how sure we are.

Four sweeps on the graph's closed loop (:mod:`agro_bringup.closed_loop`), controllers side
by side (``--laws``: ``off``, the paper's ``pd``, ``min-time``; default ``off,pd``):

- ``throw``: release height x roll x pitch (optionally rates and vertical speed), from the
  paper's drop (wheels preset at 45 deg). Heat maps of the touchdown attitude error, the
  body rate at touchdown, whether all four wheels landed within 30 ms, and the peak g.
- ``drive-off``: forward speed x ledge height, steering at 0 as the wheels leave the edge
  (the tip over the edge is simulated). For each ledge height: the speeds that land on
  four wheels within the success angle.
- ``monte-carlo``: one scenario, N draws of what is uncertain on the real robot (the
  "estimate" parameters of robot.yaml within stated spreads, IMU noise, bias and latency,
  the detection delay): the success rate with its 95 % (Wilson) interval and the
  parameters ranked by how much they move the touchdown error (Spearman's rank
  correlation). ``--paper`` runs the paper's four cases (drop and ledge, preset and from
  driving) on the same draws and prints, per case and law, the 95th percentile of the
  touchdown error and body rate with a distribution-free 95 % interval (issue 13's
  robustness targets: 2 deg, 0.3 rad/s).
- ``tumble``: the paper's cases and the garden-wall throw with an initial rate about one
  axis at a time (roll, pitch, yaw; up to 90 deg/s): per cell each law's touchdown error,
  whether min-time lands within 2 deg and, where not, whether it beats pd.

Cells are grouped into chunks (one simulator batch each: throws that share a terrain and a
robot step together); chunks run in worker processes (``--workers``), or as tasks on a Dask
cluster (``--dask ADDRESS``) with identical results, and finished chunks are cached on disk
so an interrupted sweep resumes where it stopped.
"""
from __future__ import annotations

import argparse
import concurrent.futures
import csv
import dataclasses
import hashlib
import json
import math
import os
import sys
import time
from typing import Any, Iterable, Optional, Sequence

import numpy as np

SUCCESS_ANGLE_DEG = 10.0
SUCCESS_SPREAD_S = 0.05
FOUR_WHEELS_S = 0.03
"""The throw heat maps' "all four wheels within 30 ms"."""

LAWS = ('off', 'pd', 'min-time')
"""Controllers a sweep can run side by side (``--laws``): the controller off, the
attitude controller's ``law`` pd and min-time."""

DEFAULT_LAWS = ('off', 'pd')
"""Those it runs unless told (``tumble``: pd and min-time)."""

PAPER_FOUR = (('drop', False), ('drop', True), ('ledge', False), ('ledge', True))
"""The paper's four cases: the drop and the ledge, wheels preset at 45 deg and from driving."""

TARGET_ERROR_DEG = 2.0
TARGET_RATE_RAD_S = 0.3
"""Issue 13's robustness targets at touchdown (the 95th percentile over the spreads)."""


class EnvelopeError(Exception):
    """A one-line error for the user."""


# ----------------------------------------------------------------------------- ranges
def _height_max_m() -> float:
    """Give the highest start height the simulator takes [m].

    The highest start the simulator takes (its ``height_m`` override's range): a sweep
    refuses more at once instead of failing inside a worker.
    """
    from agro_sim.scenarios import OVERRIDES
    return float(next(o.high for o in OVERRIDES if o.name == 'height_m'))


def parse_range(text: str, name: str, lo: float, hi: float) -> list[float]:
    """Parse ``START:STOP:COUNT`` (inclusive, evenly spaced), ``A,B,C`` or one value.

    Each value within [lo, hi] (the unit of the matching ``agro throw`` option).
    """
    try:
        if ':' in text:
            a, b, c = text.split(':')
            count = int(c)
            if count < 1 or count > 1000:
                raise EnvelopeError(f'--{name}: COUNT must be 1..1000, got {count}')
            values = list(np.linspace(float(a), float(b), count))
        else:
            values = [float(v) for v in text.split(',') if v.strip()]
    except ValueError:
        raise EnvelopeError(f"--{name}: '{text}' is not START:STOP:COUNT or a list of "
                            'numbers') from None
    if not values:
        raise EnvelopeError(f'--{name}: no values')
    for v in values:
        if not math.isfinite(v) or not lo <= v <= hi:
            raise EnvelopeError(f'--{name}: {v:g} is outside [{lo:g}, {hi:g}]')
    return [float(v) for v in values]


# ----------------------------------------------------------------------------- setting
@dataclasses.dataclass(frozen=True)
class Setting:
    """What every chunk needs to run (picklable, so a Dask worker gets all of it).

    The parameter files' values, read once in the process that starts the sweep.
    """

    robot: dict[str, Any]
    control: dict[str, Any]
    mode: dict[str, Any]
    sim: dict[str, Any]
    noise: bool = True
    seed: int = 0
    success_angle_deg: float = SUCCESS_ANGLE_DEG
    success_spread_s: float = SUCCESS_SPREAD_S

    def key(self) -> str:
        """Return a digest of everything that changes a result (the cache key's base)."""
        text = json.dumps(dataclasses.asdict(self), sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def default_setting(noise: bool = True, seed: int = 0, **success: float) -> Setting:
    """Return the project's parameter files, as the graph's nodes would read them."""
    from agro_control.param_spec import defaults
    from agro_bringup.param_files import node_values, robot_params
    from agro_sim.sim_params import PARAMS as SIM_PARAMS
    sim = {**defaults(SIM_PARAMS), **node_values('sim')}
    sim['imu.noise'] = bool(noise)
    return Setting(robot=robot_params().as_dict(),
                   control=dict(node_values('attitude_controller')),
                   mode=dict(node_values('mode_manager')),
                   sim=sim, noise=noise, seed=seed, **success)


# ----------------------------------------------------------------------------- chunks
@dataclasses.dataclass(frozen=True)
class Chunk:
    """Cells that run as one batch: one law, one robot, one terrain.

    :param cells: each cell's inputs under ``agro throw``'s option names.
    :param robot_overrides: robot.yaml fields replaced for the simulated robot only (the
        controller keeps the nominal model: the robot differs from what we believe).
    :param sim_overrides, mode_overrides: the same for the sim's and mode manager's values.
    """

    sweep: str
    law: str
    cells: tuple[dict[str, Any], ...]
    robot_overrides: tuple[tuple[str, Any], ...] = ()
    sim_overrides: tuple[tuple[str, Any], ...] = ()
    mode_overrides: tuple[tuple[str, Any], ...] = ()
    seed: int = 0

    def key(self, setting: Setting) -> str:
        text = json.dumps([setting.key(), code_digest(), dataclasses.asdict(self)],
                          sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:24]


_CODE_DIGEST: list[str] = []


def code_digest() -> str:
    """Return a digest of the code a chunk's result depends on.

    The sources of agro_control, agro_sim and this package's closed loop: a cached chunk is
    not reused once a law, the simulator or the loop has changed.
    """
    if not _CODE_DIGEST:
        import agro_bringup
        import agro_control
        import agro_sim
        files = []
        for pkg in (agro_control, agro_sim):
            root = os.path.dirname(os.path.abspath(pkg.__file__))
            files += [os.path.join(root, f) for f in sorted(os.listdir(root))
                      if f.endswith('.py')]
        here = os.path.dirname(os.path.abspath(agro_bringup.__file__))
        files += [os.path.join(here, f) for f in ('closed_loop.py', 'metrics.py',
                                                  'envelope.py')]
        h = hashlib.sha256()
        for path in files:
            with open(path, 'rb') as f:
                h.update(os.path.basename(path).encode() + b'\0' + f.read())
        _CODE_DIGEST.append(h.hexdigest()[:16])
    return _CODE_DIGEST[0]


def scenario_of(cell: dict[str, Any]):
    """Return the simulator scenario of a cell, built exactly as ``agro throw`` builds it.

    It is built from the same options (so a cell can be re-run through the graph with
    those options).
    """
    from agro_sim.scenarios import OVERRIDES_BY_NAME, apply_overrides, get_scenario
    values = {('height_m' if k == 'ledge_height_m' else k): v for k, v in cell.items()
              if v is not None and (k == 'ledge_height_m' or k in OVERRIDES_BY_NAME)}
    if not values.get('from_driving', True):
        del values['from_driving']
    if values.get('up_speed_m_s') == 0.0:
        del values['up_speed_m_s']
    return apply_overrides(get_scenario(cell['scenario']), values)


def run_chunk(setting: Setting, chunk: Chunk) -> list[dict[str, Any]]:
    """Run one chunk; each cell comes back with its inputs, figures and ``success``."""
    from agro_bringup.closed_loop import LoopConfig, landed_level, run_batch, success
    from agro_control.robot_model import RobotParams
    nominal = RobotParams.from_mapping(setting.robot)
    plant = RobotParams.from_mapping({**setting.robot, **dict(chunk.robot_overrides)})
    if chunk.law not in LAWS:
        raise EnvelopeError(f"law '{chunk.law}': choose from {', '.join(LAWS)}")
    control = {**setting.control, 'enabled': chunk.law != 'off',
               'law': 'min-time' if chunk.law == 'min-time' else 'pd'}
    cfg = LoopConfig(robot=nominal, plant=plant, control=control,
                     mode={**setting.mode, **dict(chunk.mode_overrides)},
                     sim={**setting.sim, **dict(chunk.sim_overrides)},
                     seed=chunk.seed, after_touchdown_s=0.5,
                     max_sim_time_s=12.0 if chunk.sweep == 'drive-off' else 6.0)
    scenarios = [scenario_of(c) for c in chunk.cells]
    out = []
    for cell, figs in zip(chunk.cells, run_batch(cfg, scenarios)):
        td = figs.get('true_touchdown') or {}
        spread = td.get('contact_spread_s')
        row = {**cell, 'law': chunk.law, **{k: v for k, v in figs.items()
                                             if k != 'true_touchdown'}}
        row['true_roll_deg_at_touchdown'] = math.degrees(td['roll_rad']) if td else None
        row['true_pitch_deg_at_touchdown'] = math.degrees(td['pitch_rad']) if td else None
        row['true_peak_accel_g'] = td.get('peak_accel_g')
        row['true_rate_rad_s_at_touchdown'] = (
            float(np.linalg.norm(td['angular_velocity_rad_s'])) if td else None)
        row['four_wheels_within_30ms'] = bool(spread is not None and math.isfinite(spread)
                                              and spread <= FOUR_WHEELS_S)
        row['landed_level'] = landed_level(figs, max_angle_deg=setting.success_angle_deg,
                                           max_spread_s=setting.success_spread_s)
        row['success'] = success(figs, rated_force_n=plant.wheel_rated_force_n)
        out.append(_clean(row))
    return out


def _clean(row: dict[str, Any]) -> dict[str, Any]:
    def c(v: Any) -> Any:
        if isinstance(v, (np.floating, np.integer)):
            v = v.item()
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, (list, tuple)):
            return [c(x) for x in v]
        return v
    return {k: c(v) for k, v in row.items()}


# ----------------------------------------------------------------------------- running
class Progress:
    """A one-line progress bar with ETA on stderr.

    Only where stderr is a terminal, or every 10 % otherwise.
    """

    def __init__(self, total: int, label: str, stream=None) -> None:
        self.total, self.label, self.done = max(total, 1), label, 0
        self.stream = stream or sys.stderr
        self.start = time.monotonic()
        self.tty = hasattr(self.stream, 'isatty') and self.stream.isatty()
        self._last_tenth = -1

    def add(self, n: int) -> None:
        self.done += n
        frac = self.done / self.total
        elapsed = time.monotonic() - self.start
        eta = elapsed / frac - elapsed if frac > 0 else float('nan')
        bar = '#' * int(30 * frac)
        text = (f'[agro envelope {self.label}] [{bar:<30}] {self.done}/{self.total} cells, '
                f'{elapsed:.0f} s, ETA {eta:.0f} s')
        if self.tty:
            print('\r' + text, end='' if self.done < self.total else '\n', file=self.stream,
                  flush=True)
        elif int(10 * frac) > self._last_tenth:
            self._last_tenth = int(10 * frac)
            print(text, file=self.stream, flush=True)


def _cache_path(cache_dir: str, setting: Setting, chunk: Chunk) -> str:
    return os.path.join(cache_dir, f'{chunk.key(setting)}.json')


def run_chunks(setting: Setting, chunks: Sequence[Chunk], *, workers: int = 1,
               dask_address: Optional[str] = None, cache_dir: Optional[str] = None,
               progress: Optional[Progress] = None) -> list[list[dict[str, Any]]]:
    """Every chunk's cells, in the order given; cached chunks are read, not run."""
    results: list[Optional[list[dict[str, Any]]]] = [None] * len(chunks)
    todo = []
    for i, ch in enumerate(chunks):
        path = _cache_path(cache_dir, setting, ch) if cache_dir else None
        if path and os.path.isfile(path):
            try:
                with open(path, encoding='utf-8') as f:
                    results[i] = json.load(f)
                if progress:
                    progress.add(len(ch.cells))
                continue
            except (OSError, ValueError):
                pass        # a damaged cache file: run the chunk again
        todo.append(i)

    def finish(i: int, cells: list[dict[str, Any]]) -> None:
        results[i] = cells
        if cache_dir:
            path = _cache_path(cache_dir, setting, chunks[i])
            tmp = path + '.tmp'
            with open(tmp, 'w', encoding='utf-8') as f:
                json.dump(cells, f)
            os.replace(tmp, path)
        if progress:
            progress.add(len(chunks[i].cells))

    if dask_address:
        try:
            from distributed import Client, as_completed
        except ImportError:
            raise EnvelopeError('--dask needs the distributed package (pip install '
                                'distributed)') from None
        try:
            client = Client(dask_address, timeout=10)
        except (OSError, TimeoutError) as exc:
            raise EnvelopeError(f'--dask {dask_address}: cannot connect ({exc})') from None
        try:
            futures = {client.submit(run_chunk, setting, chunks[i], pure=False): i
                       for i in todo}
            for fut in as_completed(futures):
                finish(futures[fut], fut.result())
        finally:
            client.close()
    elif workers > 1 and len(todo) > 1:
        with concurrent.futures.ProcessPoolExecutor(max_workers=workers) as pool:
            futures = {pool.submit(run_chunk, setting, chunks[i]): i for i in todo}
            for fut in concurrent.futures.as_completed(futures):
                finish(futures[fut], fut.result())
    else:
        for i in todo:
            finish(i, run_chunk(setting, chunks[i]))
    return [r for r in results if r is not None]


# ----------------------------------------------------------------------------- sweeps
def _chunked(cells: list[dict[str, Any]], size: int) -> Iterable[tuple[dict[str, Any], ...]]:
    for i in range(0, len(cells), size):
        yield tuple(cells[i:i + size])


def throw_chunks(heights_m: Sequence[float], rolls_deg: Sequence[float],
                 pitches_deg: Sequence[float], *, roll_rates_deg_s: Sequence[float] = (0.0,),
                 pitch_rates_deg_s: Sequence[float] = (0.0,),
                 up_speeds_m_s: Sequence[float] = (0.0,), scenario: str = 'drop',
                 laws: Sequence[str] = DEFAULT_LAWS, chunk_size: int = 64) -> list[Chunk]:
    """Return the ``throw`` grid: every combination, for every law."""
    cells = [{'scenario': scenario, 'height_m': h, 'roll_deg': r, 'pitch_deg': p,
              'roll_rate_deg_s': rr, 'pitch_rate_deg_s': pr, 'up_speed_m_s': vz}
             for h in heights_m for r in rolls_deg for p in pitches_deg
             for rr in roll_rates_deg_s for pr in pitch_rates_deg_s for vz in up_speeds_m_s]
    return [Chunk('throw', law, group, seed=k) for law in laws
            for k, group in enumerate(_chunked(cells, chunk_size))]


def drive_off_chunks(speeds_m_s: Sequence[float], ledges_m: Sequence[float], *,
                     laws: Sequence[str] = DEFAULT_LAWS) -> list[Chunk]:
    """Return the ``drive-off`` grid: one chunk per ledge height and law (a ledge is a terrain)."""
    return [Chunk('drive-off', law, tuple({'scenario': 'drive-off', 'forward_speed_m_s': v,
                                           'ledge_height_m': h} for v in speeds_m_s),
                  seed=k)
            for law in laws for k, h in enumerate(ledges_m)]


SPREADS: dict[str, tuple[str, float]] = {
    # name: (where it lives, relative half-width of the uniform draw)
    'base_inertia_kg_m2': ('robot', 0.20),
    'wheel_spin_inertia_kg_m2': ('robot', 0.20),
    'wheel_diametral_inertia_kg_m2': ('robot', 0.20),
    'motor_torque_limit_nm': ('robot', 0.15),
    'motor_no_load_speed_rad_s': ('robot', 0.10),
    'steering_rate_limit_rad_s': ('robot', 0.20),
}
"""What is uncertain on the real robot and how much (relative, uniform): the "estimate"
values of robot.yaml (inertias +-20 %), the motor data (torque limit +-15 %, no-load speed
+-10 %) and the servo (rate +-20 %). The sensor and detection draws are absolute:
:data:`SENSOR_SPREADS`."""

SENSOR_SPREADS: dict[str, tuple[str, float, float]] = {
    # name: (where, low, high) drawn uniformly
    'imu.gyro_bias_dps': ('sim', -0.5, 0.5),        # per axis [deg/s], after zeroing
    'imu.accel_bias_m_s2': ('sim', -0.2, 0.2),      # per axis [m/s^2]
    'imu.latency_s': ('sim', 0.0, 0.01),            # [s]
    'freefall_debounce_s': ('mode', 0.03, 0.05),    # the detection delay [s]
}


def fixed_detection(delay_s: float) -> tuple[tuple[str, Any], ...]:
    """Return the mode manager's values that make every fall wait ``delay_s`` [s].

    The debounce at that, the still hold's shorter wait off.
    """
    return (('freefall_debounce_s', float(delay_s)), ('freefall_still_time_s', 0.0))


def monte_carlo_chunks(scenario_cell: dict[str, Any], samples: int, *, seed: int = 0,
                       laws: Sequence[str] = ('pd',),
                       debounce_s: Optional[float] = None) -> list[Chunk]:
    """One chunk per draw (each draw is its own robot) and law.

    Draw ``k`` is the same for every law, every scenario and every run with the same seed
    (and so is its IMU noise). ``debounce_s``: the detection delay of every fall fixed at
    this instead of drawn (it is then not among the draws), the still hold's shorter wait
    off (``freefall_still_time_s`` 0).
    """
    rng = np.random.default_rng(seed)
    chunks = []
    from agro_bringup.param_files import robot_params
    nominal = robot_params().as_dict()
    for k in range(samples):
        robot: dict[str, Any] = {}
        draws: dict[str, float] = {}
        for name, (_, rel) in SPREADS.items():
            f = float(rng.uniform(1.0 - rel, 1.0 + rel))
            v = nominal[name]
            robot[name] = [x * f for x in v] if isinstance(v, list) else v * f
            draws[name] = f
        gyro = rng.uniform(*SENSOR_SPREADS['imu.gyro_bias_dps'][1:], size=3)
        accel = rng.uniform(*SENSOR_SPREADS['imu.accel_bias_m_s2'][1:], size=3)
        latency = float(rng.uniform(*SENSOR_SPREADS['imu.latency_s'][1:]))
        debounce = float(rng.uniform(*SENSOR_SPREADS['freefall_debounce_s'][1:]))
        draws.update({'gyro_bias_dps': float(np.linalg.norm(gyro)),
                      'accel_bias_m_s2': float(np.linalg.norm(accel)),
                      'imu_latency_s': latency})
        mode: tuple[tuple[str, Any], ...]
        if debounce_s is None:
            draws['freefall_debounce_s'] = debounce
            mode = (('freefall_debounce_s', debounce),)
        else:
            mode = fixed_detection(debounce_s)
        sim = (('imu.gyro_bias_rad_s', [math.radians(g) for g in gyro]),
               ('imu.accel_bias_m_s2', [float(a) for a in accel]),
               ('imu.latency_s', latency))
        cell = {**scenario_cell, 'sample': k, 'draws': draws}
        for law in laws:
            chunks.append(Chunk('monte-carlo', law, (cell,),
                                robot_overrides=tuple(sorted(robot.items())),
                                sim_overrides=sim,
                                mode_overrides=mode,
                                seed=seed * 100003 + k))
    return chunks


def case_label(cell: dict[str, Any]) -> str:
    """Return the case a cell belongs to, as the README's tables name it.

    ``drop, preset``, ``ledge, from driving``, ``throw, preset``...
    """
    return f"{cell['scenario']}, {'from driving' if cell.get('from_driving') else 'preset'}"


TUMBLE_AXES = ('roll', 'pitch', 'yaw')


def tumble_chunks(cases: Sequence[tuple[str, bool]], axes: Sequence[str],
                  rates_deg_s: Sequence[float], *, laws: Sequence[str] = ('pd', 'min-time'),
                  chunk_size: int = 16, seed: int = 0) -> list[Chunk]:
    """Return the ``tumble`` cells: every case with each rate about each axis, for every law.

    One axis at a time; the scenario's rates about the other axes stay as they are (0,
    except the garden-wall throw's).
    """
    cells = [{'scenario': sc, **({'from_driving': True} if fd else {}),
              f'{axis}_rate_deg_s': float(r), 'tumble_axis': axis,
              'tumble_rate_deg_s': float(r)}
             for sc, fd in cases for axis in axes for r in rates_deg_s]
    return [Chunk('tumble', law, group, seed=seed * 100003 + k) for law in laws
            for k, group in enumerate(_chunked(cells, chunk_size))]


# ----------------------------------------------------------------------------- summaries
def error_deg(cell: dict[str, Any]) -> Optional[float]:
    """max(|roll|, |pitch|) at touchdown (simulator truth) [deg], None if it never landed."""
    r, p = cell.get('true_roll_deg_at_touchdown'), cell.get('true_pitch_deg_at_touchdown')
    if r is None or p is None:
        return None
    return max(abs(r), abs(p))


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """Return the 95 % Wilson score interval of a success rate."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    den = 1.0 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, mid - half), min(1.0, mid + half)


def quantile_interval(values: Sequence[float], q: float = 0.95, confidence: float = 0.95
                      ) -> tuple[Optional[float], Optional[float]]:
    """Return a distribution-free ``confidence`` interval of the ``q``-quantile.

    Order statistics ``[x_(l), x_(u)]`` with ``P(l <= B < u) >= confidence`` for ``B`` the
    number of samples below the quantile (binomial n, q), each end at most
    ``(1 - confidence) / 2`` short. An end the sample is too small for is None (for the
    95th percentile at 95 %: the upper end needs n >= 72).
    """
    x = np.sort(np.asarray(values, dtype=float))
    n = len(x)
    if n == 0:
        return None, None
    if q <= 0.0 or q >= 1.0:
        raise ValueError('q must be in (0, 1)')
    k = np.arange(n + 1)
    log_pmf = np.array([math.lgamma(n + 1) - math.lgamma(j + 1) - math.lgamma(n - j + 1)
                        for j in k]) + k * math.log(q) + (n - k) * math.log1p(-q)
    cdf = np.cumsum(np.exp(log_pmf))          # cdf[j] = P(B <= j)
    tail = 0.5 * (1.0 - confidence)
    low = np.nonzero(cdf <= tail)[0]          # P(B <= l - 1) <= tail: x_(l) = x[l - 1]
    high = np.nonzero(cdf >= 1.0 - tail - 1e-12)[0]   # P(B <= u - 1) >= 1 - tail
    lo = float(x[low[-1]]) if low.size else None
    hi = float(x[high[0]]) if high.size and high[0] < n else None
    return lo, hi


def percentile(values: Sequence[float], q: float) -> float:
    """Return the ``q``-quantile, linear between order statistics (numpy's default).

    An infinite value (a throw that never landed) is taken as it is.
    """
    x = np.sort(np.asarray(values, dtype=float))
    pos = q * (len(x) - 1)
    i = int(math.floor(pos))
    frac = pos - i
    if frac == 0.0 or i + 1 >= len(x):
        return float(x[i])
    return float(x[i] + (x[i + 1] - x[i]) * frac)


def _ranks(x: np.ndarray) -> np.ndarray:
    order = np.argsort(x, kind='mergesort')
    r = np.empty(len(x))
    r[order] = np.arange(len(x))
    return r


def spearman(x: Sequence[float], y: Sequence[float]) -> float:
    """Spearman's rank correlation (0 when either side is constant)."""
    rx, ry = _ranks(np.asarray(x, float)), _ranks(np.asarray(y, float))
    if rx.std() == 0 or ry.std() == 0:
        return 0.0
    return float(np.corrcoef(rx, ry)[0, 1])


def summarise_monte_carlo(cells: list[dict[str, Any]]) -> dict[str, Any]:
    """Success rate, its interval and the ranking, per law."""
    out: dict[str, Any] = {}
    for law in sorted({c['law'] for c in cells}):
        mine = [c for c in cells if c['law'] == law]
        ok = sum(1 for c in mine if c['success'])
        lo, hi = wilson_interval(ok, len(mine))
        err = [error_deg(c) if error_deg(c) is not None else 180.0 for c in mine]
        names = sorted(mine[0]['draws']) if mine else []
        ranking = sorted(({'parameter': n, 'spearman_rho': spearman(
            [c['draws'][n] for c in mine], err)} for n in names),
            key=lambda r: -abs(r['spearman_rho']))
        out[law] = {'samples': len(mine), 'successes': ok,
                    'success_rate': ok / len(mine) if mine else None,
                    'success_rate_95': [lo, hi], 'ranking': ranking,
                    'error_deg_p50': float(np.percentile(err, 50)) if err else None,
                    'error_deg_p95': float(np.percentile(err, 95)) if err else None}
    return out


def _rate(cell: dict[str, Any]) -> float:
    """Body rate at touchdown (simulator truth) [rad/s]; inf if it never landed."""
    v = cell.get('true_rate_rad_s_at_touchdown')
    return float('inf') if v is None else float(v)


def _ranking(mine: list[dict[str, Any]], y: Sequence[float]) -> list[dict[str, Any]]:
    names = sorted(mine[0]['draws']) if mine else []
    return sorted(({'parameter': n, 'spearman_rho': spearman([c['draws'][n] for c in mine],
                                                              y)} for n in names),
                  key=lambda r: -abs(r['spearman_rho']))


def summarise_robustness(cells: list[dict[str, Any]], q: float = 0.95) -> list[dict[str, Any]]:
    """Per case and law (in the cells' order): the ``q`` percentiles, intervals, ranking.

    Error max(|roll|, |pitch|) [deg] and body rate [rad/s] at first contact (simulator
    truth; a throw that never landed counts as 180 deg and an infinite rate), each with
    :func:`quantile_interval`, whether the percentile meets issue 13's targets, and the
    draws ranked by Spearman's rho against each.
    """
    rows = []
    keys = []
    for c in cells:
        k = (case_label(c), c['law'])
        if k not in keys:
            keys.append(k)
    for case, law in keys:
        mine = [c for c in cells if case_label(c) == case and c['law'] == law]
        err = [e if (e := error_deg(c)) is not None else 180.0 for c in mine]
        rate = [_rate(c) for c in mine]
        e95, r95 = percentile(err, q), percentile(rate, q)
        rows.append({
            'case': case, 'law': law, 'samples': len(mine),
            'landed': sum(1 for c in mine if error_deg(c) is not None),
            'quantile': q, 'error_deg_p': e95, 'error_deg_p_95': list(quantile_interval(err, q)),
            'rate_rad_s_p': r95, 'rate_rad_s_p_95': list(quantile_interval(rate, q)),
            'error_deg_max': max(err), 'rate_rad_s_max': max(rate),
            'target_error_deg': TARGET_ERROR_DEG, 'target_rate_rad_s': TARGET_RATE_RAD_S,
            'meets_targets': bool(e95 <= TARGET_ERROR_DEG and r95 <= TARGET_RATE_RAD_S),
            'ranking_error': _ranking(mine, err), 'ranking_rate': _ranking(mine, rate)})
    return rows


EQUAL_ERROR_DEG = 1e-6
"""Touchdown errors closer than this [deg] are the same landing (a flight handed over)."""


def summarise_tumble(cells: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per tumble cell (case, axis, rate): each law's error and rate, min-time's verdicts.

    ``min_time_within_2_deg`` (None without min-time) and, where it is not,
    ``min_time_beats_pd`` (a smaller error than pd's by more than ``EQUAL_ERROR_DEG``: a
    flight min-time handed over to pd lands as pd's does, to rounding; None without pd).
    """
    rows: dict[tuple, dict[str, Any]] = {}
    for c in cells:
        k = (case_label(c), c['tumble_axis'], c['tumble_rate_deg_s'])
        row = rows.setdefault(k, {'case': k[0], 'axis': k[1], 'rate_deg_s': k[2]})
        e = error_deg(c)
        row[f'{c["law"]}_error_deg'] = 180.0 if e is None else e
        row[f'{c["law"]}_rate_rad_s'] = _rate(c)
    for row in rows.values():
        mt, pd = row.get('min-time_error_deg'), row.get('pd_error_deg')
        row['min_time_within_2_deg'] = None if mt is None else bool(mt <= TARGET_ERROR_DEG)
        row['min_time_beats_pd'] = (None if mt is None or pd is None or mt <= TARGET_ERROR_DEG
                                    else bool(mt < pd - EQUAL_ERROR_DEG))
    return list(rows.values())


def safe_speeds(cells: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Find the speeds that survive (``success``: upright, unhurt).

    For each law and ledge height: those speeds, and the widest unbroken range of them.
    """
    out: dict[str, dict[str, Any]] = {}
    for law in sorted({c['law'] for c in cells}):
        per: dict[str, Any] = {}
        for h in sorted({c['ledge_height_m'] for c in cells if c['law'] == law}):
            row = sorted((c for c in cells if c['law'] == law and c['ledge_height_m'] == h),
                         key=lambda c: c['forward_speed_m_s'])
            ok = [c['forward_speed_m_s'] for c in row if c['success']]
            best: list[float] = []
            run: list[float] = []
            for c in row:
                if c['success']:
                    run.append(c['forward_speed_m_s'])
                    if len(run) > len(best):
                        best = list(run)
                else:
                    run = []
            per[f'{h:g}'] = {'ledge_height_m': h, 'safe_speeds_m_s': ok,
                             'safe_range_m_s': [best[0], best[-1]] if best else None}
        out[law] = per
    return out


# ----------------------------------------------------------------------------- outputs
def _edges(values: Sequence[float]) -> np.ndarray:
    """Cell edges around sorted cell centres (for pcolormesh)."""
    v = np.asarray(values, dtype=float)
    if len(v) == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


CSV_FIRST = ('law', 'scenario', 'height_m', 'roll_deg', 'pitch_deg', 'roll_rate_deg_s',
             'pitch_rate_deg_s', 'up_speed_m_s', 'forward_speed_m_s', 'ledge_height_m',
             'sample', 'success')


def write_csv(cells: list[dict[str, Any]], path: str) -> None:
    """Every cell, one row; nested values (draws, lists) as JSON text."""
    keys: list[str] = [k for k in CSV_FIRST if any(k in c for c in cells)]
    for c in cells:
        keys += [k for k in c if k not in keys]
    with open(path, 'w', newline='', encoding='utf-8') as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        for c in cells:
            w.writerow({k: json.dumps(v) if isinstance(v, (list, dict)) else v
                        for k, v in c.items()})


PAPER_CASES = {'drop (paper)': (16.0, -23.0), 'ledge (paper)': (-25.0, 25.0)}


def plot_throw(cells: list[dict[str, Any]], path: str) -> None:
    """Heat maps over roll x pitch: one row per law and height, four metrics across."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    laws = [law for law in LAWS if any(c['law'] == law for c in cells)]
    heights = sorted({c['height_m'] for c in cells})
    rolls = sorted({c['roll_deg'] for c in cells})
    pitches = sorted({c['pitch_deg'] for c in cells})
    metrics = [
        ('touchdown error max(|roll|,|pitch|) [deg]', error_deg, 'magma_r', (0.0, 30.0)),
        ('body rate at touchdown [rad/s]', lambda c: c.get('rate_rad_s_at_touchdown'),
         'viridis_r', (0.0, 3.0)),
        ('all four wheels within 30 ms', lambda c: 1.0 if c['four_wheels_within_30ms']
         else 0.0, 'RdYlGn', (0.0, 1.0)),
        ('peak acceleration after touchdown [g]', lambda c: c.get('true_peak_accel_g'),
         'plasma', None),
    ]
    rows = [(law, h) for law in laws for h in heights]
    fig, axes = plt.subplots(len(rows), len(metrics), figsize=(4.2 * len(metrics),
                                                             3.4 * len(rows)), squeeze=False)
    for r, (law, h) in enumerate(rows):
        for m, (title, fn, cmap, lim) in enumerate(metrics):
            grid = np.full((len(pitches), len(rolls)), np.nan)
            for c in cells:
                if c['law'] == law and c['height_m'] == h:
                    v = fn(c)
                    # rate/g grids average over the swept rates, if any were swept
                    i, j = pitches.index(c['pitch_deg']), rolls.index(c['roll_deg'])
                    if v is not None:
                        grid[i, j] = v if np.isnan(grid[i, j]) else max(grid[i, j], v)
            ax = axes[r, m]
            kw = {'vmin': lim[0], 'vmax': lim[1]} if lim else {}
            ex, ey = _edges(rolls), _edges(pitches)
            im = ax.pcolormesh(ex, ey, grid, cmap=cmap, **kw)
            fig.colorbar(im, ax=ax, fraction=0.046)
            for name, (rx, py) in PAPER_CASES.items():
                if ex[0] <= rx <= ex[-1] and ey[0] <= py <= ey[-1]:
                    ax.plot(rx, py, marker='*', color='cyan', markersize=11,
                            markeredgecolor='k')
                    ax.annotate(name, (rx, py), textcoords='offset points', xytext=(5, 5),
                                fontsize=7)
            ax.set_xlabel('roll at release [deg]')
            ax.set_ylabel('pitch at release [deg]')
            ax.set_title(f'{law}, {h:g} m: {title}', fontsize=9)
    fig.suptitle('AGRO throw envelope (max over swept rates; simulator truth at first '
                 "contact; * = the paper's start angles)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def plot_drive_off(cells: list[dict[str, Any]], path: str) -> None:
    """Plot touchdown error over forward speed x ledge height.

    One panel per law, the safe cells outlined.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    laws = [law for law in LAWS if any(c['law'] == law for c in cells)]
    speeds = sorted({c['forward_speed_m_s'] for c in cells})
    ledges = sorted({c['ledge_height_m'] for c in cells})
    fig, axes = plt.subplots(1, len(laws), figsize=(6 * len(laws), 4.5), squeeze=False)
    for k, law in enumerate(laws):
        grid = np.full((len(ledges), len(speeds)), np.nan)
        ok = np.zeros_like(grid, dtype=bool)
        for c in cells:
            if c['law'] == law:
                i, j = ledges.index(c['ledge_height_m']), speeds.index(c['forward_speed_m_s'])
                e = error_deg(c)
                grid[i, j] = 90.0 if e is None else e
                ok[i, j] = c['success']
        ax = axes[0, k]
        im = ax.pcolormesh(_edges(speeds), _edges(ledges), grid, cmap='magma_r', vmin=0,
                           vmax=90)
        fig.colorbar(im, ax=ax, label='touchdown error [deg]')
        if len(speeds) > 1 and len(ledges) > 1:
            ax.contour(speeds, ledges, ok.astype(float), levels=[0.5], colors='cyan')
        ax.set_xlabel('forward speed at the edge [m/s]')
        ax.set_ylabel('ledge height [m]')
        ax.set_title(f'{law}: drive-off touchdown error (cyan: survives, upright)',
                     fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def plot_monte_carlo(cells: list[dict[str, Any]], summary: dict[str, Any], path: str) -> None:
    """Histogram of the touchdown error per law and the parameter ranking."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    laws = sorted(summary)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for law in laws:
        err = [error_deg(c) or 180.0 for c in cells if c['law'] == law]
        s = summary[law]
        axes[0].hist(err, bins=30, alpha=0.6, label=f'{law}: success {s["success_rate"]:.0%} '
                     f'[{s["success_rate_95"][0]:.0%}, {s["success_rate_95"][1]:.0%}]')
    axes[0].set_xlabel('touchdown error max(|roll|,|pitch|) [deg]')
    axes[0].set_ylabel('draws')
    axes[0].legend(fontsize=8)
    rank = summary[laws[-1]]['ranking']
    axes[1].barh([r['parameter'] for r in rank][::-1],
                 [r['spearman_rho'] for r in rank][::-1])
    axes[1].set_xlabel(f'Spearman rho with the touchdown error ({laws[-1]})')
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


# ----------------------------------------------------------------------------- command
def parser() -> argparse.ArgumentParser:
    from agro_bringup.cli import _Parser
    p = _Parser(prog='agro envelope', description=__doc__.split('\n\n')[0])
    sub = p.add_subparsers(dest='sweep', required=True, parser_class=_Parser)

    def common(sp: argparse.ArgumentParser, laws: Sequence[str] = DEFAULT_LAWS,
               plot: bool = True) -> None:
        sp.add_argument('--laws', default=','.join(laws), metavar='LIST',
                        help=f"controllers side by side, from {', '.join(LAWS)} "
                        f"(default {','.join(laws)})")
        sp.add_argument('--json', action='store_true', help='print one JSON document')
        if plot:
            sp.add_argument('--plot', metavar='FILE', help='write the heat maps (PNG)')
        sp.add_argument('--csv', metavar='FILE', help='write every cell (CSV)')
        sp.add_argument('--workers', type=int, default=os.cpu_count() or 1, metavar='N',
                        help='worker processes (default: one per core)')
        sp.add_argument('--dask', metavar='ADDRESS', help='run the chunks on a Dask '
                        'cluster (tcp://scheduler:8786)')
        sp.add_argument('--cache', metavar='DIR', default=os.path.join(
            'results', 'envelope_cache'), help='finished chunks (resume); "" for none')
        sp.add_argument('--no-noise', action='store_true', help='IMU noise off')
        sp.add_argument('--seed', type=int, default=0, help='noise and draw seed')
        sp.add_argument('--success-angle', type=float, default=SUCCESS_ANGLE_DEG,
                        metavar='DEG', help='landed_level (a figure; success is survival): '
                        '|roll|, |pitch| at first contact')
        sp.add_argument('--success-spread', type=float, default=SUCCESS_SPREAD_S,
                        metavar='S', help='landed_level: all four wheels down within this')

    t = sub.add_parser('throw', help="height x roll x pitch from the paper's drop")
    t.add_argument('--height', default='0.5:2.0:4', metavar='M', help='[m] START:STOP:COUNT')
    t.add_argument('--roll', default='-30:30:7', metavar='DEG')
    t.add_argument('--pitch', default='-30:30:7', metavar='DEG')
    t.add_argument('--roll-rate', default='0', metavar='DEG_S')
    t.add_argument('--pitch-rate', default='0', metavar='DEG_S')
    t.add_argument('--up-speed', default='0', metavar='M_S')
    t.add_argument('--from-driving', action='store_true', help='steering at 0 at release')
    common(t)
    d = sub.add_parser('drive-off', help='forward speed x ledge height')
    d.add_argument('--forward-speed', default='0.5:10.5:11', metavar='M_S')
    d.add_argument('--ledge-height', default='0.3:2.5:12', metavar='M')
    common(d)
    m = sub.add_parser('monte-carlo', help='N draws of what is uncertain')
    m.add_argument('--scenario', default='drop', help='any agro throw scenario')
    m.add_argument('--samples', type=int, default=200, metavar='N')
    m.add_argument('--from-driving', action='store_true')
    m.add_argument('--paper', action='store_true', help="the paper's four cases (drop and "
                   'ledge, preset and from driving) on the same draws, instead of --scenario')
    m.add_argument('--detection', type=float, metavar='S', help='detection delay of every '
                   'fall (freefall_debounce_s, the still hold off) fixed at this instead of '
                   'drawn in 30-50 ms')
    for axis in TUMBLE_AXES:
        m.add_argument(f'--{axis}-rate', type=float, metavar='DEG_S', dest=f'{axis}_rate_deg_s',
                       help=f'initial {axis} rate of every throw (a tumbling release; '
                       "default the scenario's)")
    common(m)
    u = sub.add_parser('tumble', help="initial rates about each axis on the paper's cases "
                       'and the throw')
    u.add_argument('--rates', default='-90,-45,45,90', metavar='DEG_S',
                   help='initial rates, one axis at a time (default -90,-45,45,90)')
    u.add_argument('--axes', default=','.join(TUMBLE_AXES), metavar='LIST',
                   help='body axes, from roll, pitch, yaw (default all three)')
    u.add_argument('--cases', default='paper,throw', metavar='LIST',
                   help="'paper' (the four cases), 'throw', or SCENARIO[:driving] items "
                   '(default paper,throw)')
    u.add_argument('--detection', type=float, metavar='S', help='detection delay of every '
                   'fall (freefall_debounce_s, the still hold off; default: the mode '
                   "manager's)")
    common(u, laws=('pd', 'min-time'), plot=False)
    return p


def parse_laws(text: str) -> tuple[str, ...]:
    """Parse ``--laws``: names from :data:`LAWS`, comma-separated, each once."""
    laws = tuple(dict.fromkeys(v.strip() for v in text.split(',') if v.strip()))
    bad = [law for law in laws if law not in LAWS]
    if bad or not laws:
        raise EnvelopeError(f"--laws '{text}': choose from {', '.join(LAWS)}")
    return laws


def parse_cases(text: str) -> list[tuple[str, bool]]:
    """Parse ``--cases``: ``paper`` (the four), scenario names, ``NAME:driving`` (from driving)."""
    from agro_sim.scenarios import get_scenario
    out: list[tuple[str, bool]] = []
    for item in (v.strip() for v in text.split(',') if v.strip()):
        if item == 'paper':
            out += [c for c in PAPER_FOUR if c not in out]
            continue
        name, _, how = item.partition(':')
        if how not in ('', 'driving'):
            raise EnvelopeError(f"--cases '{item}': SCENARIO or SCENARIO:driving")
        try:
            sc = get_scenario(name)
        except ValueError as exc:
            raise EnvelopeError(f'--cases: {exc}') from None
        if sc.on_ground:
            raise EnvelopeError(f"--cases '{name}' starts on the ground: no tumbling release")
        if (name, how == 'driving') not in out:
            out.append((name, how == 'driving'))
    if not out:
        raise EnvelopeError('--cases: no cases')
    return out


def _check_output(path: Optional[str], what: str) -> None:
    if path is None:
        return
    parent = os.path.dirname(os.path.abspath(path))
    if os.path.isdir(path) or not os.path.isdir(parent):
        raise EnvelopeError(f'--{what} {path}: not a file in an existing folder')


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``agro envelope SWEEP [options]``; 0 on success, 1 failed, 2 usage."""
    from agro_bringup.cli import CliError
    from agro_bringup.param_files import robot_params
    try:
        args = parser().parse_args(argv)
        _check_output(getattr(args, 'plot', None), 'plot')
        _check_output(args.csv, 'csv')
        if args.workers < 1:
            raise EnvelopeError('--workers must be at least 1')
        laws = parse_laws(args.laws)
        if getattr(args, 'detection', None) is not None and not 0.0 < args.detection <= 0.5:
            raise EnvelopeError('--detection must be in (0, 0.5] s')
        robot = robot_params()
        top = robot.motor_no_load_speed_rad_s * robot.wheel_radius_m
        setting = default_setting(noise=not args.no_noise, seed=args.seed,
                                  success_angle_deg=args.success_angle,
                                  success_spread_s=args.success_spread)
        if args.sweep == 'throw':
            scenario = 'drop'
            chunks = throw_chunks(
                parse_range(args.height, 'height', 0.2, _height_max_m()),
                parse_range(args.roll, 'roll', -90.0, 90.0),
                parse_range(args.pitch, 'pitch', -90.0, 90.0),
                roll_rates_deg_s=parse_range(args.roll_rate, 'roll-rate', -360.0, 360.0),
                pitch_rates_deg_s=parse_range(args.pitch_rate, 'pitch-rate', -360.0, 360.0),
                up_speeds_m_s=parse_range(args.up_speed, 'up-speed', -5.0, 5.0),
                scenario=scenario, laws=laws)
            if args.from_driving:
                chunks = [dataclasses.replace(c, cells=tuple({**x, 'from_driving': True}
                                                            for x in c.cells))
                          for c in chunks]
        elif args.sweep == 'drive-off':
            chunks = drive_off_chunks(parse_range(args.forward_speed, 'forward-speed', 0.1,
                                                  top),
                                      parse_range(args.ledge_height, 'ledge-height', 0.1,
                                                  _height_max_m()), laws=laws)
        elif args.sweep == 'tumble':
            axes = tuple(dict.fromkeys(v.strip() for v in args.axes.split(',') if v.strip()))
            if not axes or any(a not in TUMBLE_AXES for a in axes):
                raise EnvelopeError(f"--axes '{args.axes}': choose from "
                                    f"{', '.join(TUMBLE_AXES)}")
            chunks = tumble_chunks(parse_cases(args.cases), axes,
                                   parse_range(args.rates, 'rates', -720.0, 720.0), laws=laws,
                                   seed=args.seed)
            if args.detection is not None:
                chunks = [dataclasses.replace(c, mode_overrides=fixed_detection(args.detection))
                          for c in chunks]
        else:
            from agro_sim.scenarios import scenario_names
            if args.scenario not in scenario_names():
                raise EnvelopeError(f"--scenario '{args.scenario}': choose from "
                                    f"{', '.join(scenario_names())}")
            if not 1 <= args.samples <= 100000:
                raise EnvelopeError('--samples must be 1..100000')
            cases = PAPER_FOUR if args.paper else ((args.scenario, args.from_driving),)
            rates = {f'{a}_rate_deg_s': getattr(args, f'{a}_rate_deg_s') for a in TUMBLE_AXES
                     if getattr(args, f'{a}_rate_deg_s') is not None}
            for sc, fd in cases:
                try:
                    scenario_of({'scenario': sc, 'from_driving': fd, **rates})
                except ValueError as exc:
                    raise EnvelopeError(str(exc)) from None
            chunks = [ch for sc, fd in cases for ch in monte_carlo_chunks(
                {'scenario': sc, **({'from_driving': True} if fd else {}), **rates},
                args.samples, seed=args.seed, laws=laws, debounce_s=args.detection)]
        cache = args.cache or None
        if cache:
            os.makedirs(cache, exist_ok=True)
        total = sum(len(c.cells) for c in chunks)
        progress = Progress(total, args.sweep)
        started = time.monotonic()
        cells = [c for chunk in run_chunks(setting, chunks, workers=args.workers,
                                           dask_address=args.dask, cache_dir=cache,
                                           progress=progress) for c in chunk]
        wall = time.monotonic() - started
        doc: dict[str, Any] = {'sweep': args.sweep, 'cells': cells, 'wall_time_s': wall,
                               'success_angle_deg': args.success_angle,
                               'success_spread_s': args.success_spread}
        if args.sweep == 'drive-off':
            doc['safe_speeds_m_s'] = safe_speeds(cells)
        if args.sweep == 'tumble':
            doc['tumble'] = summarise_tumble(cells)
        if args.sweep == 'monte-carlo':
            doc['robustness'] = summarise_robustness(cells)
            doc['monte_carlo'] = summarise_monte_carlo(cells)
            for law, s in doc['monte_carlo'].items():
                doc.setdefault('success_rate', {})[law] = s['success_rate']
                doc.setdefault('success_rate_95', {})[law] = s['success_rate_95']
                doc.setdefault('ranking', {})[law] = s['ranking']
        if args.csv:
            write_csv(cells, args.csv)
        if getattr(args, 'plot', None):
            {'throw': lambda: plot_throw(cells, args.plot),
             'drive-off': lambda: plot_drive_off(cells, args.plot),
             'monte-carlo': lambda: plot_monte_carlo(cells, doc.get('monte_carlo', {}),
                                                     args.plot)}[args.sweep]()
        if args.json:
            print(json.dumps(doc, indent=1))
        else:
            print(_text_summary(doc))
        return 0
    except (EnvelopeError, CliError) as exc:
        print(f'agro envelope: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print('agro envelope: interrupted (finished chunks are cached; run again to resume)',
              file=sys.stderr)
        return 130


def _text_summary(doc: dict[str, Any]) -> str:
    cells = doc['cells']
    lines = [f'agro envelope {doc["sweep"]}: {len(cells)} cells in {doc["wall_time_s"]:.1f} s']
    for law in LAWS:
        mine = [c for c in cells if c['law'] == law]
        if mine:
            ok = sum(c['success'] for c in mine)
            level = sum(bool(c.get('landed_level')) for c in mine)
            lines.append(f'  {law:>8}: {ok}/{len(mine)} survive (upright, no body strike, '
                         f'wheels within their rating); {level} land within '
                         f'{doc["success_angle_deg"]:g} deg on four wheels')
    for law, per in doc.get('safe_speeds_m_s', {}).items():
        for h, row in per.items():
            rng = row['safe_range_m_s']
            lines.append(f'  {law:>8} ledge {h} m: safe speeds '
                         + (f'{rng[0]:.1f}-{rng[1]:.1f} m/s' if rng else 'none'))
    for law, s in doc.get('monte_carlo', {}).items():
        lo, hi = s['success_rate_95']
        top = ', '.join(f'{r["parameter"]} ({r["spearman_rho"]:+.2f})' for r in s['ranking'][:3])
        lines.append(f'  {law:>8}: success {s["success_rate"]:.1%} (95 %: {lo:.1%}-{hi:.1%}); '
                     f'most influential: {top}')
    rows = doc.get('robustness')
    if rows:
        lines.append(f'  95th percentile at touchdown (simulator truth), 95 % interval of the '
                     f'percentile; targets {TARGET_ERROR_DEG:g} deg, {TARGET_RATE_RAD_S:g} rad/s:')
        lines.append(f'    {"case":<20} {"law":<8} {"n":>5}  {"error [deg]":<22} '
                     f'{"rate [rad/s]":<22} meets  error driven by (Spearman rho)')
        for r in rows:
            top = ', '.join(f'{x["parameter"]} {x["spearman_rho"]:+.2f}'
                            for x in r['ranking_error'][:2])
            lines.append(f'    {r["case"]:<20} {r["law"]:<8} {r["samples"]:>5}  '
                         f'{_with_interval(r["error_deg_p"], r["error_deg_p_95"], 2):<22} '
                         f'{_with_interval(r["rate_rad_s_p"], r["rate_rad_s_p_95"], 3):<22} '
                         f'{"yes" if r["meets_targets"] else "no":<5}  {top}')
    rows = doc.get('tumble')
    if rows:
        laws = [law for law in LAWS if any(f'{law}_error_deg' in r for r in rows)]
        lines.append('  touchdown error max(|roll|, |pitch|) [deg] / body rate [rad/s] '
                     '(simulator truth):')
        lines.append(f'    {"case":<20} {"axis":<5} {"deg/s":>6}  '
                     + ''.join(f'{law:<16}' for law in laws)
                     + f'min-time within {TARGET_ERROR_DEG:g} deg / else beats pd')
        for r in rows:
            cols = ''.join(f'{r[law + "_error_deg"]:6.2f} / {r[law + "_rate_rad_s"]:<6.2f}  '
                           if law + '_error_deg' in r else f'{"":16}' for law in laws)
            within, beats = r['min_time_within_2_deg'], r['min_time_beats_pd']
            verdict = ('' if within is None else 'yes' if within else
                       'no, ' + ('beats pd' if beats else 'does not beat pd' if beats is False
                                 else 'no pd run'))
            lines.append(f'    {r["case"]:<20} {r["axis"]:<5} {r["rate_deg_s"]:>6g}  '
                         f'{cols}{verdict}')
    return '\n'.join(lines)


def _with_interval(value: float, interval: Sequence[Optional[float]], digits: int) -> str:
    lo, hi = interval
    def f(v: Optional[float]) -> str:
        return '?' if v is None else 'inf' if math.isinf(v) else f'{v:.{digits}f}'
    return f'{f(value)} [{f(lo)}, {f(hi)}]'


if __name__ == '__main__':
    sys.exit(main())
