"""The 3D markers a viewer draws: one per shape, in the given frame, stable ids."""
import numpy as np
from builtin_interfaces.msg import Time
from visualization_msgs.msg import Marker

from agro_control.markers_ros import robot_marker_array
from agro_control.robot_shapes import robot_shapes
from agro_common.rotations import quat_from_euler


def test_marker_array_poses_every_shape(params):
    shapes = robot_shapes(params, [1.0, 2.0, 0.5], quat_from_euler(0.1, -0.2, 0.3),
                          np.radians([45, -45, 45, -45]), np.zeros(4))
    msg = robot_marker_array(shapes, Time(sec=3), 'odom', 'sim')
    assert len(msg.markers) == len(shapes) == 1 + 4 * 3 + 2     # and tail pillar, handle
    assert [m.id for m in msg.markers] == list(range(len(shapes)))
    chassis = msg.markers[0]
    assert chassis.type == Marker.CUBE and chassis.header.frame_id == 'odom'
    assert chassis.ns == 'sim' and chassis.header.stamp.sec == 3
    wheels = [m for m, s in zip(msg.markers, shapes) if s.part == 'wheel']
    assert all(m.type == Marker.CYLINDER for m in wheels)
    assert np.allclose([wheels[0].pose.position.x, wheels[0].pose.position.y,
                        wheels[0].pose.position.z], shapes[2].centre_m)
