"""ROS glue shared by the driver nodes: typed parameter declaration and diagnostics."""
from __future__ import annotations

from typing import Any, Mapping, Optional, Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR
STALE = DiagnosticStatus.STALE

LEVEL_NAMES = {OK: 'OK', WARN: 'WARN', ERROR: 'ERROR', STALE: 'STALE'}

_TYPES = {
    bool: Parameter.Type.BOOL, int: Parameter.Type.INTEGER, float: Parameter.Type.DOUBLE,
    str: Parameter.Type.STRING,
}
_ARRAY_TYPES = {
    int: Parameter.Type.INTEGER_ARRAY, float: Parameter.Type.DOUBLE_ARRAY,
    str: Parameter.Type.STRING_ARRAY,
}


def declare(node: Node, name: str, default: Any, description: str, *,
            float_range: Optional[tuple[float, float]] = None,
            int_range: Optional[tuple[int, int]] = None,
            array_of: Optional[type] = None) -> Any:
    """Declare a typed parameter with a descriptor and return its value.

    The type comes from ``default`` (``array_of`` gives the element type of an array, so
    an override of the wrong type is refused by rclpy instead of silently accepted).
    """
    desc = ParameterDescriptor(description=description)
    if float_range is not None:
        desc.floating_point_range = [FloatingPointRange(from_value=float(float_range[0]),
                                                        to_value=float(float_range[1]))]
    if int_range is not None:
        desc.integer_range = [IntegerRange(from_value=int(int_range[0]),
                                           to_value=int(int_range[1]), step=1)]
    if array_of is not None:
        ptype = _ARRAY_TYPES[array_of]
        value = [array_of(v) for v in default]
    else:
        ptype = _TYPES[type(default)]
        value = default
    param = node.declare_parameter(name, Parameter(name, ptype, value).value, desc)
    got = param.value
    if array_of is not None:
        return [array_of(v) for v in got]
    return got


def status(node: Node, hardware_id: str, level: bytes, message: str,
           values: Mapping[str, Any], name_suffix: str = '') -> DiagnosticStatus:
    """One DiagnosticStatus named after the node (``<node>: <suffix>``)."""
    name = node.get_name() + (f': {name_suffix}' if name_suffix else '')
    return DiagnosticStatus(level=level, name=name, message=message,
                            hardware_id=hardware_id,
                            values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()])


def diagnostic_array(node: Node, statuses: Sequence[DiagnosticStatus]) -> DiagnosticArray:
    """A DiagnosticArray stamped now."""
    msg = DiagnosticArray()
    msg.header.stamp = node.get_clock().now().to_msg()
    msg.status = list(statuses)
    return msg


def check_length(name: str, values: Sequence[Any], n: int) -> None:
    """ValueError unless ``values`` has exactly ``n`` elements."""
    if len(values) != n:
        raise ValueError(f'parameter {name} needs {n} values, got {len(values)}')
