"""How short the freefall debounce can be (issue 13, item 5; tools/detector_study.py).

Driving at 3 m/s over the bumps test's bumps with hard stops throws the robot into real
flights of 35 ms (all four wheels off the floor): no accelerometer test can tell their first
35 ms from a fall. The mode manager's default detection rides such a drive out; a debounce
5 ms shorter fires on it, so the default is as short as it can be for that drive.
"""
import dataclasses
import os
import sys

import numpy as np
import pytest

from agro_bringup.envelope import default_setting
from agro_control.mode_machine import ModeConfig, ModeMachine, ModeState

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(REPO, 'tools'))
import detector_study  # noqa: E402

HOP_DRIVE = detector_study.Drive(3.0, 0.05, 0.5, seed=1)
"""3 m/s over 5 cm x 0.5 m bumps, the stops jittered (seed 1: the sweep's worst hop)."""


@pytest.fixture(scope='module')
def hop_drive():
    setting = default_setting(noise=True)
    f, air = detector_study.record_drives([HOP_DRIVE], setting)
    return setting, f[:, 0], air[:, 0]


def freefalls(config: ModeConfig, f_m_s2: np.ndarray) -> list[float]:
    """Return the times the armed mode machine enters FREEFALL on this |f| stream (200 Hz)."""
    m = ModeMachine(config, armed=True)
    out = []
    for k, f in enumerate(f_m_s2):
        tr = m.update((k + 1) * detector_study.PERIOD_S, (float(f), 0.0, 0.0), (0.0, 0.0, 0.0))
        if tr is not None and tr.state == ModeState.FREEFALL:
            out.append(tr.time_s)
            m = ModeMachine(config, armed=True)
    return out


def test_the_default_detection_rides_out_the_35_ms_hops_of_a_3_m_s_drive(hop_drive):
    setting, f, air = hop_drive
    # the hop is real: all four wheels off the floor for 35 ms
    assert detector_study.longest_run(air[:, None])[0] * detector_study.PERIOD_S >= 0.035 - 1e-9
    config = ModeConfig.from_mapping(setting.mode)
    assert freefalls(config, f) == []
    shorter = dataclasses.replace(config,
                                  freefall_debounce_s=config.freefall_debounce_s - 0.005)
    assert freefalls(shorter, f), 'a 5 ms shorter debounce should fire on the 35 ms hop'


def test_a_release_from_a_still_hold_is_caught_in_10_ms_but_not_after_an_arm_swing(throw):
    """Whole graph: the paper's drop leaves the fixture still, the hand throw after a swing.

    Released from standing still, FREEFALL comes freefall_still_debounce_s after the first
    free-fall sample (10 ms, not 40); after the swing the full debounce stands. With
    freefall_still_time_s 0 the drop waits the 40 ms again.
    """
    from agro_bringup.param_files import node_values
    mode = node_values('mode_manager')
    drop = throw(scenario='drop', law='pd').figures
    assert drop['detection_delay_s'] == pytest.approx(mode['freefall_still_debounce_s'],
                                                      abs=1e-6), drop
    assert drop['mode_sequence'][:3] == ['GROUND', 'FREEFALL', 'LANDING'], drop
    thrown = throw(scenario='throw').figures
    assert thrown['detection_delay_s'] == pytest.approx(mode['freefall_debounce_s'],
                                                        abs=1e-6), thrown
    old = throw(scenario='drop', law='pd', mode={'freefall_still_time_s': 0.0}).figures
    assert old['detection_delay_s'] == pytest.approx(mode['freefall_debounce_s'], abs=1e-6)
    # what the 30 ms buy with pd: the drop lands more level
    level = max(abs(drop['roll_deg_at_touchdown']), abs(drop['pitch_deg_at_touchdown']))
    assert level < max(abs(old['roll_deg_at_touchdown']), abs(old['pitch_deg_at_touchdown']))
