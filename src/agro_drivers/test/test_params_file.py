"""agro_bringup/config/drivers.yaml.

Every section loads into its node with the right types and names only parameters the
node declares; the UM7 and RC sections only override (the node's PARAMS table is the one
source of defaults).
"""
from __future__ import annotations

from pathlib import Path

import pytest
from rclpy.parameter import Parameter
import yaml

from agro_drivers.odrive import node as odrive_node
from agro_drivers.sbus import node as rc_node
from agro_drivers.maestro import node as servo_node
from agro_drivers.um7 import node as um7_node
from agro_drivers.odrive.node import OdriveDriver
from agro_drivers.sbus.node import RcBridge
from agro_drivers.maestro.node import ServoDriver
from agro_drivers.um7.node import Um7Driver
from agro_bringup.param_files import robot_overrides

ROBOT_FILE = robot_overrides()
"""robot.* from the robot parameter file, as a launch file passes it."""

DRIVERS_YAML = Path(__file__).resolve().parents[2] / 'agro_bringup' / 'config' / 'drivers.yaml'
ROBOT_NODES = {'odrive_front', 'odrive_rear', 'servo_driver'}
NODES = {'um7_driver': Um7Driver, 'odrive_front': OdriveDriver, 'odrive_rear': OdriveDriver,
         'servo_driver': ServoDriver, 'rc_bridge': RcBridge}
TABLES = {'um7_driver': um7_node.PARAMS, 'rc_bridge': rc_node.PARAMS,
          'odrive_front': odrive_node.PARAMS, 'odrive_rear': odrive_node.PARAMS,
          'servo_driver': servo_node.PARAMS}
WIRING = {'port', 'wheels', 'directions', 'channels', 'center_us', 'us_per_rad', 'min_us',
          'max_us'}
"""Stated in the file even when equal to the default: where the device is plugged, which
wheel is which, and this robot's servo calibration."""


def _params(doc: dict, node: str) -> dict:
    # sections are /**/<node> (the node under any namespace; see agro_bringup.param_files)
    return doc[f'/**/{node}']['ros__parameters']


@pytest.mark.parametrize('section', sorted(NODES))
def test_section_matches_node(ros, pty_factory, section):
    doc = yaml.safe_load(DRIVERS_YAML.read_text())
    params = dict(_params(doc, section))
    params['port'] = str(pty_factory('tty').path)   # a real tty; no device behind it needed
    kwargs = {'node_name': section} if NODES[section] is OdriveDriver else {}
    node = ros.add(NODES[section](context=ros.context, parameter_overrides=[
        *(ROBOT_FILE if section in ROBOT_NODES else []),
        *(Parameter(k, value=v) for k, v in params.items())], **kwargs))
    assert node.get_name() == section
    declared = set(node._parameters)
    assert set(params) <= declared
    for name, value in params.items():
        assert node.get_parameter(name).value == value


@pytest.mark.parametrize('section', sorted(TABLES))
def test_section_only_overrides(section):
    params = _params(yaml.safe_load(DRIVERS_YAML.read_text()), section)
    table = TABLES[section]
    assert set(params) <= set(table)
    restated = sorted(k for k, v in params.items() if k not in WIRING
                      and table[k].check(k, v) == table[k].default)
    assert restated == [], f'{section} restates defaults: {restated}'


def test_odrive_boards_cover_all_wheels_once():
    doc = yaml.safe_load(DRIVERS_YAML.read_text())
    wheels = (_params(doc, 'odrive_front')['wheels']
              + _params(doc, 'odrive_rear')['wheels'])
    assert sorted(wheels) == sorted(['front_right', 'front_left', 'rear_left', 'rear_right'])
    assert _params(doc, 'odrive_front')['wheels'] == ['front_right', 'front_left']
    assert _params(doc, 'odrive_rear')['wheels'] == ['rear_left', 'rear_right']


@pytest.mark.parametrize('section', sorted(TABLES))
def test_readme_table_is_the_params_table(section):
    from agro_common.param_spec import markdown_table
    readme = (Path(__file__).resolve().parents[1] / 'README.md').read_text()
    assert markdown_table(TABLES[section]) in readme
