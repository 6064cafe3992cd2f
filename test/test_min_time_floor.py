"""tools/min_time_floor.py.

The floor is a real, achievable minimum time (CasADi + IPOPT on the sim's flight model,
replayed in agro_sim): coarse grids here, so each solve takes seconds.
"""
import dataclasses
import json
import math
import os
import subprocess
import sys

import numpy as np

from agro_control.kinematics import flight_inertia
from agro_bringup.param_files import robot_params
from agro_sim.scenarios import get_scenario

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(REPO, 'tools'))
import min_time_floor  # noqa: E402

ROBOT = robot_params()
TOOL = os.path.join(REPO, 'tools', 'min_time_floor.py')


def _small_roll():
    return dataclasses.replace(get_scenario('drop'), roll_rad=math.radians(6.0), pitch_rad=0.0)


def _replays_within_limits(r):
    """Assert the replay is level and still by T* and kept the servo's rate and range."""
    rp = r.replay
    assert rp.ok, rp
    assert rp.level_still_s <= r.t_star_s + min_time_floor.REPLAY_SLACK_S
    assert rp.angle_at_t_star_deg <= min_time_floor.LEVEL_DEG
    assert rp.rate_at_t_star_rad_s <= min_time_floor.STILL_RAD_S
    assert rp.peak_steering_rate_rad_s <= ROBOT.steering_rate_limit_rad_s * (1 + 1e-3)
    assert ROBOT.steering_min_rad - 1e-6 <= rp.steering_min_rad
    assert rp.steering_max_rad <= ROBOT.steering_max_rad + 1e-6
    assert rp.peak_wheel_speed_rad_s < ROBOT.motor_no_load_speed_rad_s


def test_small_roll_floor_is_above_the_torque_bound_and_replays():
    """A 6 deg roll released at rest, steering free.

    T* is no less than the rest-to-rest bound 2 sqrt(theta / a_max) of four untapered 12 N
    m wheels on the least roll inertia, and the optimal controls replayed in the simulator
    are level and still by T*, within the limits.
    """
    r = min_time_floor.solve(ROBOT, _small_roll(), 'independent', delay_s=0.0, intervals=20,
                             initial_times_s=(0.2,), replay_rate_hz=1000.0)
    assert r.solver_status.startswith('optimal'), r.solver_status
    j_min = min(flight_inertia(ROBOT, np.full(4, d))[0, 0]
                for d in np.linspace(-math.pi / 2, math.pi / 2, 19))
    a_max = 4 * ROBOT.motor_torque_limit_nm / j_min
    assert r.t_star_s >= 2 * math.sqrt(math.radians(6.0) / a_max)
    _replays_within_limits(r)



def test_a_tumbling_release_ends_level_with_the_yaw_it_cannot_lose():
    """The 6 deg roll released yawing at 45 deg/s.

    No wheel on a horizontal axle takes that out, so the floor ends level with no tilt rate
    and the yaw rate left free (at rest was infeasible); the replay is level and still by
    T* with the base still yawing.
    """
    sc = dataclasses.replace(_small_roll(), rate_rad_s=(0.0, 0.0, math.radians(45.0)))
    r = min_time_floor.solve(ROBOT, sc, 'held', delay_s=0.0, intervals=20,
                             initial_times_s=(0.25,), replay_rate_hz=1000.0)
    assert r.solver_status.startswith('optimal'), r.solver_status
    assert r.t_star_s < min_time_floor.free_fall_s(sc)
    _replays_within_limits(r)
    t, roll, pitch, rate, *_ = min_time_floor.replay_trace(
        ROBOT, sc, 0.0, r.t_star_s, r.torque_nm, None, min_time_floor._preset(math.pi / 4),
        1000.0)
    assert abs(rate[-1][2]) > math.radians(30.0)      # still yawing once level


def test_freer_steering_is_faster_and_every_mode_replays():
    """The paper's drop from driving, held -> common -> independent on a coarse grid.

    Each mode's solution warm-starts the next; each is solved, replays level and still by
    its T* within the limits, and each freedom of the steering buys time.
    """
    sc = min_time_floor.paper_scenario('drop', True)
    out = min_time_floor.solve_case(ROBOT, sc, delays_s=(0.0,), intervals=16,
                                    more_guesses=False, replay_rate_hz=1000.0)
    held, common, indep = (out[(m, 0.0)] for m in min_time_floor.MODES)
    for r in (held, common, indep):
        assert r.solver_status.startswith('optimal'), (r.mode, r.solver_status)
        _replays_within_limits(r)
    assert indep.t_star_s < common.t_star_s < held.t_star_s, (
        indep.t_star_s, common.t_star_s, held.t_star_s)
    # held really holds the preset; common keeps the paper's pattern (a, -a, a, -a)
    assert np.allclose(held.steering_rad[-1], min_time_floor._preset(math.pi / 4), atol=1e-6)
    assert np.allclose(common.steering_rad * [1, -1, 1, -1],
                       common.steering_rad[:, :1], atol=1e-9)


def test_solutions_are_cached_by_problem_and_a_delay_adds_one_for_one(tmp_path):
    """A second run reads the solutions instead of solving them.

    Released at rest, 40 ms of detection delay adds 40 ms to T*.
    """
    cache = min_time_floor.Cache(str(tmp_path))
    cases = [('roll', _small_roll())]
    seen = []

    def done(label, mode, delay, r, cached):
        seen.append((mode, delay, cached, r.t_star_s))
    first = min_time_floor.floor_table(ROBOT, cases, (0.0, 0.04), ('held',), 14, cache=cache,
                                       done=done)
    second = min_time_floor.floor_table(ROBOT, cases, (0.0, 0.04), ('held',), 14,
                                        cache=cache, done=done)
    assert [s[2] for s in seen] == [False, False, True, True]
    assert len(os.listdir(tmp_path)) == 2
    t0, t40 = (first['roll'][('held', d)].t_star_s for d in (0.0, 0.04))
    assert second['roll'][('held', 0.04)].t_star_s == t40
    assert abs(t40 - t0 - 0.04) < 1e-3, (t0, t40)


def test_json_table(tmp_path):
    p = subprocess.run([sys.executable, TOOL, '--scenario', 'drop', '--roll-deg', '6',
                        '--pitch-deg', '0', '--modes', 'held', '--delay-s', '0',
                        '--intervals', '12', '--cache', str(tmp_path), '--json'],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    doc = json.loads(p.stdout)
    case = doc['cases']['drop, preset']
    assert case['replay']['held']['0']['ok']
    assert 0.05 < case['t_star_s']['held']['0'] < case['free_fall_s']


def test_bad_input_is_one_line_and_exit_2():
    for argv in (['--modes', 'fastest'], ['--delay-s', 'soon'], ['--delay-s', '-0.1']):
        p = subprocess.run([sys.executable, TOOL, *argv], capture_output=True, text=True)
        assert p.returncode == 2, argv
        assert p.stderr.strip().count('\n') == 0 and 'min_time_floor:' in p.stderr, p.stderr


def test_a_cached_solution_is_judged_again_when_read(tmp_path):
    """The replay's verdict is not trusted from the cache.

    A stored entry marked as not replayed is replayed again when read, and counts when it
    is level and still.
    """
    sc = dataclasses.replace(_small_roll(), rate_rad_s=(0.0, 0.0, math.radians(45.0)))
    cache = min_time_floor.Cache(str(tmp_path))
    kw = dict(delays_s=(0.0,), modes=('held',), intervals=20, cache=cache)
    first = min_time_floor.floor_table(ROBOT, [('c', sc)], **kw)['c'][('held', 0.0)]
    assert first.replay.ok
    (path,) = tmp_path.glob('*.json')
    doc = json.loads(path.read_text())
    doc['replay']['level_still_s'] = float('nan')      # as a stricter judging had left it
    path.write_text(json.dumps(doc))
    again = min_time_floor.floor_table(ROBOT, [('c', sc)], **kw)['c'][('held', 0.0)]
    assert again.replay.ok and again.t_star_s == first.t_star_s
