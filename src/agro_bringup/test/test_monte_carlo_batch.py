"""Monte Carlo draws in one batch: each draw lands exactly as it does alone.

Twenty drawn robots (inertias, motor and servo limits, IMU biases and latency, detection
delay, each its own noise seed) run as one simulator batch and one at a time; every cell
is the same, to the bit. And a draw run alone is the draw the envelope ran before draws
were batched: its own plant, mode and IMU values in the loop's configuration, the
controller on the nominal robot.
"""
import dataclasses
import math

import pytest

from agro_bringup import envelope as env
from agro_bringup.closed_loop import LoopConfig, run_batch
from agro_bringup.envelope import runner
from agro_common.robot_model import RobotParams

DRAWS = 20


@pytest.fixture(scope='module')
def setting():
    return env.default_setting()


def _error(cell):
    return max(abs(cell['true_roll_deg_at_touchdown']), abs(cell['true_pitch_deg_at_touchdown']))


@pytest.mark.parametrize('law', ['pd', 'off'])
def test_twenty_drawn_robots_in_one_batch_land_as_each_does_alone(setting, law):
    together, = env.monte_carlo_chunks({'scenario': 'drop'}, DRAWS, seed=7, laws=(law,),
                                       chunk_size=DRAWS)
    alone = env.monte_carlo_chunks({'scenario': 'drop'}, DRAWS, seed=7, laws=(law,),
                                   chunk_size=1)
    assert len(together.cells) == DRAWS and len(alone) == DRAWS
    batch = runner.run_chunk(setting, together)
    single = [c for ch in alone for c in runner.run_chunk(setting, ch)]
    if law == 'pd':      # (without a controller they all keep the release attitude)
        errors = [_error(c) for c in batch]
        assert len({round(e, 6) for e in errors}) == DRAWS, 'twenty different landings'
    for a, b in zip(batch, single):
        assert abs(_error(a) - _error(b)) <= 1e-9
        assert a == b, 'every figure of the cell, to the bit'


def test_a_draw_alone_is_the_robot_the_controller_does_not_know(setting):
    """The batched draw = the loop with that plant, mode and IMU values, seed (as before)."""
    chunk, = env.monte_carlo_chunks({'scenario': 'drop'}, 3, seed=7, laws=('pd',),
                                    chunk_size=3)
    cells = runner.run_chunk(setting, chunk)
    nominal = RobotParams.from_mapping(setting.robot)
    for cell, spec in zip(cells, chunk.draws):
        plant = RobotParams.from_mapping({**setting.robot, **dict(spec.robot)})
        assert plant != nominal
        cfg = LoopConfig(robot=nominal, plant=plant,
                         control={**setting.control, 'enabled': True, 'law': 'pd'},
                         mode={**setting.mode, **dict(spec.mode)},
                         sim={**setting.sim, **dict(spec.sim)}, seed=spec.seed,
                         after_touchdown_s=0.5, max_sim_time_s=6.0)
        figs, = run_batch(cfg, [env.scenario_of(cell)])
        again = runner.cell_row(setting, 'pd', {k: cell[k] for k in ('scenario', 'sample',
                                                                     'draws')}, figs)
        assert again == cell
    # and the plant matters: the nominal robot lands elsewhere
    cfg = dataclasses.replace(cfg, plant=None)
    figs, = run_batch(cfg, [env.scenario_of(cells[-1])])
    assert not math.isclose(figs['true_touchdown']['pitch_rad'],
                            math.radians(cells[-1]['true_pitch_deg_at_touchdown']),
                            abs_tol=1e-9)
