"""ROS glue of :mod:`agro_common.actuator_gate`.

What every actuator node (the ODrive and servo drivers, the simulator) attaches to
learn whether it may act.
"""
from __future__ import annotations

import collections
from typing import Any, Callable, Optional, Sequence

import numpy as np
from agro_msgs.msg import Mode
from rclpy.node import Node

from agro_common import interfaces as ifc, signing
from agro_common.actuator_gate import (DEFAULT_MODE_SOURCE, DEFAULT_OWNER, ActuatorGate,
                                        GateConfig, Seal)
from agro_common.diagnostic_names import qualified_node_name


def mac_field(mac: bytes) -> np.ndarray:
    """Return a MAC as the value of a ``uint8[32]`` message field."""
    return np.frombuffer(mac, dtype=np.uint8)


def _stamp(msg: Any) -> tuple[int, int]:
    return msg.header.stamp.sec, msg.header.stamp.nanosec


def mode_seal(msg: Mode) -> Seal:
    """Return the :class:`Seal` of a ``/mode`` message."""
    return Seal(msg.counter, msg.mac.tobytes(), signing.mode_bytes(
        msg.session, msg.counter, _stamp(msg), msg.state, msg.armed, msg.reason))


def wheel_seal(msg: Any) -> Seal:
    """Return the :class:`Seal` of an agro_msgs/WheelCommand."""
    return Seal(msg.counter, msg.mac.tobytes(), signing.wheel_bytes(
        msg.session, msg.counter, _stamp(msg), msg.mode, msg.setpoint.tolist()))


def steering_seal(msg: Any) -> Seal:
    """Return the :class:`Seal` of an agro_msgs/SteeringCommand."""
    return Seal(msg.counter, msg.mac.tobytes(), signing.steering_bytes(
        msg.session, msg.counter, _stamp(msg), msg.angle.tolist()))


def sign_mode(signer: signing.Signer, msg: Mode) -> None:
    """Fill ``counter`` and ``mac`` of a ``/mode`` (every other field set)."""
    msg.counter = c = signer.counter(signing.MODE)
    msg.mac = mac_field(signer.mac(signing.mode_bytes(msg.session, c, _stamp(msg), msg.state,
                                                      msg.armed, msg.reason)))


def sign_wheels(signer: signing.Signer, msg: Any) -> None:
    """Fill ``counter`` and ``mac`` of a WheelCommand (every other field set)."""
    msg.counter = c = signer.counter(signing.WHEELS)
    msg.mac = mac_field(signer.mac(signing.wheel_bytes(msg.session, c, _stamp(msg), msg.mode,
                                                       msg.setpoint.tolist())))


def sign_steering(signer: signing.Signer, msg: Any) -> None:
    """Fill ``counter`` and ``mac`` of a SteeringCommand (every other field set)."""
    msg.counter = c = signer.counter(signing.STEERING)
    msg.mac = mac_field(signer.mac(signing.steering_bytes(msg.session, c, _stamp(msg),
                                                          msg.angle.tolist())))


SEALS: dict[str, tuple[bytes, Callable[[Any], Seal]]] = {
    ifc.WHEEL_COMMAND_TOPIC: (signing.WHEELS, wheel_seal),
    ifc.STEERING_COMMAND_TOPIC: (signing.STEERING, steering_seal),
}
"""Per command topic: its stream tag and how its seal is read from a message."""


class GateSubscriber:
    """Subscribes ``/mode`` for an :class:`ActuatorGate` and checks for foreign publishers.

    It checks the ROS graph for foreign publishers of ``/mode`` and of
    ``command_topics``.

    :param node: the actuator node.
    :param now_s: the clock the gate judges freshness on (monotonic wall time on the robot,
        sim time in the simulator) [s].
    :param command_topics: the topics whose only publisher must be ``owner``.
    :param on_foreign: called once per newly seen foreign publisher with a message naming
        it (the node puts it on ``/diagnostics``).
    :param graph_check_period_s: how often the graph is read [s] (node clock).
    :param key: the robot key (:func:`agro_common.signing.load_key`); None: nothing is
        verified (the simulator without a key).
    """

    def __init__(self, node: Node, *, now_s: Callable[[], float], mode_timeout_s: float,
                 command_topics: Sequence[str], on_foreign: Callable[[str], None],
                 owner: str = DEFAULT_OWNER, mode_source: str = DEFAULT_MODE_SOURCE,
                 graph_check_period_s: float = 0.5, key: Optional[bytes] = None) -> None:
        self.gate = ActuatorGate(GateConfig(mode_timeout_s=mode_timeout_s),
                                 signing.Verifier(key) if key is not None else None)
        self.on_mode_refused: Optional[Callable[[str, str], None]] = None
        """Called with (kind, detail) for each ``/mode`` not taken (signature)."""
        self._node, self._now_s, self._on_foreign = node, now_s, on_foreign
        ns = node.get_namespace()
        self._expected = {node.resolve_topic_name(ifc.MODE_TOPIC):
                          qualified_node_name(ns, mode_source)}
        for topic in command_topics:
            self._expected[node.resolve_topic_name(topic)] = qualified_node_name(ns, owner)
        self._counts: dict[str, int] = {}          # publishers per topic at the last check
        node.create_subscription(Mode, ifc.MODE_TOPIC, self._on_mode, ifc.LATCHED_QOS)
        self.graph_timer = node.create_timer(graph_check_period_s, self.check_graph)

    def _on_mode(self, msg: Mode) -> None:
        seal = mode_seal(msg) if self.gate.keyed else None
        if self.gate.on_mode(self._now_s(), msg.state, msg.armed, msg.session, seal) and \
                self.on_mode_refused is not None:
            self.on_mode_refused(*self.gate.last_refusal)

    def check_graph(self) -> None:
        """Read the publishers of the gated topics.

        Close the gate while a foreign one exists and report each new one. Two
        publishers carrying the expected node's name are foreign too (a process that
        named itself after it: a name proves nothing).
        """
        foreign = []
        for topic, expected in self._expected.items():
            infos = self._node.get_publishers_info_by_topic(topic)
            self._counts[topic] = len(infos)
            names = collections.Counter(qualified_node_name(i.node_namespace, i.node_name)
                                        for i in infos)
            for name, n in sorted(names.items()):
                if name != expected:
                    foreign.append(f'{name} on {topic}')
                elif n > 1:
                    foreign.append(f'{n} publishers named {name} on {topic}')
        for text in self.gate.set_foreign_publishers(foreign):
            self._on_foreign(f'ignoring commands: {text} (expected only '
                             f'{self._expected.get(text.split(" on ")[-1], "?")})')

    def check_graph_if_changed(self) -> None:
        """Run :meth:`check_graph` now if the number of publishers of a gated topic changed.

        Changed since the last check (a cheap count; called before each command is judged,
        so a new stray publisher closes the gate before its first command, not at the next
        period).
        """
        node = self._node
        if any(node.count_publishers(topic) != self._counts.get(topic)
               for topic in self._expected):
            self.check_graph()

    def enabled(self) -> bool:
        """Whether the actuator may act now."""
        return self.gate.enabled(self._now_s())

    def accept(self, session: int, topic: str = ifc.WHEEL_COMMAND_TOPIC,
               msg: Any = None) -> bool:
        """Whether a command carrying ``session`` is obeyed now.

        ``msg``: the command of ``topic``; its signature is verified when keyed.
        """
        return self.check(session, topic, msg)[0] == ''

    def check(self, session: int, topic: str = ifc.WHEEL_COMMAND_TOPIC,
              msg: Any = None) -> tuple[str, str]:
        """Return ``('', '')`` or why a command is refused (:meth:`ActuatorGate.check`)."""
        stream, seal_of = SEALS[topic]
        seal = seal_of(msg) if self.gate.keyed and msg is not None else None
        return self.gate.check(self._now_s(), session, stream, seal)

    def why_disabled(self) -> str:
        """'' when enabled, else why not."""
        return self.gate.why_disabled(self._now_s())
