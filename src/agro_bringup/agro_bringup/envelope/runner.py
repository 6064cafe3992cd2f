"""Running the envelope's chunks: one chunk, many in worker processes or on Dask, the cache.

A chunk is one simulator batch (:func:`run_chunk`); :func:`run_chunks` runs a sweep's
chunks here, in a bounded pool of worker processes (each dies with its parent, on any
signal) or as tasks on a Dask cluster, and keeps every finished chunk on disk (the cache)
so an interrupted sweep resumes where it stopped.
"""
from __future__ import annotations

import concurrent.futures
import ctypes
import json
import math
import os
import re
import signal
import sys
import time
from typing import Any, Optional, Sequence

import numpy as np

from agro_bringup.envelope.sweeps import (FOUR_WHEELS_S, LAWS, Chunk, EnvelopeError, Setting,
                                          scenario_of)


def run_chunk(setting: Setting, chunk: Chunk) -> list[dict[str, Any]]:
    """Run one chunk; each cell comes back with its inputs, figures and ``success``."""
    from agro_bringup.closed_loop import Draw, LoopConfig, run_batch
    from agro_common.robot_model import RobotParams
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
    draws = None
    if chunk.draws:      # each cell its own robot: the chunk's overrides, then the draw's
        draws = [Draw(plant=RobotParams.from_mapping({**setting.robot,
                                                      **dict(chunk.robot_overrides),
                                                      **dict(d.robot)}),
                      mode=dict(d.mode), sim=dict(d.sim), seed=d.seed) for d in chunk.draws]
    return [cell_row(setting, chunk.law, cell, figs)
            for cell, figs in zip(chunk.cells, run_batch(cfg, scenarios, draws))]


def cell_row(setting: Setting, law: str, cell: dict[str, Any],
             figs: dict[str, Any]) -> dict[str, Any]:
    """One cell's row: its inputs, the figures, the simulator's truth and the verdict."""
    from agro_bringup.closed_loop import landed_level, success
    td = figs.get('true_touchdown') or {}
    spread = td.get('contact_spread_s')
    row = {**cell, 'law': law, **{k: v for k, v in figs.items() if k != 'true_touchdown'}}
    row['true_roll_deg_at_touchdown'] = math.degrees(td['roll_rad']) if td else None
    row['true_pitch_deg_at_touchdown'] = math.degrees(td['pitch_rad']) if td else None
    row['true_peak_accel_g'] = td.get('peak_accel_g')
    row['true_rate_rad_s_at_touchdown'] = (
        float(np.linalg.norm(td['angular_velocity_rad_s'])) if td else None)
    row['four_wheels_within_30ms'] = bool(spread is not None and math.isfinite(spread)
                                          and spread <= FOUR_WHEELS_S)
    # the tilt at first contact stays a figure; the verdict is survival, one function
    # (closed_loop.success): upright at rest, no body strike, wheels within their rating
    row['landed_level'] = landed_level(figs, max_angle_deg=setting.success_angle_deg,
                                       max_spread_s=setting.success_spread_s)
    row['success'] = success(figs, rated_force_n=float(setting.robot['wheel_rated_force_n']))
    return _clean(row)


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


# ----------------------------------------------------------------------------- workers
def max_workers() -> int:
    """Return the most worker processes a sweep starts: the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):          # pragma: no cover (not Linux)
        return max(1, os.cpu_count() or 1)


def check_workers(n: int) -> int:
    """``n`` if it is 1..:func:`max_workers`, else :class:`EnvelopeError` (one line)."""
    top = max_workers()
    if not 1 <= n <= top:
        raise EnvelopeError(f'--workers {n}: 1 to {top} (the cores of this machine; a larger '
                            'sweep goes to a Dask cluster, --dask)')
    return n


_PR_SET_PDEATHSIG = 1


def _worker_init(parent_pid: int) -> None:
    """In each pool worker: die with the parent, leave Ctrl-C to it.

    ``PR_SET_PDEATHSIG`` makes the kernel send SIGKILL to this worker when the parent ends,
    however it ends (SIGKILL included); SIGINT (a terminal's Ctrl-C reaches the whole
    process group) is the parent's to handle, which stops the pool itself.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        libc = ctypes.CDLL('libc.so.6', use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):          # pragma: no cover (not Linux)
        pass
    if os.getppid() != parent_pid:             # the parent ended before prctl took
        os._exit(1)


def _stop_pool(pool: concurrent.futures.ProcessPoolExecutor) -> None:
    """End a pool now: its running chunks are lost (they are not cached), none waits."""
    procs = list(getattr(pool, '_processes', {}).values())
    for p in procs:
        try:
            p.kill()
        except (OSError, ValueError):
            pass
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        try:
            p.join(timeout=5.0)
        except (OSError, ValueError, AssertionError):
            pass


class Interrupted(KeyboardInterrupt):
    """A sweep stopped by a signal (SIGTERM, SIGHUP) as by Ctrl-C."""


def raise_on_signals() -> dict[int, Any]:
    """Turn SIGTERM and SIGHUP into :class:`Interrupted` in this (the main) thread.

    So a sweep stopped by ``kill`` stops its worker pool and keeps its cache as Ctrl-C does.
    Returns the handlers it replaced (for :func:`restore_signals`); ValueError outside the
    main thread.
    """
    def handler(signum, _frame):
        raise Interrupted(signal.Signals(signum).name)
    return {sig: signal.signal(sig, handler) for sig in (signal.SIGTERM, signal.SIGHUP)}


def restore_signals(previous: dict[int, Any]) -> None:
    """Put back the handlers :func:`raise_on_signals` replaced."""
    for sig, h in previous.items():
        signal.signal(sig, h)


# ----------------------------------------------------------------------------- dask
_DASK_ADDRESS = re.compile(r'^(?:(?:tcp|tls|ucx|ws|wss)://)?[A-Za-z0-9._\-\[\]:]+:\d{1,5}$'
                           r'|^inproc://\S+$')


def check_dask_address(address: str) -> str:
    """``address`` if it looks like a scheduler address (``tcp://host:port``), else one line."""
    if not _DASK_ADDRESS.match(address):
        raise EnvelopeError(f"--dask '{address}': not a scheduler address (tcp://HOST:PORT, "
                            'e.g. tcp://127.0.0.1:8786)')
    return address


def _cache_path(cache_dir: str, setting: Setting, chunk: Chunk) -> str:
    return os.path.join(cache_dir, f'{chunk.key(setting)}.json')


def run_chunks(setting: Setting, chunks: Sequence[Chunk], *, workers: int = 1,
               dask_address: Optional[str] = None, cache_dir: Optional[str] = None,
               progress: Optional[Progress] = None) -> list[list[dict[str, Any]]]:
    """Every chunk's cells, in the order given; cached chunks are read, not run.

    ``workers`` > 1: a process pool of at most :func:`max_workers` (each worker dies with
    this process). ``dask_address``: tasks on that Dask scheduler (a lost worker's tasks
    are run again by the scheduler; results are the same as here).
    """
    if workers > 1:
        check_workers(workers)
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
            tmp = f'{path}.{os.getpid()}.tmp'       # two clients may share the cache
            try:
                with open(tmp, 'w', encoding='utf-8') as f:
                    json.dump(cells, f)
                os.replace(tmp, path)
            except OSError as exc:
                raise EnvelopeError(f"cannot write the cache '{cache_dir}': "
                                    f'{exc.strerror or exc}') from None
        if progress:
            progress.add(len(chunks[i].cells))

    if dask_address:
        _run_on_dask(setting, chunks, todo, check_dask_address(dask_address), finish)
    elif workers > 1 and len(todo) > 1:
        pool = concurrent.futures.ProcessPoolExecutor(
            max_workers=min(workers, len(todo)), initializer=_worker_init,
            initargs=(os.getpid(),))
        try:
            futures = {pool.submit(run_chunk, setting, chunks[i]): i for i in todo}
            for fut in concurrent.futures.as_completed(futures):
                finish(futures[fut], fut.result())
        except BaseException:
            _stop_pool(pool)
            raise
        pool.shutdown(wait=True)
    else:
        for i in todo:
            finish(i, run_chunk(setting, chunks[i]))
    return [r for r in results if r is not None]


def _run_on_dask(setting: Setting, chunks: Sequence[Chunk], todo: list[int], address: str,
                 finish) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise EnvelopeError('--dask needs the distributed package (requirements.lock)') \
            from None
    try:
        client = Client(address, timeout=10)
    except Exception as exc:        # noqa: BLE001 (distributed raises OSError, TimeoutError,
        # ValueError for an address it cannot parse...: each is one line for the user)
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise EnvelopeError(f'--dask {address}: cannot connect ({first})') from None
    try:
        futures = {client.submit(run_chunk, setting, chunks[i], pure=False): i for i in todo}
        for fut in as_completed(futures):
            finish(futures[fut], fut.result())
    finally:
        client.close()
