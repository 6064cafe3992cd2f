"""Reading ROS 2 parameter files the way rcl applies them.

This is the bringup layer's job: core code receives values and never opens files.

rcl's rule, which the launch files and the tests rely on: all ``--params-file`` files of a
node (and the ``-p`` rules, which go into the section ``/**``) are merged into one list of
sections keyed by section name, in the order in which each name *first appears*; a later
file's value for the same section and parameter replaces the earlier one. The node then
applies every section whose name matches its fully qualified name, in that list order, so
a later section wins. Sources: rcl ``rcl/src/rcl/arguments.c`` (``--params-file`` and
``-p`` parsed into one ``rcl_params_t``; ``-p`` without a node name uses ``/**``),
``rcl_yaml_param_parser`` (``find_node``: a section name seen again reuses its entry), and
rclpy ``src/rclpy/utils.cpp`` ``_populate_node_parameters_from_rcl_params`` (a name
without a leading ``/`` gets one; ``/*`` matches one name token, ``/**`` any number).

This is why the project's files never use a ``/**`` section: ``robot.yaml`` uses ``/**/*``
(every node too, but a section of its own) and the node files ``/**/<node>`` (that node
under any namespace), so the ``/**`` section of launch arguments and ``-p`` always comes
last and wins.
"""
from __future__ import annotations

import os
import re
from typing import Any, Mapping, Optional, Sequence

from agro_common.param_spec import ParamError
from agro_common.robot_model import ROBOT_PREFIX, RobotParams

from .graph_table import ALL_NODES


def config_dir() -> str:
    """share/agro_bringup/config of the installed package (the source copy as fallback)."""
    try:
        from ament_index_python.packages import get_package_share_directory
        path = os.path.join(get_package_share_directory('agro_bringup'), 'config')
        if os.path.isdir(path):
            return path
    except Exception:  # noqa: BLE001 - not installed: use the checkout
        pass
    return os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'config')


def config_path(name: str) -> str:
    """Absolute path of one of agro_bringup's config files (``'robot.yaml'``)."""
    return os.path.join(config_dir(), name)


def _flatten(params: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in params.items():
        if isinstance(value, dict):
            out.update(_flatten(value, f'{prefix}{key}.'))
        else:
            out[f'{prefix}{key}'] = value
    return out


def read_sections(path: str) -> list[tuple[str, dict[str, Any]]]:
    """Return the sections of a parameter file in file order.

    Each is (name with a leading '/', flat ``{'a.b': value}``). A file that is not a parameter
    file raises ParamError (one line).
    """
    import yaml

    try:
        with open(path, encoding='utf-8') as f:
            doc = yaml.safe_load(f) or {}
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise ParamError(f'{path}: cannot read it as a parameter file: '
                         f'{str(exc).splitlines()[0]}') from None
    if not isinstance(doc, dict):
        raise ParamError(f'{path}: not a ROS 2 parameter file')
    out = []
    for key, section in doc.items():
        params = section.get('ros__parameters') if isinstance(section, dict) else None
        if not isinstance(params, dict):
            raise ParamError(f'{path}: section {key} has no ros__parameters mapping')
        name = str(key)
        out.append((name if name.startswith('/') else '/' + name, _flatten(params)))
    return out


def section_matches(section: str, node_fqn: str) -> bool:
    """Whether a section name applies to a node (rclpy's rule, see the module docstring)."""
    section = section if section.startswith('/') else '/' + section
    return re.fullmatch(section.replace('/*', r'(/\w+)'), node_fqn) is not None


def effective_parameters(files: Sequence[str], node_fqn: str,
                         rules: Optional[Mapping[str, Any]] = None) -> dict[str, Any]:
    """Return the parameter values a node ``node_fqn`` gets, by rcl's rule.

    From ``--params-file`` ``files`` in order, then ``-p`` ``rules`` (``{name:
    value}``).
    """
    merged: dict[str, dict[str, Any]] = {}   # insertion order = first appearance
    for path in files:
        for name, values in read_sections(path):
            merged.setdefault(name, {}).update(values)
    if rules:
        merged.setdefault('/**', {}).update(rules)
    out: dict[str, Any] = {}
    for name, values in merged.items():
        if section_matches(name, node_fqn):
            out.update(values)
    return out


def robot_values(path: Optional[str] = None) -> dict[str, Any]:
    """Return the ``robot.*`` values of the robot file, without the prefix.

    The default file is the installed robot.yaml.
    """
    flat = effective_parameters([path or config_path('robot.yaml')], '/any_node')
    return {k[len(ROBOT_PREFIX):]: v for k, v in flat.items() if k.startswith(ROBOT_PREFIX)}


def robot_params(path: Optional[str] = None) -> RobotParams:
    """Return the robot file as checked RobotParams (ParamError, one line, for a bad value)."""
    return RobotParams.from_mapping(robot_values(path))


def robot_overrides(path: Optional[str] = None) -> list:
    """Return the robot file as rclpy ``parameter_overrides`` (``robot.<name>``).

    For building a node in-process the way a launch file would pass it the file.
    """
    from rclpy.parameter import Parameter

    return [Parameter(ROBOT_PREFIX + k, value=[float(x) for x in v] if isinstance(v, list)
                      else float(v)) for k, v in robot_values(path).items()]


def node_values(name: str, directory: Optional[str] = None) -> dict[str, Any]:
    """Return what node ``name`` of the graph table declares without ``-p``.

    Its ``PARAMS`` table's defaults, overridden by its parameter files (robot.* left out:
    see :func:`robot_params`). For tests, benches and tools that run a node's core directly.
    """
    import importlib

    from agro_common.param_spec import defaults

    spec = ALL_NODES[name]
    table = importlib.import_module(spec.factory.partition(':')[0]).PARAMS
    files = [os.path.join(directory or config_dir(), f) for f in spec.config
             if f != 'robot.yaml']
    return {**defaults(table), **effective_parameters(files, '/' + name)}
