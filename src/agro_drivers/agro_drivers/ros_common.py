"""ROS glue shared by the driver nodes: typed parameter declaration and diagnostics."""
from __future__ import annotations

import queue
from typing import Any, Callable, Iterable, Mapping, Optional, Sequence

from agro_common import diagnostic_names
from agro_common.interfaces import COMMAND_QOS, DIAGNOSTICS_TOPIC
from agro_drivers.serial_link import StoppableThread
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR
LEVEL_CHECK_S = 0.02
"""How often :class:`LinkDiagnostics` looks for a change of level between its periods [s]."""
STALE = DiagnosticStatus.STALE


def status(node: Node, hardware_id: str, level: bytes, message: str,
           values: Mapping[str, Any], task: str = diagnostic_names.LINK_TASK
           ) -> DiagnosticStatus:
    """Return one DiagnosticStatus named ``/ns/node: task``.

    The naming of :mod:`agro_common.diagnostic_names`, the one the mode manager matches
    driver faults on.
    """
    name = diagnostic_names.status_name(node.get_fully_qualified_name(), task)
    return DiagnosticStatus(level=level, name=name, message=message,
                            hardware_id=hardware_id,
                            values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()])


def diagnostic_array(node: Node, statuses: Sequence[DiagnosticStatus]) -> DiagnosticArray:
    """Return a DiagnosticArray stamped now."""
    msg = DiagnosticArray()
    msg.header.stamp = node.get_clock().now().to_msg()
    msg.status = list(statuses)
    return msg


class WorkerHandoff:
    """Hands items from a driver's worker thread to the executor thread.

    A bounded queue and a guard condition. ``handler(item)`` runs in the executor, so
    publishing stays there; the worker never blocks, and items that find the queue
    full are counted in :attr:`dropped` (reported in the driver's diagnostics).

    :param node: the node whose executor drains the queue.
    :param handler: called once per item, in order, in the executor thread.
    :param maxsize: queue bound (items, not bytes).
    """

    def __init__(self, node: Node, handler: Callable[[Any], None], maxsize: int) -> None:
        self._queue: 'queue.Queue[Any]' = queue.Queue(maxsize)
        self._handler = handler
        self._wake = node.create_guard_condition(self._drain)
        self.dropped = 0

    def put(self, item: Any) -> None:
        """From the worker: one item."""
        self.put_many((item,))

    def put_many(self, items: Iterable[Any]) -> None:
        """From the worker: several items, one wake-up."""
        any_item = False
        for item in items:
            any_item = True
            try:
                self._queue.put_nowait(item)
            except queue.Full:
                self.dropped += 1
        if any_item:
            self._wake.trigger()

    def _drain(self) -> None:
        while True:
            try:
                item = self._queue.get_nowait()
            except queue.Empty:
                return
            self._handler(item)


class LinkDiagnostics:
    """A driver's ``/diagnostics``.

    One status ``/ns/node: link``, hardware_id ``<kind>@<port>``
    (:mod:`agro_common.diagnostic_names`), with the port's own keys. ``report()``
    gives the level, message and the driver's values; while the port is closed the
    level is ERROR whatever it says.

    Published every ``period_s``, and at once (looked at every :data:`LEVEL_CHECK_S`) when
    the level changes: a board that stops answering or a port that closes reaches the mode
    manager (which FAULTs on ERROR) within tens of milliseconds, not after up to a whole
    period.

    :param period_s: publishing period [s] (wall clock of the node).
    """

    def __init__(self, node: Node, link: Any, kind: str,
                 report: Callable[[], tuple[bytes, str, Mapping[str, Any]]],
                 period_s: float) -> None:
        self._node, self._link, self._kind, self._report = node, link, kind, report
        self._pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, COMMAND_QOS)
        self._level: Optional[bytes] = None        # the level last published
        node.create_timer(period_s, self.publish)
        if period_s > LEVEL_CHECK_S:
            node.create_timer(LEVEL_CHECK_S, self._on_level_check)

    def _current(self) -> tuple[bytes, str, Mapping[str, Any]]:
        level, message, extra = self._report()
        if not self._link.is_open:
            level, message = ERROR, f'port {self._link.port} not open'
        return level, message, extra

    def _on_level_check(self) -> None:
        current = self._current()
        if current[0] != self._level:
            self._publish(*current)

    def publish(self) -> None:
        """Publish one status now."""
        self._publish(*self._current())

    def _publish(self, level: bytes, message: str, extra: Mapping[str, Any]) -> None:
        link = self._link
        values = {'port': link.port, 'port_open': link.is_open, 'port_losses': link.losses}
        values.update(extra)
        self._level = level
        self._pub.publish(diagnostic_array(self._node, [
            status(self._node, diagnostic_names.hardware_id(self._kind, link.port), level, message,
                   values)]))


class SerialDriverNode:
    """Mixin (before ``Node``) for a driver with a serial port ``self.link``.

    When it reads in the background, its worker is ``self._thread``. :meth:`destroy_node`
    runs :meth:`_before_stop`, stops the worker, runs :meth:`_release` (the device's last
    words while the port is still open), closes the port, then destroys the node.
    """

    def _start_link_diagnostics(self, kind: str, period_s: float) -> None:
        """Publish ``self._diagnostics()`` for ``self.link`` every ``period_s``.

        The publisher (a :class:`LinkDiagnostics`) is ``self.diagnostics``.
        """
        node: Any = self
        self.diagnostics = LinkDiagnostics(node, node.link, kind, node._diagnostics, period_s)

    def _start_worker(self, name: str, step: Callable[[], None]) -> None:
        """Run ``step`` over and over on a worker thread ``self._thread`` until destroy."""
        node: Any = self
        self._thread = StoppableThread(name, step, node.get_logger())
        self._thread.start()

    def _before_stop(self) -> None:
        """Do what must happen before the worker stops (default: nothing)."""

    def _release(self) -> None:
        """Do what must happen after the worker stopped, before the port closes."""

    def destroy_node(self) -> None:
        """Stop the worker, release the device, close the port, then the node goes."""
        self._before_stop()
        thread = getattr(self, '_thread', None)
        if thread is not None:
            thread.stop()
        self._release()
        self.link.close()  # type: ignore[attr-defined]
        super().destroy_node()  # type: ignore[misc]


def log_events(logger: Any, events: Iterable[Any]) -> None:
    """Print a driver core's :class:`agro_drivers.log_events.Event` lines.

    Each level from its own call site: rclpy refuses one site with two severities.
    """
    for ev in events:
        if ev.level == 'error':
            logger.error(ev.text)
        elif ev.level == 'warning':
            logger.warning(ev.text)
        else:
            logger.info(ev.text)
