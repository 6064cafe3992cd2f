"""Every transition of the mode state machine, driven by sample times only."""
import dataclasses
import math

import pytest

from agro_control.mode_machine import ModeConfig, ModeMachine, ModeState
from agro_common.robot_model import STANDARD_GRAVITY_M_S2 as G

REST = (0.0, 0.0, G)
FALL = (0.0, 0.0, 0.1)
STILL = (0.0, 0.0, 0.0)
DT = 0.005


@pytest.fixture
def config(mode_defaults):
    return ModeConfig.from_mapping(mode_defaults)


def feed(m, t0, force, rate, duration_s, dt=DT):
    """Feed samples from t0 for duration_s; return (next time, transitions)."""
    out = []
    n = int(round(duration_s / dt))
    for i in range(n):
        tr = m.update(t0 + i * dt, force, rate)
        if tr is not None:
            out.append(tr)
    return t0 + n * dt, out


def airborne(config):
    m = ModeMachine(config, armed=True)
    t, trs = feed(m, 0.0, REST, STILL, 0.1)
    t, trs = feed(m, t, FALL, STILL, 0.1)
    assert m.state == ModeState.FREEFALL
    return m, t


def test_state_values_match_the_mode_message():
    from agro_msgs.msg import Mode
    assert [s.value for s in ModeState] == [Mode.GROUND, Mode.FREEFALL, Mode.LANDING,
                                            Mode.FAULT]


def test_defaults_catch_a_fall_within_50_ms_at_100_hz_and_up(config):
    for rate_hz in (100.0, 200.0, 255.0, 500.0):
        dt = 1.0 / rate_hz
        m = ModeMachine(config, armed=True)
        t, _ = feed(m, 0.0, REST, STILL, 0.1, dt)
        release = t - 0.5 * dt    # released between two samples
        _, trs = feed(m, t, FALL, STILL, 0.2, dt)
        assert trs[0].state == ModeState.FREEFALL
        assert trs[0].time_s - release <= 0.05


def test_ground_to_freefall_after_the_debounce(config):
    m = ModeMachine(config, armed=True)
    t, _ = feed(m, 0.0, REST, STILL, 0.05)
    t_fall = t
    _, trs = feed(m, t, FALL, STILL, 0.1)
    assert len(trs) == 1 and trs[0].previous == ModeState.GROUND
    assert trs[0].state == ModeState.FREEFALL and 'freefall' in trs[0].reason
    assert trs[0].time_s == pytest.approx(t_fall + config.freefall_debounce_s)


def still_enabled(config, still_time_s=0.2):
    return dataclasses.replace(config, freefall_still_time_s=still_time_s)


def test_a_fall_from_a_still_hold_is_detected_after_the_short_debounce(config):
    """Issue 13.5: released from standing still, FREEFALL after freefall_still_debounce_s."""
    c = still_enabled(config)
    assert c.freefall_still_debounce_s < c.freefall_debounce_s
    m = ModeMachine(c, armed=True)
    t, _ = feed(m, 0.0, REST, STILL, c.freefall_still_time_s + 2 * DT)
    t_fall = t
    _, trs = feed(m, t, FALL, STILL, 0.1)
    assert len(trs) == 1 and trs[0].state == ModeState.FREEFALL, trs
    assert 'still' in trs[0].reason
    assert trs[0].time_s == pytest.approx(t_fall + c.freefall_still_debounce_s)


def test_a_fall_after_motion_or_too_short_a_still_hold_waits_the_full_debounce(config):
    c = still_enabled(config)
    shaken = (0.0, 0.0, G + 2.0 * c.freefall_still_accel_tolerance_m_s2)
    turning = (0.0, 2.0 * c.freefall_still_rate_rad_s, 0.0)
    for force, rate, still_s in ((shaken, STILL, 1.0), (REST, turning, 1.0),
                                 (shaken, STILL, c.freefall_still_time_s - 2 * DT)):
        m = ModeMachine(c, armed=True)
        t, _ = feed(m, 0.0, REST, STILL, 1.0)
        t, _ = feed(m, t, force, rate, 0.1)             # moving just before the fall ...
        if still_s < 1.0:
            t, _ = feed(m, t, REST, STILL, still_s)      # ... or not still for long enough
        t_fall = t
        _, trs = feed(m, t, FALL, STILL, 0.1)
        assert len(trs) == 1 and 'still' not in trs[0].reason, (force, rate, trs)
        assert trs[0].time_s == pytest.approx(t_fall + c.freefall_debounce_s)


def test_arming_a_robot_standing_still_keeps_its_still_hold(config):
    """The attitude controller's copy learns the arming later, from /mode; both must agree."""
    c = still_enabled(config)
    m = ModeMachine(c, armed=False)
    t, _ = feed(m, 0.0, REST, STILL, c.freefall_still_time_s + 2 * DT)
    m.arm(t, 0.0)
    _, trs = feed(m, t, FALL, STILL, 0.1)
    assert trs[0].time_s == pytest.approx(t + c.freefall_still_debounce_s), trs


def test_no_still_hold_time_selects_the_40_ms_detection_for_every_fall(config):
    """freefall_still_time_s 0: every fall waits freefall_debounce_s (before issue 13.5)."""
    m = ModeMachine(still_enabled(config, 0.0), armed=True)
    t, _ = feed(m, 0.0, REST, STILL, 2.0)
    _, trs = feed(m, t, FALL, STILL, 0.1)
    assert trs[0].time_s == pytest.approx(t + config.freefall_debounce_s)


def test_short_dips_do_not_trigger(config):
    # a bump: |f| below the threshold for less than the debounce, repeatedly
    m = ModeMachine(config, armed=True)
    t = 0.0
    short = config.freefall_debounce_s - 2 * DT
    for _ in range(50):
        t, trs = feed(m, t, FALL, STILL, short)
        assert not trs
        t, trs = feed(m, t, REST, STILL, 0.02)
        assert not trs
    # hard braking (1 g of deceleration) only raises |f|
    t, trs = feed(m, t, (-G, 0.0, G), STILL, 1.0)
    assert not trs and m.state == ModeState.GROUND


def test_disarmed_never_enters_freefall(config):
    m = ModeMachine(config, armed=False)
    _, trs = feed(m, 0.0, FALL, STILL, 0.5)
    assert not trs and m.state == ModeState.GROUND


def test_freefall_to_landing_on_impact(config):
    m, t = airborne(config)
    tr = m.update(t, (0.0, 0.0, config.impact_threshold_m_s2 + 1.0), STILL)
    assert tr is not None and tr.state == ModeState.LANDING and 'impact' in tr.reason


def test_freefall_to_landing_on_sustained_contact(config):
    m, t = airborne(config)
    f = (0.0, 0.0, 0.5 * (config.contact_threshold_m_s2 + config.impact_threshold_m_s2))
    t2, trs = feed(m, t, f, STILL, config.contact_debounce_s + 2 * DT)
    assert len(trs) == 1 and trs[0].state == ModeState.LANDING
    assert 'contact' in trs[0].reason
    assert trs[0].time_s == pytest.approx(t + config.contact_debounce_s)


def test_landing_to_ground_once_settled(config):
    m, t = airborne(config)
    m.update(t, (0.0, 0.0, 40.0), STILL)
    assert m.state == ModeState.LANDING
    # still rolling: no
    t, trs = feed(m, t + DT, REST, (0.0, 2 * config.settle_rate_rad_s, 0.0), 0.5)
    assert not trs
    t, trs = feed(m, t, REST, STILL, config.settle_time_s + 2 * DT)
    assert len(trs) == 1 and trs[0].state == ModeState.GROUND and trs[0].armed


def test_imu_timeout_faults_only_when_armed(config):
    m = ModeMachine(config, armed=False)
    assert m.check_imu_timeout(1.0, 10.0) is None
    m = ModeMachine(config, armed=True)
    assert m.check_imu_timeout(1.0, 0.5 * config.imu_timeout_s) is None
    tr = m.check_imu_timeout(1.0, 2 * config.imu_timeout_s)
    assert tr is not None and tr.state == ModeState.FAULT and not tr.armed
    assert 'IMU' in tr.reason


def test_imu_timeout_in_freefall(config):
    m, t = airborne(config)
    tr = m.check_imu_timeout(t, 2 * config.imu_timeout_s)
    assert tr.previous == ModeState.FREEFALL and tr.state == ModeState.FAULT


def test_driver_fault_from_any_state_and_rearm(config):
    m, t = airborne(config)
    tr = m.driver_fault(t, 'odrive axis error')
    assert tr.state == ModeState.FAULT and not m.armed and 'odrive' in tr.reason
    assert m.driver_fault(t, 'again') is None
    # a fault holds until re-armed, whatever the IMU says
    _, trs = feed(m, t, FALL, STILL, 0.2)
    assert not trs and m.state == ModeState.FAULT
    ok, _, tr = m.arm(t, imu_silence_s=0.0)
    assert ok and tr.state == ModeState.GROUND and tr.armed


def test_arm_refused_while_imu_silent(config):
    m = ModeMachine(config, armed=False)
    ok, msg, tr = m.arm(0.0, imu_silence_s=math.inf)
    assert not ok and tr is None and not m.armed
    ok, msg, tr = m.arm(0.0, imu_silence_s=0.0)
    assert ok and m.armed and tr.state == ModeState.GROUND and tr.reason == 'armed'
    ok, msg, tr = m.arm(0.0, imu_silence_s=0.0)
    assert ok and tr is None  # already armed: nothing changes


def test_disarm_in_flight_returns_to_ground(config):
    m, t = airborne(config)
    tr = m.disarm(t)
    assert tr.state == ModeState.GROUND and not tr.armed
    assert m.disarm(t) is None


def test_landing_does_not_return_to_freefall(config):
    m, t = airborne(config)
    m.update(t, (0.0, 0.0, 40.0), STILL)
    _, trs = feed(m, t + DT, FALL, STILL, 0.2)
    assert not trs and m.state == ModeState.LANDING


def test_bad_thresholds_are_refused(mode_defaults):
    bad = dict(mode_defaults, freefall_threshold_m_s2=8.0, contact_threshold_m_s2=7.0)
    with pytest.raises(ValueError):
        ModeConfig.from_mapping(bad)


def test_a_follower_takes_arming_and_fault_from_the_authority(config):
    """The attitude controller's copy: arming and FAULT from /mode, flight from samples."""
    m = ModeMachine(config)
    assert m.follow(0.0, ModeState.GROUND, True, 'armed').armed
    assert m.follow(0.01, ModeState.GROUND, True, 'armed') is None   # republication
    t = 0.02
    while m.state != ModeState.FREEFALL:
        m.update(t, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        t += 0.005
    tr = m.follow(t, ModeState.FAULT, False, 'driver fault: x')
    assert tr.previous == ModeState.FREEFALL and m.state == ModeState.FAULT and not m.armed
    assert m.follow(t, ModeState.FAULT, False, 'driver fault: x') is None
    tr = m.follow(t + 1, ModeState.GROUND, True, 're-armed')
    assert m.state == ModeState.GROUND and m.armed
    assert m.follow(t + 2, ModeState.GROUND, False, 'disarmed').state == ModeState.GROUND
    assert not m.armed
