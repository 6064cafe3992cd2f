"""Declaring the robot parameters on a node (ROS glue for robot_model)."""
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node

from agro_control.robot_model import RobotParams, load_robot_params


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
