"""The arming gate's decisions (core, no ROS) and its one constant against agro_msgs."""
import pytest
from agro_common.actuator_gate import MODE_FAULT, ActuatorGate, GateConfig
from agro_common.diagnostic_names import (DriverStatusFilter, node_of_status,
                                          qualified_node_name, status_name)


def gate() -> ActuatorGate:
    return ActuatorGate(GateConfig(mode_timeout_s=0.25))


def test_closed_until_a_fresh_armed_mode_arrives():
    g = gate()
    assert not g.enabled(0.0) and g.why_disabled(0.0) == 'no /mode received'
    g.on_mode(1.0, 0, False, 7)
    assert not g.enabled(1.0) and g.why_disabled(1.0) == 'disarmed'
    g.on_mode(1.1, 0, True, 7)
    assert g.enabled(1.1) and g.accept(1.1, 7)
    assert not g.enabled(1.36), 'a /mode older than the timeout is stale'
    assert g.why_disabled(1.36).startswith('/mode stale')


def test_fault_closes_the_gate():
    g = gate()
    g.on_mode(0.0, MODE_FAULT, True, 7)
    assert not g.accept(0.0, 7) and g.why_disabled(0.0) == 'mode FAULT'


def test_only_the_live_session_is_obeyed():
    g = gate()
    g.on_mode(0.0, 0, True, 7)
    assert not g.accept(0.0, 0), 'a stray script does not know the session'
    assert not g.accept(0.0, 8), 'a replayed bag carries an old session'
    assert g.refused == 2 and g.accept(0.0, 7)


def test_a_second_mode_session_closes_the_gate_until_one_is_silent():
    g = gate()
    g.on_mode(0.0, 0, True, 7)
    g.on_mode(0.1, 0, True, 9)          # a bag's /mode beside the live one
    assert not g.enabled(0.1) and 'two /mode sessions' in g.why_disabled(0.1)
    g.on_mode(0.2, 0, True, 7)
    assert not g.enabled(0.3)
    g.on_mode(0.5, 0, True, 7)          # the other one has been silent since 0.1
    g.on_mode(0.6, 0, True, 7)
    assert g.enabled(0.6)


def test_foreign_publishers_close_the_gate_and_are_reported_once():
    g = gate()
    g.on_mode(0.0, 0, True, 7)
    assert g.set_foreign_publishers(['/rosbag2_player on /wheels/command']) == \
        ['/rosbag2_player on /wheels/command']
    assert not g.enabled(0.0)
    assert g.set_foreign_publishers(['/rosbag2_player on /wheels/command']) == []
    assert g.set_foreign_publishers([]) == [] and g.enabled(0.0)


def test_bad_timeout_refused():
    with pytest.raises(ValueError):
        GateConfig(mode_timeout_s=0.0)


def test_mode_fault_constant_matches_the_message():
    from agro_msgs.msg import Mode
    assert Mode.FAULT == MODE_FAULT


def test_status_names_round_trip_and_namespaces_stay_apart():
    name = status_name(qualified_node_name('/', 'odrive_front'), 'link')
    assert name == '/odrive_front: link' and node_of_status(name) == '/odrive_front'
    robot = DriverStatusFilter('/')
    other = DriverStatusFilter('/agro2')
    assert robot.is_driver(name) and not other.is_driver(name)
    assert other.is_driver('/agro2/um7_driver: link')
    assert not robot.is_driver('odrive_front') and not robot.is_driver('/odrive_front:')
