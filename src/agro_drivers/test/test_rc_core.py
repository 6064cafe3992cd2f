"""RcLogic without ROS.

The failsafe, the frame-lost timer, the arm-switch edges (with the neutral-stick rule)
and the disarm retry, on a clock the test sets.
"""
from __future__ import annotations

import pytest

from agro_drivers.sbus import codec
from agro_drivers.sbus.core import ZERO, ArmRequests, RcConfig, RcLogic

CENTER, LOW, HIGH = 992, 172, 1811
ARM_CH = 4


def config(**kw):
    base = dict(channels=[1, 0, 3, ARM_CH], scales=[2.0, -1.0, -2.0], center_value=991.5,
                half_range_value=819.5, deadband=0.05, arm_threshold=0.5, timeout_s=0.1,
                frame_lost_timeout_s=0.0)
    base.update(kw)
    return RcConfig(**base)


def frame(arm=False, x=CENTER, lost=False, failsafe=False):
    ch = [CENTER] * codec.NUM_CHANNELS
    ch[1] = x
    ch[ARM_CH] = HIGH if arm else LOW
    return codec.SbusFrame(tuple(ch), False, False, lost, failsafe)


def arm_logic(logic, t=0.0):
    logic.on_frame(t, frame(arm=False))
    logic.on_frame(t + 0.01, frame(arm=True))
    assert logic.arm.take(True) is True
    logic.arm.done(True, True)


def test_switch_edges_and_the_switch_on_at_start():
    logic = RcLogic(config())
    out = logic.on_frame(0.0, frame(arm=True))
    assert [e.level for e in out.events] == ['info', 'warning']   # on at start: no arm
    assert logic.arm.target is None
    assert logic.on_frame(0.01, frame(arm=True)).events == []     # warned once, not per frame
    logic.on_frame(0.02, frame(arm=False))
    assert logic.arm.target is False
    logic.arm.take(True)
    logic.arm.done(False, True)
    logic.on_frame(0.03, frame(arm=True))
    assert logic.arm.target is True


def test_arm_edge_with_a_stick_off_centre_is_refused_until_toggled():
    logic = RcLogic(config())
    logic.on_frame(0.0, frame(arm=False, x=HIGH))
    out = logic.on_frame(0.01, frame(arm=True, x=HIGH))
    assert out.axes[0] == pytest.approx(2.0)
    assert logic.arm.target is None and logic.refused_arms == 1
    assert 'centre the sticks' in out.events[0].text
    logic.on_frame(0.02, frame(arm=True))            # centred with the switch on: no arm
    assert logic.arm.target is None
    logic.on_frame(0.03, frame(arm=False))
    logic.arm.take(True)
    logic.arm.done(False, True)
    out = logic.on_frame(0.04, frame(arm=True))
    assert logic.arm.target is True and out.axes == ZERO


def test_failsafe_zeroes_and_disarms_once_and_needs_a_toggle():
    logic = RcLogic(config())
    arm_logic(logic)
    logic.on_frame(0.02, frame(arm=True, x=HIGH))
    out = logic.on_frame(0.03, frame(arm=True, x=HIGH, failsafe=True))
    assert out.axes == ZERO and logic.arm.target is False and logic.outages == 1
    out = logic.on_frame(0.04, frame(arm=True, x=HIGH, failsafe=True))
    assert out.axes == ZERO and out.events == [] and logic.outages == 1
    logic.arm.take(True)
    logic.arm.done(False, True)
    out = logic.on_frame(0.05, frame(arm=True))      # link back, switch still on
    assert logic.arm.target is None and out.axes == ZERO and logic.link_ok


def test_frame_lost_timer():
    logic = RcLogic(config(frame_lost_timeout_s=0.05))
    arm_logic(logic)
    logic.arm.take(True)
    out = logic.on_frame(1.00, frame(arm=True, x=HIGH, lost=True))
    assert out.axes is None and logic.link_ok         # held: nothing driven, no outage yet
    assert logic.on_frame(1.04, frame(arm=True, x=HIGH, lost=True)).axes is None
    out = logic.on_frame(1.05, frame(arm=True, x=HIGH, lost=True))
    assert out.axes == ZERO and logic.arm.target is False and logic.outage_reason == 'frame lost'
    # a good frame in between restarts the timer
    logic = RcLogic(config(frame_lost_timeout_s=0.05))
    arm_logic(logic)
    logic.on_frame(1.00, frame(arm=True, lost=True))
    logic.on_frame(1.03, frame(arm=True))
    logic.on_frame(1.06, frame(arm=True, lost=True))
    assert logic.link_ok and logic.on_frame(1.10, frame(arm=True, lost=True)).axes is None
    assert logic.on_frame(1.11, frame(arm=True, lost=True)).axes == ZERO


def test_no_frames_for_timeout_is_an_outage():
    logic = RcLogic(config(timeout_s=0.1))
    assert logic.check(5.0).axes is None             # never received: nothing to time out
    arm_logic(logic, t=1.0)
    assert logic.check(1.10).axes is None
    out = logic.check(1.12)
    assert out.axes == ZERO and logic.arm.target is False
    assert 'no SBUS frame for 0.1 s' in out.events[0].text
    assert logic.check(1.5).axes is None             # once per outage


def test_arm_requests_retry_a_disarm_but_not_an_arm():
    req = ArmRequests()
    assert req.take(True) is None
    req.request(True)
    assert req.take(False) is None                   # no service yet: kept
    assert req.take(True) is True and req.take(True) is None   # one call in flight
    req.done(True, False)
    assert req.target is None                        # a refused arm is dropped
    req.request(False)
    assert req.take(True) is False
    req.done(False, False)
    assert req.take(True) is False                   # a refused disarm is sent again
    req.done(False, True)
    assert req.take(True) is None and req.sent == [True, False, False]
    req.request(True)
    req.take(True)
    req.request(False)                               # the newer request wins
    req.done(True, True)
    assert req.target is False


def test_config_refuses_channels_outside_sbus():
    with pytest.raises(ValueError, match='channels'):
        config(channels=[1, 0, 3, 16])
