"""Time the rendering of agro throw --animate and --filmstrip.

Rendering time of ``agro throw --animate`` / ``--filmstrip`` (issue 15: a 1.5 s throw in
under 20 s on this machine), beside the plot of the same runs rendered in the same run.

Runs one throw (the ledge, pd) with its pose history, then renders 1.5 s of it three times
side by side (the ``--compare`` layout: off, pd, min-time) as a GIF at the CLI's frame rate,
the filmstrip, and the throw plot, and prints the wall time of each and the ratio of the
GIF to the plot. Prints numbers, asserts nothing.

    python bench/bench_animate.py [--runs 3] [--seconds 1.5]
"""
import argparse
import os
import sys
import tempfile
import time

from agro_bringup.animate import (PICTURE_FRAMES_PER_S, animate, filmstrip,
                                  from_release)
from agro_bringup.plots import plot_throw
from agro_bringup.throw import ThrowOptions, run_throw
from agro_bringup.param_files import robot_params as load_robot_params


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--runs', type=int, default=3, help='tracks side by side (default 3)')
    ap.add_argument('--seconds', type=float, default=1.5, help='throw time drawn (1.5)')
    args = ap.parse_args()
    robot = load_robot_params()
    r = run_throw(ThrowOptions.of('ledge'), track='pd')
    track = from_release(r.track, r.figures['release_time_s'])
    tracks = [track] * args.runs
    t_from = -0.2
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        plot_throw({str(k): r.series for k in range(args.runs)}, os.path.join(d, 'p.png'),
                   robot=robot)
        plot_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        frames = animate(robot, tracks, os.path.join(d, 'a.gif'), t_from_s=t_from,
                         t_to_s=t_from + args.seconds, frames_per_s=PICTURE_FRAMES_PER_S)
        gif_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        filmstrip(robot, tracks, os.path.join(d, 's.png'),
                  instants_s=[0.0, 0.18, 0.36, 0.54, 0.74])
        strip_s = time.perf_counter() - t0
    print(f'{args.seconds:g} s of throw, {args.runs} runs side by side, {frames} frames:')
    print(f'  GIF        {gif_s:6.1f} s wall (target < 20 s; {gif_s / frames * 1e3:.0f} ms '
          'per frame)')
    print(f'  filmstrip  {strip_s:6.1f} s wall')
    print(f'  plot       {plot_s:6.1f} s wall (baseline, same runs): GIF / plot = '
          f'{gif_s / plot_s:.1f}')


if __name__ == '__main__':
    from results import run_recorded
    sys.exit(run_recorded('bench_animate', main))
