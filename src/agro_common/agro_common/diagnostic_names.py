"""How AGRO's drivers name their ``/diagnostics`` statuses (no ROS imports).

And how the mode manager finds its own drivers among them.

The one definition both sides use: a driver names each status
``<fully qualified node name>: <task>`` (the diagnostic_updater habit of
``<node>: <task>``, with the namespace kept so that two robots under namespaces on one
domain do not fault each other), and ``hardware_id`` ``<kind>@<port>``. The mode manager
resolves its ``driver_nodes`` parameter (node names relative to its own namespace) with
:func:`qualified_node_name` and treats an ERROR status whose node part is one of them as a
driver fault.
"""
from __future__ import annotations

from typing import Iterable, Optional

SEPARATOR = ': '

DRIVER_NODES: tuple[str, ...] = ('um7_driver', 'odrive_front', 'odrive_rear', 'servo_driver',
                                 'rc_bridge')
"""The driver node names of the robot graph (relative to the robot's namespace)."""

LINK_TASK = 'link'
"""The task name of a driver's periodic serial-link status."""

COMMANDS_TASK = 'commands'
"""The task name of an actuator driver's status about refused commands."""


def qualified_node_name(namespace: str, name: str) -> str:
    """``/ns/name`` from a namespace (``/`` or ``/ns``, a trailing slash allowed) and a node name.

    A ``name`` that already starts with ``/`` is returned unchanged.
    """
    if name.startswith('/'):
        return name
    ns = namespace.rstrip('/')
    if ns and not ns.startswith('/'):
        ns = '/' + ns
    return f'{ns}/{name}'


def status_name(node_fq_name: str, task: str) -> str:
    """Return the status name a driver publishes: ``/ns/node: task``."""
    if not node_fq_name.startswith('/'):
        raise ValueError(f'node name {node_fq_name!r} is not fully qualified')
    if not task:
        raise ValueError('a diagnostics task name may not be empty')
    return f'{node_fq_name}{SEPARATOR}{task}'


def hardware_id(kind: str, port: str) -> str:
    """Return the ``hardware_id`` of a driver's status: ``kind@port`` (``odrive@/dev/ttyACM1``)."""
    return f'{kind}@{port}'


def node_of_status(name: str) -> Optional[str]:
    """Return the fully qualified node name a status ``name`` was published under.

    None for a name not of the form ``/ns/node: task``.
    """
    node, sep, task = name.partition(SEPARATOR)
    if not sep or not task or not node.startswith('/') or node.endswith('/'):
        return None
    return node


class DriverStatusFilter:
    """Which ``/diagnostics`` statuses come from this robot's drivers.

    :param namespace: the consumer's namespace (the drivers run in the same one).
    :param driver_nodes: driver node names relative to it (default :data:`DRIVER_NODES`).
    """

    def __init__(self, namespace: str, driver_nodes: Iterable[str] = DRIVER_NODES) -> None:
        self.nodes = frozenset(qualified_node_name(namespace, n) for n in driver_nodes if n)

    def is_driver(self, status_name_: str) -> bool:
        """Whether a status of that name was published by one of the drivers."""
        return node_of_status(status_name_) in self.nodes
