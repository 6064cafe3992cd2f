"""ROS glue of the actuator drivers' command checks.

The arming gate (:class:`agro_common.gate_ros.GateSubscriber`), the refusal
counts of :mod:`agro_drivers.command_check`, the log lines and the ``commands``
status on ``/diagnostics``.
"""
from __future__ import annotations

import time
from typing import Any, Callable, Optional

from agro_common import diagnostic_names
from agro_common.gate_ros import GateSubscriber
from agro_common.interfaces import COMMAND_QOS, DIAGNOSTICS_TOPIC
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node

from agro_drivers import command_check as cc, ros_common


class CommandGate:
    """Decides, command by command, whether an actuator driver acts, and reports why not.

    Commands are obeyed only while a fresh ``/mode`` (judged on the driver's monotonic
    clock) from ``mode_manager`` says armed and not FAULT, no foreign node publishes
    ``/mode`` or ``command_topic`` (nor two nodes of the expected name), and the command
    carries the live ``/mode`` session (:mod:`agro_common.actuator_gate`); with ``key``
    (the robot key), ``/mode`` and the command must also be signed with it, fresh and not
    replayed (:mod:`agro_common.signing`). The first refusal of each kind is logged; every
    refusal is counted in the ``/ns/node: commands`` status (WARN after refusals that
    point at a fault in the graph, see :data:`agro_drivers.command_check.WARN_KINDS`).

    :param on_close: called with the reason whenever the gate closes (the driver goes to
        its safe output: zero torque, or servos held).
    :param check_period_s: how often the gate is re-judged without a command [s].
    :param key: the robot key, or None (nothing verified).
    """

    def __init__(self, node: Node, *, command_topic: str, mode_timeout_s: float,
                 hardware_id: str, diagnostics_period_s: float,
                 on_close: Callable[[str], None],
                 check_period_s: Optional[float] = None, key: Optional[bytes] = None) -> None:
        self._node = node
        self._topic = command_topic
        self._log = node.get_logger()
        self._hardware_id = hardware_id
        self._on_close = on_close
        self._foreign_texts: list[str] = []
        self.refusals = cc.Refusals()
        self.sub = GateSubscriber(node, now_s=time.monotonic, mode_timeout_s=mode_timeout_s,
                                  command_topics=[command_topic], on_foreign=self._foreign,
                                  key=key)
        self.sub.on_mode_refused = self.refuse
        self._state_kind: Optional[str] = None      # '' = obeying, else a refusal kind
        self._pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, COMMAND_QOS)
        node.create_timer(diagnostics_period_s, self.publish)
        node.create_timer(check_period_s or mode_timeout_s / 5.0, self.watch)

    # -- per command ---------------------------------------------------------------------
    def admit(self, session: int, msg: Any = None) -> bool:
        """Tell whether a command carrying ``session`` may be acted on now.

        ``msg``: the command (its signature is verified when keyed). A refusal is counted,
        and logged if it is the first of its kind.
        """
        self.sub.check_graph_if_changed()
        kind, detail = self.sub.check(session, self._topic, msg)
        if not kind:
            return True
        if kind in cc.SIGNATURE_KINDS or kind == cc.WRONG_SESSION:
            self.refuse(kind, detail)
        else:
            self.refuse(cc.gate_kind(kind), kind)
            self.watch()
        return False

    def refuse(self, kind: str, detail: str) -> None:
        """Count one refused command; log the first of each kind (and report it at once)."""
        if not self.refusals.refuse(kind, detail):
            return
        text = f'command refused ({detail}); further refusals of this kind are only counted'
        if kind in cc.WARN_KINDS:
            self._log.warning(text)
            self.publish()
        else:
            self._log.info(text)

    # -- periodic ------------------------------------------------------------------------
    def watch(self) -> None:
        """Re-judge the gate; log each change and close the driver's output on closing."""
        why = self.sub.why_disabled()
        kind = cc.gate_kind(why) if why else ''
        if kind == self._state_kind:
            return
        first = self._state_kind is None
        self._state_kind = kind
        if not kind:
            self._log.info('commands obeyed: /mode armed, session '
                           f'{self.sub.gate.session}')
            return
        if not first or kind != cc.NO_MODE:
            self._log.info(f'commands ignored: {why}')
        self._on_close(why)

    def _foreign(self, text: str) -> None:
        self._foreign_texts.append(text)
        self._log.warning(text)
        self.refusals.refuse(cc.FOREIGN, text)
        self.watch()
        self.publish()

    def publish(self) -> None:
        """Return the ``commands`` status: gate state, refusal counts.

        WARN while the gate is closed for a reason of
        :data:`~agro_drivers.command_check.WARN_KINDS` or after new such refusals.
        """
        why = self.sub.why_disabled()
        kind = cc.gate_kind(why) if why else ''
        new = self.refusals.new_warnings()
        if kind in cc.WARN_KINDS or new:
            level = ros_common.WARN
            message = why if kind in cc.WARN_KINDS else f'{new} commands refused: ' \
                f'{self.refusals.last}'
        else:
            level = ros_common.OK
            message = f'holding: {why}' if why else 'obeying'
        values: dict[str, Any] = {'gate': why or 'open', 'session': self.sub.gate.session,
                                  'last_refusal': self.refusals.last}
        values.update({f'refused {k}': v for k, v in sorted(self.refusals.counts.items())})
        if self._foreign_texts:
            values['foreign_publishers'] = '; '.join(self.sub.gate.reported)
        self._pub.publish(ros_common.diagnostic_array(self._node, [ros_common.status(
            self._node, self._hardware_id, level, message, values,
            task=diagnostic_names.COMMANDS_TASK)]))
