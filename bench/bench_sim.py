#!/usr/bin/env python3
"""Speed of the simulator: one throw, the batch form, and the sim node.

Prints (no asserts):

- the compiled kernel (engine 'numba') against the numpy reference (engine 'numpy', the
  same equations, the implementation before the kernel) measured in the same run: one
  robot's physics steps/s in flight and in the landing (aim >= 20,000), the same through
  ``step()`` one step per call (how the sim node calls it), and the batch's robot-steps/s
  at N (aim >= 2 million at N = 1000), serial and over numba's threads;
- the kernel's start-up in a fresh process (loading the cached machine code) against the
  same process without it, and the one-off compile when the cache is cold;

- physics steps per second for one throw (N = 1: what the sim node runs);
- throws simulated per second by the batch form at N = 1000 (``Simulation`` with 1000
  scenarios stepping together) and its ratio to looping the single-throw code over the same
  throws (a subset of them, the same number of steps, extrapolated per throw, measured in the
  same run). Aim: the batch form at least 100x the loop;
- the sim node's real-time factor with nothing else running (free-run: one IMU period per
  1 ms timer tick at most) and in lockstep with a trivial responder that answers every
  /imu/data sample with a wheel and a steering command carrying its stamp (the
  as-fast-as-the-graph-allows figure, with no controller work in the loop).

The throws are the paper's 'drop' scenario released at once (hold_time_s = 0) with roll and
pitch drawn uniformly in +-25 deg (seeded).

    eval "$(./agro env)" && . install/local_setup.bash   # from the repository root
    python bench/bench_sim.py [--quick] [--n 1000] [--seed 1]

The node part uses ROS_DOMAIN_ID of the environment: give it one no other run uses.
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
import time
from typing import Callable, Optional, Sequence

import numpy as np

from agro_common.robot_model import RobotParams
from agro_bringup.param_files import robot_params
from agro_sim.scenarios import Scenario, get_scenario
from agro_sim.simulation import Simulation


def throws(n: int, seed: int) -> list[Scenario]:
    """N 'drop' throws released at once, roll and pitch uniform in +-25 deg."""
    base = dataclasses.replace(get_scenario('drop'), hold_time_s=0.0)
    rng = np.random.default_rng(seed)
    angles = np.radians(rng.uniform(-25.0, 25.0, size=(n, 2)))
    return [dataclasses.replace(base, roll_rad=float(r), pitch_rad=float(p))
            for r, p in angles]


def timed(fn: Callable[[], None]) -> tuple[float, float]:
    """Wall and process CPU time of one call [s] (CPU time is less hurt by other load)."""
    w0, c0 = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - w0, time.process_time() - c0


def single_steps_per_s(robot: RobotParams, sc: Scenario, steps: int) -> tuple[float, float]:
    """Physics steps per wall second of one throw, and when it touched down [s]."""
    sim = Simulation(robot, [sc])
    wall, _ = timed(lambda: sim.step(steps))
    td = sim.touchdown()
    return steps / wall, (td.touchdown_time_s if td else math.nan)


def batch_and_loop(robot: RobotParams, scs: Sequence[Scenario], steps: int, split: int,
                   loop_count: int, reps: int) -> dict[str, float]:
    """Time the batch form over every throw and the single-throw loop over the first few.

    The loop runs over the first ``loop_count``.

    Interleaved ``reps`` times (the loop's throws split between the reps); the best time
    of each is kept. Stepping is timed in two phases, before and after step ``split``
    (flight, then landing), construction is not timed.
    """
    inf = math.inf
    best = {'batch': [inf, inf, inf], 'loop': [inf, inf, inf]}   # flight, landing, cpu
    landed = 0.0
    per_rep = max(1, loop_count // reps)

    def run(group: Sequence[Scenario], sims: int) -> list[float]:
        t = [0.0, 0.0, 0.0]
        for k in range(sims):
            sim = Simulation(robot, group if sims == 1 else [group[k]])
            for phase, count in ((0, split), (1, steps - split)):
                wall, cpu = timed(lambda: sim.step(count))
                t[phase] += wall
                t[2] += cpu
        nonlocal landed
        if sims == 1:
            landed = float(np.isfinite(sim.touchdown_time_s).mean())
        return t

    for rep in range(reps):
        subset = scs[rep * per_rep:(rep + 1) * per_rep]
        for key, t in (('batch', run(scs, 1)), ('loop', [v / len(subset) for v in
                                                         run(subset, len(subset))])):
            best[key] = [min(x, y) for x, y in zip(best[key], t)]
    n = len(scs)
    bf, bl_, bc = best['batch']
    lf, ll, lc = best['loop']
    return {'batch_wall_s': bf + bl_, 'batch_throws_per_s': n / (bf + bl_),
            'loop_wall_s': lf + ll, 'loop_throws_per_s': 1.0 / (lf + ll),
            'loop_count': float(per_rep * reps),
            'ratio': (lf + ll) * n / (bf + bl_), 'ratio_cpu': lc * n / bc,
            'ratio_flight': lf * n / bf, 'ratio_landing': ll * n / bl_,
            'landed_fraction': landed}


def engine_rates(robot: RobotParams, sc: Scenario, n: int, quick: bool) -> dict[str, float]:
    """Step per second of the kernel and the numpy reference (best of 3 / 2)."""
    out: dict[str, float] = {}
    split, steps = 350, 600          # flight to step 350, then the landing

    cpu_rate: dict[str, float] = {}

    def phases(engine: str, scs: Sequence[Scenario], scale: int = 1,
               parallel: Optional[bool] = None) -> tuple[float, float]:
        best = [math.inf, math.inf, math.inf]
        for _ in range(3 if engine == 'numba' else (1 if quick else 2)):
            sim = Simulation(robot, scs, engine=engine, parallel=parallel)
            c0 = time.process_time()
            w0 = time.perf_counter()
            sim.step(split // scale)
            w1 = time.perf_counter()
            sim.step((steps - split) // scale)
            w2 = time.perf_counter()
            best = [min(best[0], w1 - w0), min(best[1], w2 - w1),
                    min(best[2], time.process_time() - c0)]
        cpu_rate[f'{engine}_{len(scs)}_{parallel}'] = len(scs) * steps / best[2]
        return (len(scs) * (split // scale) / best[0],
                len(scs) * ((steps - split) // scale) / best[1])

    Simulation(robot, [sc]).step(2)                           # load the kernel
    out['numba_flight'], out['numba_landing'] = phases('numba', [sc])
    # the numpy reference from the same start (fewer steps through each phase are not the
    # same work, so it runs the full phases too)
    out['numpy_flight'], out['numpy_landing'] = phases('numpy', [sc])
    sim = Simulation(robot, [sc])
    w0 = time.perf_counter()
    for _ in range(steps):
        sim.step()
        sim.imu_truth()
    out['numba_step1'] = steps / (time.perf_counter() - w0)
    scs = throws(n, 1)
    for par in (False, True):
        Simulation(robot, scs[:300], parallel=par).step(1)     # load / compile
        f, l_ = phases('numba', scs, parallel=par)
        out[f'batch_{par}'] = 1.0 / (split / f + (steps - split) / l_) * steps
    few = scs[:min(n, 100)]
    f, l_ = phases('numpy', few)
    out['batch_numpy'] = 1.0 / (split / f + (steps - split) / l_) * steps
    out['batch_numpy_n'] = float(len(few))
    out['batch_cpu_serial'] = cpu_rate[f'numba_{n}_False']
    out['batch_cpu_threads'] = cpu_rate[f'numba_{n}_True']
    out['batch_cpu_numpy'] = cpu_rate[f'numpy_{len(few)}_None']
    return out


def kernel_startup_s() -> tuple[float, float]:
    """Time the cost of loading the kernel's cached machine code, and the one-off compile.

    Wall time of a fresh process building and stepping one Simulation once, minus the same
    process without the step (imports and parameter files alike): the cost of loading the
    kernel's cached machine code; and the same with the cache cleared (the one-off compile
    a fresh clone pays once).
    """
    import subprocess
    import sys
    code = ('import time; t=time.perf_counter(); from agro_bringup.param_files import '
            'robot_params; from agro_sim.scenarios import get_scenario; '
            'from agro_sim.simulation import Simulation; r=robot_params(); '
            "s=Simulation(r,[get_scenario('drop')]); s.step({n}); "
            'print(time.perf_counter()-t)')

    def run(n: int, env: Optional[dict] = None) -> float:
        res = subprocess.run([sys.executable, '-c', code.format(n=n)], capture_output=True,
                             text=True, check=True, env=env)
        return float(res.stdout.strip().splitlines()[-1])

    warm = min(run(1) - run(0) for _ in range(2))
    cold_env = dict(os.environ, NUMBA_CACHE_DIR=os.path.join('/tmp', f'numba-cold-{os.getpid()}'))
    cold = run(1, cold_env) - run(0, cold_env)
    return warm, cold


# ----------------------------------------------------------------------------- node
def node_rtf(seconds: float, responder: bool) -> dict[str, float]:
    """Real-time factor of the sim node alone (free-run) or with a lockstep responder.

    The node is built the way launch starts it (its parameter files, then overrides) on a
    private context and spun by one SingleThreadedExecutor. Returns the sim seconds advanced
    per wall second after a short warm-up, and the lockstep timeouts seen.
    """
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.logging import LoggingSeverity
    from rclpy.node import Node
    from sensor_msgs.msg import Imu

    from agro_bringup.graph import ALL_NODES, make_node
    from agro_common import interfaces as io
    from agro_msgs.msg import SteeringCommand, WheelCommand

    ctx = Context()
    rclpy.init(context=ctx)
    nodes: list[Node] = []
    executor: Optional[SingleThreadedExecutor] = None
    try:
        executor = SingleThreadedExecutor(context=ctx)
        overrides = {'real_time_factor': 0.0, 'lockstep': responder, 'startup_wait_s': 5.0,
                     'hold_time_s': 0.0, 'release_on_arm': False, 'imu.noise': False}
        rclpy.logging.set_logger_level('sim', LoggingSeverity.WARN)   # before its banner
        sim = make_node(ALL_NODES['sim'], ctx, use_sim_time=False, overrides=overrides)
        nodes.append(sim)
        executor.add_node(sim)
        if responder:
            echo = Node('bench_sim_responder', context=ctx)
            nodes.append(echo)
            executor.add_node(echo)
            pub_w = echo.create_publisher(WheelCommand, io.WHEEL_COMMAND_TOPIC, io.COMMAND_QOS)
            pub_s = echo.create_publisher(SteeringCommand, io.STEERING_COMMAND_TOPIC,
                                          io.COMMAND_QOS)
            steer = list(sim.sim.state.delta[0])   # hold the start steering

            def on_imu(msg: Imu) -> None:
                w = WheelCommand()
                w.header = msg.header
                w.mode = WheelCommand.MODE_TORQUE
                pub_w.publish(w)
                s = SteeringCommand()
                s.header = msg.header
                s.angle = steer
                pub_s.publish(s)

            echo.create_subscription(Imu, io.IMU_TOPIC, on_imu, io.SENSOR_QOS)

        def spin(wall_s: float, until: Callable[[], bool] = lambda: False) -> None:
            end = time.monotonic() + wall_s
            while time.monotonic() < end and not until():
                executor.spin_once(timeout_sec=0.01)

        spin(10.0, lambda: sim.started)          # startup: wait for the commanders
        spin(min(0.5, seconds / 4))              # warm-up
        sim_t0, wall_t0, timeouts0 = sim.sim.time_s, time.monotonic(), sim.timeouts
        spin(seconds)
        wall = time.monotonic() - wall_t0
        sim_s = sim.sim.time_s - sim_t0
        return {'rtf': sim_s / wall, 'sim_s': sim_s, 'wall_s': wall, 'sim_t0_s': sim_t0,
                'timeouts': float(sim.timeouts - timeouts0),
                'imu_hz': 1e9 / sim.imu_period_ns,
                'lockstep_active': float(bool(sim.params['lockstep'] and sim._commanders()))}
    finally:
        for node in nodes[::-1]:
            node.destroy_node()
        if executor is not None:
            executor.shutdown()
        ctx.try_shutdown()


# ----------------------------------------------------------------------------- main
def main(argv: Optional[Sequence[str]] = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--quick', action='store_true', help='a short run (fewer steps and loops)')
    ap.add_argument('--n', type=int, default=1000, help='batch size (default 1000)')
    ap.add_argument('--seed', type=int, default=1, help='seed of the throws (default 1)')
    ap.add_argument('--no-node', action='store_true', help='skip the sim node figures')
    args = ap.parse_args(argv)

    single_steps = 500 if args.quick else 1000
    batch_steps = 450 if args.quick else 600
    split = 350          # these throws all touch down at 0.417 s (height is to the lowest point)
    loop_count = 4 if args.quick else 20
    reps = 2
    node_s = 1.5 if args.quick else 5.0

    load0 = os.getloadavg()[0] if hasattr(os, 'getloadavg') else math.nan
    robot = robot_params()
    scs = throws(args.n, args.seed)
    Simulation(robot, scs[:2]).step(5)   # warm-up (imports, caches)

    steps_per_s, td_s = single_steps_per_s(robot, scs[0], single_steps)
    bl = batch_and_loop(robot, scs, batch_steps, split, min(loop_count, args.n), reps)
    er = engine_rates(robot, scs[0], args.n, args.quick)

    rows: list[tuple[str, str, str]] = []
    for phase in ('flight', 'landing'):
        k, b = er[f'numba_{phase}'], er[f'numpy_{phase}']
        aim = 'meets' if k >= 20000 else 'MISSES'
        rows.append((f'one robot, {phase}: kernel steps/s', f'{k:,.0f}',
                     f'{b:,.0f} numpy reference, {k / b:,.0f}x; aim >= 20,000: {aim}'))
    rows.append(('one robot, step() + imu_truth() per step', f"{er['numba_step1']:,.0f}",
                 "steps/s, one call each (the sim node's pattern)"))
    for par, label in ((False, 'serial'), (True, 'threads')):
        v = er[f'batch_{par}']
        aim = 'meets' if v >= 2e6 else 'MISSES'
        rows.append((f'batch N={args.n} ({label}): kernel robot-steps/s', f'{v:,.0f}',
                     f"numpy reference {er['batch_numpy']:,.0f} (N="
                     f"{er['batch_numpy_n']:.0f}), {v / er['batch_numpy']:,.0f}x; "
                     f'aim >= 2,000,000: {aim}'))
    rows.append((f'batch N={args.n} (serial): per CPU-second', f"{er['batch_cpu_serial']:,.0f}",
                 f"robot-steps per second of process CPU time (the load-free rate of one "
                 f"core); numpy reference {er['batch_cpu_numpy']:,.0f}"))
    rows.append((f'batch N={args.n} (threads): per CPU-second',
                 f"{er['batch_cpu_threads']:,.0f}",
                 "robot-steps per second of process CPU time summed over numba's threads"))
    warm, cold = kernel_startup_s()
    rows.append(('kernel start-up per process (cache warm)', f'{warm:.2f} s',
                 f'one-off compile with a cold cache: {cold:.1f} s'))
    rows.append(('single throw: physics steps/s', f'{steps_per_s:,.0f}',
                 f'{single_steps} steps = {single_steps / 1000:.1f} s at 1 kHz, flight + '
                 f'landing (touchdown at {td_s:.3f} s)'))
    rows.append(('single throw: real-time factor (physics only)', f'{steps_per_s / 1000:.2f}',
                 'sim seconds per wall second at 1 kHz'))
    rows.append((f'batch N={args.n}: throws/s', f"{bl['batch_throws_per_s']:,.1f}",
                 f"{batch_steps} steps each ({batch_steps / 1000:.2f} s: fall + landing), "
                 f"{bl['batch_wall_s']:.2f} s wall (best of {reps}), "
                 f"{100 * bl['landed_fraction']:.0f}% touched down"))
    rows.append((f'batch N={args.n}: robot-steps/s',
                 f"{args.n * batch_steps / bl['batch_wall_s']:,.0f}", ''))
    rows.append(('single-throw loop: throws/s', f"{bl['loop_throws_per_s']:,.2f}",
                 f"the first {bl['loop_count']:.0f} of the same throws, same steps, "
                 f"{bl['loop_wall_s']:.2f} s wall per throw (best of {reps} halves)"))
    rows.append(('batch / loop (wall)', f"{bl['ratio']:,.0f}x",
                 'the old >= 100x aim was for the numpy form; the kernel runs one robot and a '
                 'batch at one rate per robot'))
    rows.append(('batch / loop (process CPU time)', f"{bl['ratio_cpu']:,.0f}x",
                 'the same, from CPU time (less sensitive to other load)'))
    rows.append(('batch / loop, flight phase', f"{bl['ratio_flight']:,.0f}x",
                 f'steps 0-{split} (wall)'))
    rows.append(('batch / loop, landing phase', f"{bl['ratio_landing']:,.0f}x",
                 f'steps {split}-{batch_steps}: contacts (wall)'))
    if not args.no_node:
        free = node_rtf(node_s, responder=False)
        rows.append(('sim node alone (free-run): RTF', f"{free['rtf']:.2f}",
                     f"sim {free['sim_t0_s']:.2f}-{free['sim_t0_s'] + free['sim_s']:.2f} s in "
                     f"{free['wall_s']:.2f} s wall; capped at "
                     f"one IMU period per 1 ms timer tick ({1000 / free['imu_hz']:.0f}x)"))
        lock = node_rtf(node_s, responder=True)
        note = '' if lock['lockstep_active'] else ' (lockstep NOT active)'
        rows.append(('sim node + lockstep responder: RTF', f"{lock['rtf']:.2f}",
                     f"sim {lock['sim_t0_s']:.2f}-{lock['sim_t0_s'] + lock['sim_s']:.2f} s in "
                     f"{lock['wall_s']:.2f} s wall, "
                     f"{lock['timeouts']:.0f} timeouts{note}"))

    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(r[1]) for r in rows)
    load = os.getloadavg()[0] if hasattr(os, 'getloadavg') else math.nan
    print(f"AGRO sim benchmark{' (quick)' if args.quick else ''}: 'drop' released at once, "
          f'roll/pitch uniform +-25 deg, seed {args.seed}; {os.cpu_count()} CPUs, '
          f'load average {load0:.1f} at the start, {load:.1f} at the end')
    print(f"{'figure':<{w0}}  {'value':>{w1}}  notes")
    print(f"{'-' * w0}  {'-' * w1}  {'-' * 5}")
    for name, value, notes in rows:
        print(f'{name:<{w0}}  {value:>{w1}}  {notes}')


if __name__ == '__main__':
    from results import run_recorded
    sys.exit(run_recorded('bench_sim', main))
