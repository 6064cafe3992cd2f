"""servo_driver against a byte-recording Maestro on a pty."""
from __future__ import annotations

import math

from agro_control.interfaces import (COMMAND_QOS, SENSOR_QOS, STEERING_COMMAND_TOPIC,
                                     STEERING_STATE_TOPIC)
from agro_msgs.msg import SteeringCommand
import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from agro_drivers import maestro_codec as codec
from agro_drivers.servo_node import ServoDriver

CHANNELS = [0, 1, 2, 5]


def make_driver(ros, port, **params):
    base = {'port': str(port), 'channels': CHANNELS,
            'center_us': [1500.0, 1500.0, 1500.0, 1510.0],
            'us_per_rad': [500.0, -500.0, 500.0, 500.0], 'min_us': 900.0, 'max_us': 2100.0,
            'reconnect_period_s': 0.05}
    base.update(params)
    return ros.add(ServoDriver(context=ros.context, parameter_overrides=[
        Parameter(k, value=v) for k, v in base.items()]))


def targets(raw: bytes) -> list[tuple[int, int]]:
    """(channel, quarter-us) decoded independently: 0x84, ch, low 7 bits, high 7 bits."""
    out = []
    assert len(raw) % 4 == 0
    for i in range(0, len(raw), 4):
        assert raw[i] == 0x84
        out.append((raw[i + 1], raw[i + 2] | (raw[i + 3] << 7)))
    return out


def steer(ros, pub, angles):
    msg = SteeringCommand()
    msg.header.stamp = ros.probe.get_clock().now().to_msg()
    msg.angle = [float(a) for a in angles]
    pub.publish(msg)


def test_codec_reference_example():
    # hardware.md 3: 1500 us on channel 2 is 84 02 70 2E
    assert codec.set_target(2, codec.us_to_quarter_us(1500.0)) == bytes.fromhex('8402702E')
    assert codec.decode_set_targets(bytes.fromhex('8402702E')) == [(2, 6000)]
    with pytest.raises(ValueError):
        codec.set_target(24, 6000)
    with pytest.raises(ValueError):
        codec.ServoCalibration(1500.0, 0.0, 900.0, 2100.0)


def test_angles_to_pulses_clamped_and_state(ros, pty_factory):
    dev = pty_factory('ttyMaestro')
    states = ros.collect(JointState, STEERING_STATE_TOPIC, SENSOR_QOS)
    node = make_driver(ros, dev.path)
    pub = ros.probe.create_publisher(SteeringCommand, STEERING_COMMAND_TOPIC, COMMAND_QOS)
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0)
    assert dev.received == b''                   # nothing until the first command
    steer(ros, pub, [0.0, 0.5, -0.5, 2.0])
    assert ros.spin_until(lambda: len(dev.received) >= 16 and states)
    # FR 1500 us; FL 1500 - 250; RL 1500 - 250; RR 1510 + 1000 -> clamped to 2100
    assert targets(bytes(dev.received[:16])) == [(0, 6000), (1, 5000), (2, 5000), (5, 8400)]
    m = states[-1]
    assert list(m.name) == ['front_right', 'front_left', 'rear_left', 'rear_right']
    assert list(m.position) == pytest.approx([0.0, 0.5, -0.5, (2100 - 1510) / 500.0])
    assert node.clamped == 1


def test_nan_angle_holds_last_target(ros, pty_factory):
    dev = pty_factory('ttyMaestro')
    states = ros.collect(JointState, STEERING_STATE_TOPIC, SENSOR_QOS)
    node = make_driver(ros, dev.path)
    pub = ros.probe.create_publisher(SteeringCommand, STEERING_COMMAND_TOPIC, COMMAND_QOS)
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0)
    steer(ros, pub, [0.2, 0.2, 0.2, 0.2])
    assert ros.spin_until(lambda: len(dev.received) >= 16)
    steer(ros, pub, [math.nan, 0.4, 0.4, 0.4])
    assert ros.spin_until(lambda: len(dev.received) >= 32 and len(states) >= 2)
    second = targets(bytes(dev.received[16:32]))
    assert second[0] == (0, 6400)                # FR held at 0.2 rad = 1600 us
    assert second[1] == (1, 5200)                # FL 1500 - 200 us
    assert states[-1].position[0] == pytest.approx(0.2)
    assert node.rejected == 1


def test_unplugged_maestro_gets_last_targets_when_back(ros, pty_factory):
    dev = pty_factory('ttyMaestro')
    node = make_driver(ros, dev.path)
    pub = ros.probe.create_publisher(SteeringCommand, STEERING_COMMAND_TOPIC, COMMAND_QOS)
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0)
    steer(ros, pub, [0.1, 0.1, 0.1, 0.1])
    assert ros.spin_until(lambda: len(dev.received) >= 16)
    dev.unplug()

    def lost():                                  # commands written into a dead port
        steer(ros, pub, [-0.1, -0.1, -0.1, -0.1])
        return not node.link.is_open
    assert ros.spin_until(lost)
    dev.received.clear()
    dev.replug()
    assert ros.spin_until(lambda: len(dev.received) >= 16, 5.0)
    assert targets(bytes(dev.received[:16])) == [(0, 5800), (1, 6200), (2, 5800), (5, 5840)]
    assert node.link.losses == 1


def test_shutdown_turns_pulses_off(ros, pty_factory):
    dev = pty_factory('ttyMaestro')
    node = make_driver(ros, dev.path)
    pub = ros.probe.create_publisher(SteeringCommand, STEERING_COMMAND_TOPIC, COMMAND_QOS)
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0)
    steer(ros, pub, [0.0] * 4)
    assert ros.spin_until(lambda: len(dev.received) >= 16)
    ros.remove(node)
    assert ros.spin_until(lambda: len(dev.received) >= 32, 2.0)
    assert targets(bytes(dev.received[16:32])) == [(c, 0) for c in CHANNELS]


def test_bad_parameters_refused(ros, pty_factory):
    dev = pty_factory('ttyMaestro')
    with pytest.raises(ValueError, match='channels'):
        ServoDriver(context=ros.context, parameter_overrides=[
            Parameter('port', value=str(dev.path)), Parameter('channels', value=[0, 0, 1, 2])])
    with pytest.raises(ValueError, match='center_us'):
        ServoDriver(context=ros.context, parameter_overrides=[
            Parameter('port', value=str(dev.path)),
            Parameter('center_us', value=[3000.0, 1500.0, 1500.0, 1500.0])])
