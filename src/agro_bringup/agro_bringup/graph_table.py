"""The table of the AGRO graphs: which nodes, from which package, with which parameter files.

Data only (no ROS imports): :mod:`agro_bringup.graph` builds the launch files and the
in-process runner from it, :mod:`agro_bringup.param_files` reads a node's defaults through
it, and the tools and tests read it without starting rclpy.
"""
from __future__ import annotations

import dataclasses


@dataclasses.dataclass(frozen=True)
class NodeSpec:
    """One node of a graph: how ``ros2 run``/launch start it and how the runner makes it."""

    name: str                 # node name (the parameter files' section)
    package: str
    executable: str           # console script in lib/<package>
    factory: str              # 'module:Class' built in-process with **Node kwargs
    config: tuple[str, ...]   # parameter files in share/agro_bringup/config, in order


_CONTROL = (
    NodeSpec('mode_manager', 'agro_control', 'mode_manager',
             'agro_control.mode_manager:ModeManager', ('robot.yaml', 'mode_manager.yaml')),
    NodeSpec('attitude_controller', 'agro_control', 'attitude_controller',
             'agro_control.attitude_controller:AttitudeController',
             ('robot.yaml', 'control.yaml')),
)
_SIM = NodeSpec('sim', 'agro_sim', 'sim', 'agro_sim.sim_node:SimNode', ('robot.yaml', 'sim.yaml'))
_DRIVERS = (
    NodeSpec('um7_driver', 'agro_drivers', 'um7_driver', 'agro_drivers.um7.node:Um7Driver',
             ('drivers.yaml',)),
    NodeSpec('odrive_front', 'agro_drivers', 'odrive_driver',
             'agro_drivers.odrive.node:OdriveDriver', ('robot.yaml', 'drivers.yaml')),
    NodeSpec('odrive_rear', 'agro_drivers', 'odrive_driver',
             'agro_drivers.odrive.node:OdriveDriver', ('robot.yaml', 'drivers.yaml')),
    NodeSpec('servo_driver', 'agro_drivers', 'servo_driver',
             'agro_drivers.maestro.node:ServoDriver', ('robot.yaml', 'drivers.yaml')),
    NodeSpec('rc_bridge', 'agro_drivers', 'rc_bridge', 'agro_drivers.sbus.node:RcBridge',
             ('drivers.yaml',)),
)
_RECORDER = NodeSpec('recorder', 'agro_bringup', 'recorder',
                     'agro_bringup.recorder_node:Recorder', ('recorder.yaml',))

GRAPHS: dict[str, tuple[NodeSpec, ...]] = {
    'sim': (_SIM,) + _CONTROL,
    'robot': _DRIVERS + _CONTROL + (_RECORDER,),
}
"""The graphs: ``sim`` (simulator and control, on sim time) and ``robot`` (drivers,
control and recorder)."""

ALL_NODES: dict[str, NodeSpec] = {s.name: s for g in GRAPHS.values() for s in g}
SIM_TIME_GRAPHS = {'sim'}
