"""``visualization_msgs/MarkerArray`` of the robot's shapes (:mod:`agro_control.robot_shapes`).

So that Foxglove and RViz draw AGRO without TF: the base and the four wheel modules, posed in
``odom``, steering angles and wheel spin visible.
"""
from __future__ import annotations

from typing import Any, Callable, Optional, Sequence

from builtin_interfaces.msg import Time
from visualization_msgs.msg import Marker, MarkerArray

from agro_control.robot_shapes import Shape

COLOURS_RGBA = {
    'chassis': (0.20, 0.45, 0.80, 0.9),
    'bracket': (0.55, 0.55, 0.55, 1.0),
    'wheel': (0.10, 0.10, 0.10, 0.9),
    'spoke': (0.95, 0.60, 0.10, 1.0),
    'pillar': (0.30, 0.30, 0.30, 1.0),
    'handle': (0.70, 0.70, 0.70, 1.0),
}


def robot_marker_array(shapes: Sequence[Shape], stamp: Time, frame_id: str,
                       namespace: str) -> MarkerArray:
    """One marker per shape (ids stable across calls, so a viewer updates them in place)."""
    out = MarkerArray()
    for i, s in enumerate(shapes):
        m = Marker()
        m.header.stamp = stamp
        m.header.frame_id = frame_id
        m.ns = namespace
        m.id = i
        m.type = Marker.CUBE if s.kind == 'box' else Marker.CYLINDER
        m.action = Marker.ADD
        m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in s.centre_m)
        q = s.quat_xyzw
        m.pose.orientation.x, m.pose.orientation.y = float(q[0]), float(q[1])
        m.pose.orientation.z, m.pose.orientation.w = float(q[2]), float(q[3])
        m.scale.x, m.scale.y, m.scale.z = (float(v) for v in s.size_m)
        r, g, b, a = COLOURS_RGBA[s.part]
        m.color.r, m.color.g, m.color.b, m.color.a = r, g, b, a
        m.frame_locked = False
        out.markers.append(m)
    return out


class MarkerPublisher:
    """Publishes the robot's markers on ``topic`` at most every ``period_s`` (node clock).

    From the latest pose given to :meth:`update`; off the control path (a timer), and only
    while someone subscribes.

    :param source: instead of :meth:`update`, a callable the timer asks for the pose:
        ``(position_m, quat_xyzw, steering_rad, wheel_angle_rad, stamp)`` or None when
        there is nothing to draw yet (``stamp`` a builtin_interfaces/Time, or None for the
        node clock's now). The node then does no marker work at all between publications.
    """

    def __init__(self, node, topic: str, robot, namespace: str, frame_id: str,
                 period_s: float, source: Optional[Callable[[], Any]] = None) -> None:
        from agro_common.interfaces import COMMAND_QOS
        self._node, self._robot, self._ns, self._frame = node, robot, namespace, frame_id
        self._pub = node.create_publisher(MarkerArray, topic, COMMAND_QOS)
        self._pose = None
        self._source = source
        self.published = 0
        self.timer = node.create_timer(period_s, self._publish)

    def update(self, position_m, quat_xyzw, steering_rad, wheel_angle_rad,
               stamp: Optional[Time] = None) -> None:
        """Set the pose to draw next (copies are taken); ``stamp`` None: the node clock's now."""
        import numpy as np
        self._pose = (np.array(position_m, dtype=float), np.array(quat_xyzw, dtype=float),
                      np.array(steering_rad, dtype=float), np.array(wheel_angle_rad, dtype=float),
                      stamp)

    def _publish(self) -> None:
        if self._pub.get_subscription_count() == 0:
            return
        pose = self._source() if self._source is not None else self._pose
        if pose is None:
            return
        from agro_control.robot_shapes import robot_shapes
        *where, stamp = pose
        shapes = robot_shapes(self._robot, *where)
        if stamp is None:
            stamp = self._node.get_clock().now().to_msg()
        self._pub.publish(robot_marker_array(shapes, stamp, self._frame, self._ns))
        self.published += 1
