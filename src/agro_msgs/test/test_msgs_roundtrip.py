"""Every agro_msgs message type goes through rclpy.

Published by one node, received by another (one process, a private context), every
field equal to what was sent.
"""
import math
import time

from agro_msgs import msg as agro
import numpy as np
import pytest
import rclpy
import rclpy.context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

MESSAGE_TYPES = [agro.WheelCommand, agro.SteeringCommand, agro.Mode,
                 agro.AttitudeControllerState, agro.Touchdown]

QOS = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                 reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.VOLATILE)

INTEGER_RANGES = {'uint8': 255, 'octet': 255, 'int8': 127, 'uint16': 65535, 'int16': 32767,
                  'uint32': 999_999_999, 'int32': 2**31 - 1, 'uint64': 2**63,
                  'int64': 2**62}


def fill(msg, seed):
    """Give every field (recursively) a distinct non-default value derived from seed."""
    for k, (name, typ) in enumerate(msg.get_fields_and_field_types().items()):
        value = getattr(msg, name)
        v = seed + k + 1
        if hasattr(value, 'get_fields_and_field_types'):
            fill(value, v * 10)
        elif typ == 'boolean':
            setattr(msg, name, v % 2 == 1)
        elif typ in ('double', 'float'):
            setattr(msg, name, v + 0.25)
        elif typ.startswith(('double[', 'float[')):
            n = len(value)
            setattr(msg, name, [v + 0.5 * i - 1.0 for i in range(n)])
        elif typ == 'string':
            setattr(msg, name, f'{name}-{v}-éß')  # non-ASCII survives too
        elif typ in INTEGER_RANGES:
            setattr(msg, name, v % INTEGER_RANGES[typ])
        elif typ.startswith('uint8['):                 # the MACs: every byte value
            setattr(msg, name, [(v + 37 * i) % 256 for i in range(len(value))])
        else:
            raise AssertionError(f'test does not know how to fill {typ} {name}')
    return msg


def differences(a, b, path=''):
    """Paths of fields that differ (NaN equals NaN)."""
    out = []
    for name in a.get_fields_and_field_types():
        x, y = getattr(a, name), getattr(b, name)
        where = f'{path}.{name}'
        if hasattr(x, 'get_fields_and_field_types'):
            out += differences(x, y, where)
        elif isinstance(x, (list, tuple, np.ndarray)):
            xs, ys = list(x), list(y)
            if len(xs) != len(ys) or any(
                    not (p == q or (isinstance(p, float) and math.isnan(p) and math.isnan(q)))
                    for p, q in zip(xs, ys)):
                out.append(where)
        elif x != y:
            out.append(where)
    return out


@pytest.fixture
def nodes():
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    talker = Node('agro_msgs_talker', context=ctx)
    listener = Node('agro_msgs_listener', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(talker)
    ex.add_node(listener)
    try:
        yield ex, talker, listener
    finally:
        talker.destroy_node()
        listener.destroy_node()
        ex.shutdown()
        rclpy.shutdown(context=ctx)


def _round_trip(nodes, msg_type, sent):
    ex, talker, listener = nodes
    topic = f'/test/{msg_type.__name__.lower()}'
    received = []
    listener.create_subscription(msg_type, topic, received.append, QOS)
    pub = talker.create_publisher(msg_type, topic, QOS)
    deadline = time.monotonic() + 10.0
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.02)
    for m in sent:
        pub.publish(m)
    while len(received) < len(sent) and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.02)
    return received


@pytest.mark.parametrize('msg_type', MESSAGE_TYPES, ids=lambda t: t.__name__)
def test_every_field_survives_publish_and_receive(nodes, msg_type):
    sent = [fill(msg_type(), seed) for seed in (0, 100, 200)]
    assert sent[0] != msg_type()  # really not the defaults
    received = _round_trip(nodes, msg_type, sent)
    assert len(received) == len(sent), f'received {len(received)} of {len(sent)}'
    for a, b in zip(sent, received):
        assert isinstance(b, msg_type)
        assert differences(a, b) == []
        assert a == b


def test_nan_contact_time_survives(nodes):
    """Touchdown.contact_time uses NaN for a wheel that never touched."""
    sent = fill(agro.Touchdown(), 7)
    sent.contact_time = [1.0, math.nan, 1.25, math.nan]
    (got,) = _round_trip(nodes, agro.Touchdown, [sent])
    assert differences(sent, got) == []
    assert math.isnan(got.contact_time[1]) and got.contact_time[2] == 1.25


def test_constants_match_the_documented_values():
    assert (agro.WheelCommand.MODE_TORQUE, agro.WheelCommand.MODE_VELOCITY) == (0, 1)
    assert (agro.Mode.GROUND, agro.Mode.FREEFALL, agro.Mode.LANDING, agro.Mode.FAULT) == (
        0, 1, 2, 3)
    for fixed in (agro.WheelCommand().setpoint, agro.SteeringCommand().angle,
                  agro.AttitudeControllerState().wheel_torque, agro.Touchdown().contact_time):
        assert len(fixed) == 4  # one per wheel
