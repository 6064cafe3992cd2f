"""odrive_driver against an emulated ODrive 0.5.x on a pty: lines out, JointState in."""
from __future__ import annotations

import math

from agro_control.interfaces import (COMMAND_QOS, DIAGNOSTICS_TOPIC, SENSOR_QOS,
                                     WHEEL_COMMAND_TOPIC, WHEEL_STATE_TOPIC)
from agro_msgs.msg import WheelCommand
from diagnostic_msgs.msg import DiagnosticArray
import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from agro_drivers import odrive_codec as codec
from agro_drivers.odrive_node import OdriveDriver


def make_driver(ros, port, name='odrive_front', **params):
    base = {'port': str(port), 'wheels': ['front_right', 'front_left'], 'directions': [1, -1],
            'feedback_rate_hz': 50.0, 'error_check_period_s': 0.1,
            'diagnostics_period_s': 0.1, 'watchdog_timeout_s': 0.2,
            'robot.motor_torque_limit_nm': 12.0, 'robot.motor_no_load_speed_rad_s': 60.0}
    base.update(params)
    return ros.add(OdriveDriver(node_name=name, context=ros.context,
                                parameter_overrides=[Parameter(k, value=v)
                                                     for k, v in base.items()]))


def wheel_command(ros, mode, setpoint):
    msg = WheelCommand()
    msg.header.stamp = ros.probe.get_clock().now().to_msg()
    msg.mode = mode
    msg.setpoint = [float(v) for v in setpoint]
    return msg


def state_of(states, name):
    """Last JointState from the board that drives ``name``."""
    for msg in reversed(states):
        if name in msg.name:
            return msg
    return None


def test_codec_lines_and_setpoints():
    assert codec.torque_command(1, -2.5) == 'c 1 -2.500000\n'
    assert codec.velocity_command(0, 1.0) == 'v 0 1.000000\n'
    assert codec.write_request('axis0.requested_state', 8) == 'w axis0.requested_state 8\n'
    assert codec.parse_feedback('1.250000 -0.500000') == (1.25, -0.5)
    with pytest.raises(ValueError):
        codec.parse_feedback('invalid motor')
    sp = codec.make_setpoint(0, True, 2 * math.pi, -1, 10.0, 100.0)
    assert sp.line == 'v 0 -1.000000\n' and math.isnan(sp.torque_nm)
    sp = codec.make_setpoint(1, False, -30.0, 1, 10.0, 100.0)
    assert sp.line == 'c 1 -10.000000\n' and sp.clamped and sp.torque_nm == -10.0
    sp = codec.make_setpoint(1, False, math.inf, 1, 10.0, 100.0)
    assert sp.line == 'c 1 0.000000\n' and sp.rejected
    lb = codec.LineBuffer()
    assert lb.feed(b'1.0 2.0\r\n0\r') == ['1.0 2.0']
    assert lb.feed(b'\n') == ['0']


def test_start_sequence_and_feedback_in_ros_units(ros, odrive_factory):
    emu, dev = odrive_factory()
    emu.pos_turns = [1.0, 0.5]
    emu.vel_turns_s = [2.0, -1.0]
    states = ros.collect(JointState, WHEEL_STATE_TOPIC, SENSOR_QOS)
    make_driver(ros, dev.path)
    assert ros.spin_until(lambda: len(states) >= 3)
    for a in (0, 1):
        assert f'w axis{a}.config.watchdog_timeout 0.200000' in emu.lines
        assert f'w axis{a}.config.enable_watchdog 1' in emu.lines
        assert f'w axis{a}.requested_state 8' in emu.lines
        i_feed = emu.lines.index(f'u {a}')
        assert i_feed < emu.lines.index(f'w axis{a}.config.enable_watchdog 1')
    assert b'\r' not in emu.raw                   # lines end with \n only
    m = states[-1]
    assert list(m.name) == ['front_right', 'front_left']
    assert list(m.position) == pytest.approx([2 * math.pi, -math.pi])
    assert list(m.velocity) == pytest.approx([4 * math.pi, 2 * math.pi])
    assert list(m.effort) == [0.0, 0.0]


def test_torque_and_velocity_commands_reach_both_boards(ros, odrive_factory):
    front, front_dev = odrive_factory('ttyFront')
    rear, rear_dev = odrive_factory('ttyRear')
    states = ros.collect(JointState, WHEEL_STATE_TOPIC, SENSOR_QOS)
    make_driver(ros, front_dev.path, 'odrive_front')
    make_driver(ros, rear_dev.path, 'odrive_rear', wheels=['rear_left', 'rear_right'],
                directions=[-1, 1])
    pub = ros.probe.create_publisher(WheelCommand, WHEEL_COMMAND_TOPIC, COMMAND_QOS)
    # wheel order FR, FL, RL, RR
    cmd = wheel_command(ros, WheelCommand.MODE_TORQUE, [1.5, -2.0, 3.0, 4.0])

    def arrived():
        pub.publish(cmd)
        return ('c 1 2.000000' in front.lines and 'c 0 1.500000' in front.lines
                and 'c 0 -3.000000' in rear.lines and 'c 1 4.000000' in rear.lines)
    assert ros.spin_until(arrived)

    def efforts(name):
        msg = state_of(states, name)
        return None if msg is None else list(msg.effort)
    assert ros.spin_until(lambda: efforts('rear_left') == [3.0, 4.0]
                          and efforts('front_right') == [1.5, -2.0])
    assert list(state_of(states, 'rear_left').name) == ['rear_left', 'rear_right']

    vcmd = wheel_command(ros, WheelCommand.MODE_VELOCITY,
                         [2 * math.pi, math.pi, math.pi, -math.pi])

    def arrived_v():
        pub.publish(vcmd)
        return ('v 0 1.000000' in front.lines and 'v 1 -0.500000' in front.lines
                and 'v 0 -0.500000' in rear.lines and 'v 1 -0.500000' in rear.lines)
    assert ros.spin_until(arrived_v)


def test_limits_clamp_and_nan_gives_zero_torque(ros, odrive_factory):
    emu, dev = odrive_factory()
    node = make_driver(ros, dev.path, **{'robot.motor_torque_limit_nm': 5.0})
    pub = ros.probe.create_publisher(WheelCommand, WHEEL_COMMAND_TOPIC, COMMAND_QOS)
    bad = wheel_command(ros, WheelCommand.MODE_TORQUE, [50.0, math.nan, 0.0, 0.0])

    def arrived():
        pub.publish(bad)
        return 'c 0 5.000000' in emu.lines
    assert ros.spin_until(arrived)
    i = emu.lines.index('c 0 5.000000')
    assert emu.lines[i + 1] == 'c 1 0.000000'
    assert node.clamped >= 1 and node.rejected >= 1
    fast = wheel_command(ros, WheelCommand.MODE_VELOCITY, [-1000.0, math.inf, 0.0, 0.0])

    def arrived_v():
        pub.publish(fast)
        return 'v 0 -9.549297' in emu.lines     # -60 rad/s = -9.549297 turns/s
    assert ros.spin_until(arrived_v)
    i = emu.lines.index('v 0 -9.549297')
    assert emu.lines[i + 1] == 'c 1 0.000000'    # the infinite one became zero torque
    assert len(emu.sent('v 1')) == 0


def test_watchdog_fed_while_commands_pause_then_zero_torque(ros, odrive_factory):
    emu, dev = odrive_factory()
    make_driver(ros, dev.path, command_timeout_s=0.3)
    pub = ros.probe.create_publisher(WheelCommand, WHEEL_COMMAND_TOPIC, COMMAND_QOS)
    cmd = wheel_command(ros, WheelCommand.MODE_TORQUE, [1.0, 1.0, 0.0, 0.0])

    def arrived():
        pub.publish(cmd)
        return 'c 0 1.000000' in emu.lines
    assert ros.spin_until(arrived)
    start = len(emu.lines)
    ros.spin_for(0.6)
    later = emu.lines[start:]
    assert later.count('u 0') >= 3 and later.count('u 1') >= 3
    assert 'c 0 0.000000' in later and 'c 1 0.000000' in later     # stale command


def test_axis_error_goes_safe_then_recovers(ros, odrive_factory):
    emu, dev = odrive_factory()
    diags = ros.collect(DiagnosticArray, DIAGNOSTICS_TOPIC, COMMAND_QOS)
    node = make_driver(ros, dev.path)
    pub = ros.probe.create_publisher(WheelCommand, WHEEL_COMMAND_TOPIC, COMMAND_QOS)
    assert ros.spin_until(lambda: len(emu.sent('r axis1.controller.error')) > 0)
    emu.errors['axis1.motor.error'] = 0x1
    assert ros.spin_until(lambda: node.device.fault)
    assert ros.spin_until(lambda: 'w axis0.requested_state 1' in emu.lines
                          and 'w axis1.requested_state 1' in emu.lines)
    assert ros.spin_until(lambda: diags and diags[-1].status[0].level == b'\x02'
                          and 'axis1.motor.error=0x1' in diags[-1].status[0].message)
    values = {kv.key: kv.value for kv in diags[-1].status[0].values}
    assert values['axis1.motor.error'] == '0x1' and values['axis0.error'] == '0x0'
    n = len(emu.lines)
    cmd = wheel_command(ros, WheelCommand.MODE_TORQUE, [3.0, 3.0, 0.0, 0.0])
    for _ in range(5):
        pub.publish(cmd)
        ros.spin_for(0.05)
    assert 'c 0 3.000000' not in emu.lines[n:]
    assert 'c 0 0.000000' in emu.lines[n:]
    emu.errors['axis1.motor.error'] = 0          # cleared from outside
    closed_before = emu.lines.count('w axis0.requested_state 8')
    assert ros.spin_until(lambda: not node.device.fault)
    assert emu.lines.count('w axis0.requested_state 8') == closed_before + 1


def test_watchdog_error_from_before_is_cleared_on_start(ros, odrive_factory):
    emu, dev = odrive_factory()
    emu.errors['axis0.error'] = codec.WATCHDOG_TIMER_EXPIRED
    node = make_driver(ros, dev.path)
    assert ros.spin_until(lambda: 'sc' in emu.lines)
    ros.spin_for(0.3)
    assert not node.device.fault


def test_silent_board_then_unplugged_then_back(ros, odrive_factory):
    emu, dev = odrive_factory()
    states = ros.collect(JointState, WHEEL_STATE_TOPIC, SENSOR_QOS)
    node = make_driver(ros, dev.path)
    assert ros.spin_until(lambda: len(states) > 2)
    emu.answer = False
    assert ros.spin_until(lambda: node.device.reply_timeouts > 3)
    emu.answer = True
    n = len(states)
    assert ros.spin_until(lambda: len(states) > n + 2)
    dev.unplug()
    assert ros.spin_until(lambda: not node.link.is_open)
    ros.spin_for(0.3)
    emu.lines.clear()
    emu.pos_turns = [0.25, 0.0]
    dev.replug()
    assert ros.spin_until(lambda: 'w axis1.requested_state 8' in emu.lines, 10.0)
    assert ros.spin_until(lambda: states[-1].position[0] == pytest.approx(math.pi / 2))
    assert node.link.losses == 1


def test_garbled_replies_are_counted_not_published(ros, odrive_factory):
    emu, dev = odrive_factory()
    emu.pos_turns = [0.5, 0.5]
    states = ros.collect(JointState, WHEEL_STATE_TOPIC, SENSOR_QOS)
    node = make_driver(ros, dev.path)
    assert ros.spin_until(lambda: len(states) > 2)
    emu.garble = True
    assert ros.spin_until(lambda: node.device.bad_replies > 5)
    n = len(states)
    ros.spin_for(0.2)
    assert len(states) == n                      # nothing published from noise
    assert not node.device.fault                 # unreadable error words are not errors
    emu.garble = False
    assert ros.spin_until(lambda: len(states) > n + 2)
    assert states[-1].position[0] == pytest.approx(math.pi)


def test_shutdown_requests_idle(ros, odrive_factory):
    emu, dev = odrive_factory()
    states = ros.collect(JointState, WHEEL_STATE_TOPIC, SENSOR_QOS)
    node = make_driver(ros, dev.path)
    assert ros.spin_until(lambda: len(states) > 0)
    ros.remove(node)
    assert ros.spin_until(lambda: 'w axis1.requested_state 1' in emu.lines, 2.0)
    assert 'c 0 0.000000' in emu.lines[-4:]
    assert not node._thread.is_alive()


def test_bad_parameters_refused(ros, odrive_factory):
    _, dev = odrive_factory()
    with pytest.raises(ValueError, match='unknown wheel'):
        OdriveDriver(context=ros.context, parameter_overrides=[
            Parameter('port', value=str(dev.path)), Parameter('wheels', value=['a', 'b'])])
    with pytest.raises(ValueError, match='directions'):
        OdriveDriver(context=ros.context, parameter_overrides=[
            Parameter('port', value=str(dev.path)), Parameter('directions', value=[1, 2])])
