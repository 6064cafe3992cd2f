"""Whole-graph ground drive: the simulated robot turns at the yaw rate /cmd_vel asks for.

Issue 21, finding 7: turning in place, the ground drive commanded the wheels the speed of
their steering axes; the wheels roll at their centres, ``steering_offset_m`` further out
(docs/MODEL.md), so the robot turned about 17 % slower than asked.
"""
from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry

from agro_bringup.graph import GraphRunner
from agro_common import interfaces as io
from agro_control.msg_conv import stamp_s
from agro_msgs.msg import Mode

SETTLE_S = 1.5
"""Sim time the steering needs to swing to the turn-in-place angles (about 0.9 rad at the
servo rate, plus the slow-down while steering) before the yaw rate is measured."""
MEASURE_S = 2.0
"""Sim time over which the yaw rate is measured (about 2 rad of turn)."""


def _yaw(msg: Odometry) -> float:
    q = msg.pose.pose.orientation
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def test_turn_in_place_at_the_commanded_rate_on_the_simulated_floor():
    wz_cmd = 1.0   # rad/s, well inside the ground drive's limits
    odom: list[tuple[float, float]] = []
    modes: list[int] = []
    with GraphRunner(['sim', 'mode_manager', 'attitude_controller'], use_sim_time=True,
                     overrides={'sim': {'scenario': 'ground'},
                                'mode_manager': {'armed_on_start': True}}) as runner:
        operator = runner.create_node('operator', use_sim_time=True)
        pub = operator.create_publisher(Twist, io.CMD_VEL_TOPIC, io.COMMAND_QOS)

        def tick() -> None:
            msg = Twist()
            msg.angular.z = wz_cmd
            pub.publish(msg)
        operator.create_timer(0.05, tick)   # 20 Hz on sim time, like a teleop
        operator.create_subscription(Mode, io.MODE_TOPIC, lambda m: modes.append(m.state),
                                     io.LATCHED_QOS)
        operator.create_subscription(
            Odometry, io.SIM_ODOM_TOPIC,
            lambda m: odom.append((stamp_s(m.header.stamp), _yaw(m))), io.SENSOR_QOS)
        end_s = SETTLE_S + MEASURE_S
        # wall deadline only bounds a hang (the machine is shared); nothing is timed
        assert runner.spin_until(lambda: bool(odom) and odom[-1][0] >= end_s, 300.0), \
            'the simulation did not reach its end time'
    assert modes and all(m == Mode.GROUND for m in modes), modes
    t = np.array([p[0] for p in odom])
    yaw = np.unwrap(np.array([p[1] for p in odom]))
    window = (t >= SETTLE_S) & (t <= end_s)
    assert window.sum() > 50, window.sum()
    rate = np.polyfit(t[window], yaw[window], 1)[0]   # least-squares yaw rate [rad/s]
    print(f'yaw rate {rate:.4f} rad/s for {wz_cmd} rad/s asked')
    assert abs(rate / wz_cmd - 1.0) <= 0.02, f'yaw rate {rate:.4f} rad/s for {wz_cmd} asked'
