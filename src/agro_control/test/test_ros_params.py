"""declare_params and declare_robot_params.

An integer literal for a float parameter is taken as a double; robot.* come only from the
robot parameter file.
"""
from rclpy.node import Node
from rclpy.parameter import Parameter

from agro_common.param_spec import Param
from agro_common.ros_params import declare_params

SPECS = {'kp_roll_nm_rad': Param(75.0, 'roll gain', 'N m/rad', 0.0, 1e4),
         'gains': Param([1.0, 2.0], 'two gains', '', 0.0, 10.0, length=2)}


def test_an_integer_override_declares_a_double_a_user_can_override_again(ros):
    # a retune written as "kp_roll_nm_rad: 75" (no ".0") in a parameter file or with -p
    node = ros.add(Node('a', context=ros.context, parameter_overrides=[
        Parameter('kp_roll_nm_rad', value=80), Parameter('gains', value=[3, 4])]))
    values = declare_params(node, SPECS)
    assert values['kp_roll_nm_rad'] == 80.0 and isinstance(values['kp_roll_nm_rad'], float)
    assert node.get_parameter('kp_roll_nm_rad').type_ == Parameter.Type.DOUBLE
    assert node.get_parameter('gains').type_ == Parameter.Type.DOUBLE_ARRAY
    assert values['gains'] == [3.0, 4.0]


# -- robot.* ------------------------------------------------------------------------------
import dataclasses  # noqa: E402
import math  # noqa: E402

import pytest  # noqa: E402

from agro_common.param_spec import ParamError  # noqa: E402
from agro_common.robot_model import ROBOT_PARAMS, RobotParams  # noqa: E402
from agro_common.ros_params import declare_robot_params  # noqa: E402


def _robot_file_overrides():
    # what the bringup layer passes: the robot file's values (tests may read files)
    from agro_bringup.param_files import robot_overrides
    return robot_overrides()


def test_the_robot_table_is_the_dataclass_and_holds_no_number():
    assert list(ROBOT_PARAMS) == [f.name for f in dataclasses.fields(RobotParams)]
    assert all(s.default is None for s in ROBOT_PARAMS.values())   # robot.yaml has them


def test_robot_params_come_from_the_file_given_to_the_node(ros):
    node = ros.add(Node('robot_ok', context=ros.context,
                        parameter_overrides=_robot_file_overrides()))
    robot = declare_robot_params(node)
    assert robot.motor_torque_limit_nm == node.get_parameter(
        'robot.motor_torque_limit_nm').value
    desc = node.describe_parameter('robot.motor_torque_limit_nm')
    assert desc.read_only and 'N m' in desc.description and desc.floating_point_range


@pytest.mark.parametrize('name,value,words', [
    ('robot.motor_torque_limit_nm', 1e300, 'must be in [0.01, 100] N m'),
    ('robot.imu_position_m', [math.nan, 0.0, 0.0], 'imu_position_m[0]'),
    ('robot.imu_position_m', [0.0, 0.0], 'needs 3'),
    ('robot.wheel_radius_m', 0.0, 'wheel_radius_m'),
])
def test_absurd_robot_values_are_refused_in_one_line(ros, name, value, words):
    overrides = [p for p in _robot_file_overrides() if p.name != name]
    node = ros.add(Node('robot_bad', context=ros.context, parameter_overrides=overrides + [
        Parameter(name, value=value)]))
    with pytest.raises(ParamError) as err:
        declare_robot_params(node)
    text = str(err.value)
    assert text.startswith('robot_bad: ') and words in text and '\n' not in text, text


def test_without_the_robot_file_a_node_says_what_is_missing(ros):
    node = ros.add(Node('robot_none', context=ros.context))
    with pytest.raises(ParamError, match=r'robot\.total_mass_kg is not set'):
        declare_robot_params(node)
