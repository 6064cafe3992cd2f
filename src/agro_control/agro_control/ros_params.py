"""Declaring the robot and node parameters on a node (ROS glue for robot_model)."""
from typing import Any, Mapping, Optional

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.node import Node

from agro_control.robot_model import RobotParams, load_robot_params, node_defaults


def declare_robot_parameters(node: Node) -> RobotParams:
    """Declare every ``robot.*`` parameter on ``node`` and return them as RobotParams.

    Defaults come from the robot parameter file (agro_bringup/config/robot.yaml), so a node
    started without a parameter file still sees the one set of numbers; a parameter file
    or overrides given to the node take precedence.
    """
    defaults = load_robot_params().as_dict()
    values = {}
    for name, default in defaults.items():

        desc = ParameterDescriptor(description=f'robot {name} (unit in the name; robot.yaml)',
                                   read_only=True)
        param = node.declare_parameter(f'robot.{name}', default, desc)
        values[name] = param.value

    return RobotParams.from_mapping(values)


class ParamSpec:
    """How to declare one node parameter: its description and, for numbers, the allowed
    range [from_value, to_value] (units as in the parameter's name)."""

    def __init__(self, description: str, from_value: Optional[float] = None,
                 to_value: Optional[float] = None) -> None:
        self.description = description
        self.from_value = from_value
        self.to_value = to_value


def declare_node_parameters(node: Node, file_name: str, section: str,
                            specs: Mapping[str, ParamSpec]) -> dict[str, Any]:
    """Declare the parameters in ``specs`` on ``node`` with defaults from agro_bringup's
    ``config/file_name`` section ``section`` (so the numbers live in one file) and return
    their values (a parameter file or overrides given to the node take precedence).

    A spec with a range declares a double (an integer default in the file is taken as a
    float) with a FloatingPointRange descriptor; all are read-only (read once, at start-up).
    """
    defaults = node_defaults(file_name, section)
    values: dict[str, Any] = {}
    for name, spec in specs.items():
        if name not in defaults:
            raise KeyError(f'{file_name}: {section}.ros__parameters.{name} is missing')
        default = defaults[name]
        if isinstance(default, int) and not isinstance(default, bool) and \
                spec.from_value is not None:
            default = float(default)   # a ranged spec is a double: '75' in a yaml means 75.0
        desc = ParameterDescriptor(description=spec.description, read_only=True)
        if isinstance(default, float) and spec.from_value is not None:
            desc.floating_point_range = [FloatingPointRange(
                from_value=float(spec.from_value), to_value=float(spec.to_value), step=0.0)]
        values[name] = node.declare_parameter(name, default, desc).value
    return values
