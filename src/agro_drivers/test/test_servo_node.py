"""servo_driver against a byte-recording Maestro on a pty.

The arming gate, the pulses, and the steering/state estimate from the servo model the
simulator uses.
"""
from __future__ import annotations

import math
import os

from agro_common.interfaces import (COMMAND_QOS, DIAGNOSTICS_TOPIC, SENSOR_QOS,
                                    STEERING_COMMAND_TOPIC, STEERING_STATE_TOPIC)
from agro_bringup.param_files import robot_overrides, robot_params
from agro_common.param_spec import markdown_table
from agro_msgs.msg import Mode, SteeringCommand
from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from agro_drivers.maestro import codec
from agro_drivers.maestro.node import PARAMS, ServoDriver

ROBOT_FILE = robot_overrides()
"""robot.* from the robot parameter file, as a launch file passes it."""

CHANNELS = [0, 1, 2, 5]


def make_driver(ros, port, **params):
    """Return a servo_driver on ``port``; robot.* from the robot parameter file."""
    base = {'port': str(port), 'channels': CHANNELS,
            'center_us': [1500.0, 1500.0, 1500.0, 1510.0],
            'us_per_rad': [500.0, -500.0, 500.0, 500.0], 'min_us': 900.0, 'max_us': 2100.0,
            'reconnect_period_s': 0.05}
    base.update(params)
    return ros.add(ServoDriver(context=ros.context, parameter_overrides=ROBOT_FILE + [
        Parameter(k, value=v) for k, v in base.items()]))


def targets(raw: bytes) -> list[tuple[int, int]]:
    """(channel, quarter-us) decoded independently: 0x84, ch, low 7 bits, high 7 bits."""
    out = []
    assert len(raw) % 4 == 0
    for i in range(0, len(raw), 4):
        assert raw[i] == 0x84
        out.append((raw[i + 1], raw[i + 2] | (raw[i + 3] << 7)))
    return out


def steering(ros, graph, angles, session=None):
    msg = SteeringCommand()
    msg.header.stamp = ros.probe.get_clock().now().to_msg()
    msg.angle = [float(a) for a in angles]
    msg.session = graph.session if session is None else session
    return msg


def steer(ros, graph, angles, session=None):
    graph.steering_pub.publish(steering(ros, graph, angles, session))


def wait_matched(ros, graph):
    assert ros.spin_until(lambda: graph.steering_pub.get_subscription_count() > 0)
    ros.spin_for(0.2)                            # and the reader side, and /mode


def started_driver(ros, pty_factory, graph, angles, **params):
    """Start an armed servo_driver on a Maestro pty: (device, node).

    It is commanded ``angles`` until the first four targets (16 bytes) are written.
    """
    graph.armed = True
    dev = pty_factory('ttyMaestro')
    node = make_driver(ros, dev.path, **params)
    wait_matched(ros, graph)
    steer(ros, graph, angles)
    assert ros.spin_until(lambda: len(dev.received) >= 16)
    return dev, node


def test_codec_reference_example():
    # Maestro guide 5.e: 1500 us on channel 2 is 84 02 70 2E
    assert codec.set_target(2, codec.us_to_quarter_us(1500.0)) == bytes.fromhex('8402702E')
    assert codec.decode_set_targets(bytes.fromhex('8402702E')) == [(2, 6000)]
    with pytest.raises(ValueError):
        codec.set_target(24, 6000)
    with pytest.raises(ValueError):
        codec.ServoCalibration(1500.0, 0.0, 900.0, 2100.0)


def test_angles_to_pulses_clamped_and_state_is_the_model_estimate(ros, pty_factory,
                                                                  actuator_graph):
    graph = actuator_graph
    graph.armed = True
    dev = pty_factory('ttyMaestro')
    states = ros.collect(JointState, STEERING_STATE_TOPIC, SENSOR_QOS)
    node = make_driver(ros, dev.path)
    wait_matched(ros, graph)
    assert dev.received == b'' and states == []  # nothing until the first command
    steer(ros, graph, [0.0, 0.5, -0.5, 2.0])
    assert ros.spin_until(lambda: len(dev.received) >= 16 and states)
    # FR 1500 us; FL 1500 - 250; RL 1500 - 250; RR 1510 + 1000 -> clamped to 2100
    assert targets(bytes(dev.received[:16])) == [(0, 6000), (1, 5000), (2, 5000), (5, 8400)]
    assert node.clamped == 1
    sent = [0.0, 0.5, -0.5, (2100 - 1510) / 500.0]
    # an estimate: the servos start from 0 and move at most at the robot's rate limit
    assert list(states[0].name) == ['front_right', 'front_left', 'rear_left', 'rear_right']
    assert ros.spin_until(lambda: list(states[-1].velocity) == [0.0] * 4 and
                          list(states[-1].position) == pytest.approx(sent))   # arrived
    assert any(0.0 < m.position[1] < 0.45 and m.velocity[1] > 0.0 for m in states)  # moving
    assert list(states[-1].position) == pytest.approx(sent)
    rate = robot_params().steering_rate_limit_rad_s
    assert all(abs(v) <= rate + 1e-9 for m in states for v in m.velocity)


def test_servo_estimate_follows_the_simulated_servo_exactly(ros, pty_factory):
    """The driver's model and the simulator's servo, same robot parameters, same commands."""
    from agro_sim.scenarios import get_scenario
    from agro_sim.simulation import Simulation
    node = make_driver(ros, pty_factory('ttyMaestro').path)
    sim = Simulation(robot_params(), [get_scenario('ground')])
    model = node.model
    assert model.step_s == sim.dt_s
    model.delta = sim.state.delta[0].copy()
    rng = np.random.default_rng(3)
    worst = 0.0
    moved = 0.0
    for k in range(1500):                        # 1.5 s, new targets every 0.05-0.25 s
        if k % 100 == 0 or k % 300 == 50:
            target = rng.uniform(-2.0, 2.0, 4)   # beyond the steering range too
            sim.set_steering_command(target[None, :])
            model.set_target(target)
        sim.step(1)
        model.advance(sim.dt_s)
        worst = max(worst, float(np.max(np.abs(sim.state.delta[0] - model.delta))))
        moved = max(moved, float(np.max(np.abs(model.delta_dot))))
    assert worst < 1e-12
    assert moved > 1.0                           # the servos did move


def test_nan_or_short_message_refused_servos_hold(ros, pty_factory, actuator_graph):
    graph = actuator_graph
    dev, node = started_driver(ros, pty_factory, graph, [0.2, 0.2, 0.2, 0.2])
    # A list of the wrong length, published without the field check, goes out with the
    # missing angles read from memory rclpy does not own: subnormal doubles as seen on the
    # wire (1.76e-315 in one run), or anything else in another, so the wrong-length cases
    # are given here as those subnormals to keep the test deterministic.
    short = [1.763706536e-315, 0.4, 0.4, 0.4]
    tail = [0.4, 0.4, 0.4, 5e-324]
    for angles in ([math.nan, 0.4, 0.4, 0.4], [0.4, 0.4, math.inf, 0.4], short, tail):
        msg = steering(ros, graph, [0.0] * 4)
        msg._check_fields = False                # a publisher without ROS_PYTHON_CHECK_FIELDS
        msg.angle = angles                       # rclpy publishes it (no field check)
        graph.steering_pub.publish(msg)
    assert ros.spin_until(lambda: node.rejected == 4)
    assert len(dev.received) == 16               # nothing written: the servos hold
    assert node.gate.refusals.counts['non-finite'] == 2
    assert node.gate.refusals.counts['uninitialised'] == 2
    steer(ros, graph, [0.4, 0.4, 0.4, 0.4])
    assert ros.spin_until(lambda: len(dev.received) >= 32)
    assert targets(bytes(dev.received[16:32]))[0] == (0, 6800)


@pytest.mark.parametrize('how', ['disarmed', 'stray', 'wrong session', 'silent', 'fault'])
def test_gate_closed_servos_hold(ros, pty_factory, actuator_graph, how):
    graph = actuator_graph
    diags = ros.collect(DiagnosticArray, DIAGNOSTICS_TOPIC, COMMAND_QOS)
    dev, node = started_driver(ros, pty_factory, graph, [0.1, 0.1, 0.1, 0.1],
                               diagnostics_period_s=0.1)
    session = None
    stray = None
    if how == 'disarmed':
        graph.armed = False
    elif how == 'fault':
        graph.state = Mode.FAULT
    elif how == 'silent':
        graph.publishing = False
    elif how == 'wrong session':
        session = graph.session + 1
    else:
        stray = graph.node('joystick').create_publisher(SteeringCommand,
                                                        STEERING_COMMAND_TOPIC, COMMAND_QOS)
        assert ros.spin_until(lambda: node.gate.sub.gate.reported)
    if how != 'wrong session':
        assert ros.spin_until(lambda: node.gate.sub.why_disabled() != '')

    def refused():
        if stray is not None:
            stray.publish(steering(ros, graph, [0.9] * 4))
        steer(ros, graph, [0.9] * 4, session)
        return sum(node.gate.refusals.counts.values()) >= 5
    assert ros.spin_until(refused)
    assert len(dev.received) == 16               # held where they were
    if how in ('stray', 'wrong session', 'silent'):
        def warned():
            return any(st.level == b'\x01' and st.name.endswith('servo_driver: commands')
                       for a in diags for st in a.status)
        assert ros.spin_until(warned)


def test_unplugged_maestro_gets_last_targets_when_back(ros, pty_factory, actuator_graph):
    graph = actuator_graph
    dev, node = started_driver(ros, pty_factory, graph, [0.1, 0.1, 0.1, 0.1])
    dev.unplug()

    def lost():                                  # commands written into a dead port
        steer(ros, graph, [-0.1, -0.1, -0.1, -0.1])
        return not node.link.is_open
    assert ros.spin_until(lost)
    dev.received.clear()
    dev.replug()
    assert ros.spin_until(lambda: len(dev.received) >= 16, 5.0)
    assert targets(bytes(dev.received[:16])) == [(0, 5800), (1, 6200), (2, 5800), (5, 5840)]
    assert node.link.losses == 1


def test_shutdown_turns_pulses_off(ros, pty_factory, actuator_graph):
    graph = actuator_graph
    dev, node = started_driver(ros, pty_factory, graph, [0.0] * 4)
    ros.remove(node)
    assert ros.spin_until(lambda: len(dev.received) >= 32, 2.0)
    assert targets(bytes(dev.received[16:32])) == [(c, 0) for c in CHANNELS]


@pytest.mark.parametrize('name, value, match', [
    ('channels', [0, 0, 1, 2], 'different'), ('channels', [0, 1, 2, 24], 'channels\\[3\\]'),
    ('channels', [0, 1, 2], '3 values'),
    ('center_us', [3000.0, 1500.0, 1500.0, 1500.0], 'center_us\\[0\\]'),
    ('us_per_rad', [0.0, 500.0, 500.0, 500.0], 'us_per_rad\\[0\\] = 0'),
    ('max_us', 5000.0, 'max_us'), ('min_us', 2500.0, 'below max_us'),
    ('state_rate_hz', 0.0, 'state_rate_hz'), ('port', '', 'empty'),
    ('centre_us', [1500.0] * 4, 'unknown parameter centre_us')])
def test_bad_parameters_refused(refused, pty_factory, name, value, match):
    dev = pty_factory('ttyMaestro')
    refused(ServoDriver, {'port': str(dev.path), name: value}, match, 'servo_driver',
            robot=True)


def test_readme_table_is_the_spec():
    readme = os.path.join(os.path.dirname(__file__), '..', 'README.md')
    with open(readme) as f:
        assert markdown_table(PARAMS) in f.read()
