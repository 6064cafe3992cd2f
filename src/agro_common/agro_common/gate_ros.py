"""ROS glue of :mod:`agro_common.actuator_gate`.

What every actuator node (the ODrive and servo drivers, the simulator) attaches to
learn whether it may act.
"""
from __future__ import annotations

from typing import Callable, Sequence

from agro_msgs.msg import Mode
from rclpy.node import Node

from agro_common import interfaces as ifc
from agro_common.actuator_gate import (DEFAULT_MODE_SOURCE, DEFAULT_OWNER, ActuatorGate,
                                       GateConfig)
from agro_common.diagnostic_names import qualified_node_name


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
    """

    def __init__(self, node: Node, *, now_s: Callable[[], float], mode_timeout_s: float,
                 command_topics: Sequence[str], on_foreign: Callable[[str], None],
                 owner: str = DEFAULT_OWNER, mode_source: str = DEFAULT_MODE_SOURCE,
                 graph_check_period_s: float = 0.5) -> None:
        self.gate = ActuatorGate(GateConfig(mode_timeout_s=mode_timeout_s))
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
        self.gate.on_mode(self._now_s(), msg.state, msg.armed, msg.session)

    def check_graph(self) -> None:
        """Read the publishers of the gated topics.

        Close the gate while a foreign one exists and report each new one.
        """
        foreign = []
        for topic, expected in self._expected.items():
            infos = self._node.get_publishers_info_by_topic(topic)
            self._counts[topic] = len(infos)
            for info in infos:
                name = qualified_node_name(info.node_namespace, info.node_name)
                if name != expected:
                    foreign.append(f'{name} on {topic}')
        for text in self.gate.set_foreign_publishers(foreign):
            self._on_foreign(f'ignoring commands while {text} publishes (expected only '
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

    def accept(self, session: int) -> bool:
        """Whether a command carrying ``session`` is obeyed now."""
        return self.gate.accept(self._now_s(), session)

    def why_disabled(self) -> str:
        """'' when enabled, else why not."""
        return self.gate.why_disabled(self._now_s())
