"""The real AGRO: UM7, two ODrives, Maestro servos, SBUS receiver, mode manager,
attitude controller and the recorder.

    ros2 launch agro_bringup robot.launch.py

Node list and parameter files come from agro_bringup.graph (the same table the in-process
runner uses). Ports and hardware settings: config/drivers.yaml; the recorder writes
agro_<UTC time>/ in the working directory (config/recorder.yaml).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch_ros.actions import Node

from agro_bringup.graph import launch_entries


def generate_launch_description():
    config = os.path.join(get_package_share_directory('agro_bringup'), 'config')
    nodes = []
    for entry in launch_entries('robot'):
        params = [os.path.join(config, f) for f in entry['config']]
        params.append({'use_sim_time': entry['use_sim_time']})
        nodes.append(Node(package=entry['package'], executable=entry['executable'],
                          name=entry['name'], parameters=params, output='screen'))
    return LaunchDescription(nodes)
