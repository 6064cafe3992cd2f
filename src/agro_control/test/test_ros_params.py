"""declare_node_parameters: ranged numbers are doubles whatever the yaml literal looks like."""
from rclpy.node import Node
from rclpy.parameter import Parameter

from agro_control import ros_params
from agro_control.ros_params import ParamSpec, declare_node_parameters

SPECS = {'kp_roll_nm_rad': ParamSpec('roll gain [N m/rad]', 0.0, 1e4),
         'label': ParamSpec('a string')}


def test_an_integer_in_the_file_declares_a_double_a_user_can_override(ros, monkeypatch):
    # a retune written as "kp_roll_nm_rad: 75" (no ".0") in the config file
    monkeypatch.setattr(ros_params, 'node_defaults',
                        lambda file_name, section: {'kp_roll_nm_rad': 75, 'label': 'x'})
    node = ros.add(Node('a', context=ros.context))
    values = declare_node_parameters(node, 'control.yaml', 'attitude_controller', SPECS)
    assert values['kp_roll_nm_rad'] == 75.0 and isinstance(values['kp_roll_nm_rad'], float)
    assert node.get_parameter('kp_roll_nm_rad').type_ == Parameter.Type.DOUBLE
    # ... so a launch-file or command-line override with a double is accepted
    node = ros.add(Node('b', context=ros.context, parameter_overrides=[
        Parameter('kp_roll_nm_rad', value=80.5)]))
    assert declare_node_parameters(node, 'control.yaml', 'attitude_controller',
                                   SPECS)['kp_roll_nm_rad'] == 80.5
