"""The sim node in one process: the drivers' topics, lockstep on sim time, touchdowns."""
import time

import numpy as np
import pytest
import rclpy
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState

from agro_control import interfaces as io
from agro_control.robot_model import WHEEL_NAMES
from agro_msgs.msg import SteeringCommand, Touchdown, WheelCommand
from agro_sim.sim_node import SimNode


@pytest.fixture
def ctx():
    context = rclpy.context.Context()
    rclpy.init(context=context)
    yield context
    rclpy.shutdown(context=context)


def spin_until(ex, cond, timeout_s=20.0):
    deadline = time.monotonic() + timeout_s
    while not cond() and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.01)
    return cond()


def make(ctx, **params):
    overrides = [Parameter('imu.noise', value=False)] + [
        Parameter(k, value=v) for k, v in params.items()]
    sim = SimNode(context=ctx, parameter_overrides=overrides)
    probe = rclpy.create_node('probe', context=ctx)
    ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
    ex.add_node(sim)
    ex.add_node(probe)
    return sim, probe, ex


def close(ex, *nodes):
    for n in nodes:
        n.destroy_node()
    ex.shutdown()


def test_publishes_what_the_drivers_publish(ctx):
    sim, probe, ex = make(ctx, scenario='drop', hold_time_s=0.3)
    got = {'imu': [], 'wheels': [], 'steer': [], 'clock': []}
    probe.create_subscription(Imu, io.IMU_TOPIC, got['imu'].append, io.SENSOR_QOS)
    probe.create_subscription(JointState, io.WHEEL_STATE_TOPIC, got['wheels'].append,
                              io.SENSOR_QOS)
    probe.create_subscription(JointState, io.STEERING_STATE_TOPIC, got['steer'].append,
                              io.SENSOR_QOS)
    probe.create_subscription(Clock, io.CLOCK_TOPIC, got['clock'].append, 10)
    try:
        assert spin_until(ex, lambda: len(got['imu']) >= 20 and got['wheels'] and got['steer'])
        imu = got['imu'][5]
        assert imu.header.frame_id == 'imu_link'
        assert imu.linear_acceleration.z > 0  # held in the air: specific force up
        a = np.array([imu.linear_acceleration.x, imu.linear_acceleration.y,
                      imu.linear_acceleration.z])
        assert np.linalg.norm(a) == pytest.approx(9.80665, abs=1e-3)
        assert imu.orientation_covariance[0] > 0
        assert list(got['wheels'][0].name) == list(WHEEL_NAMES)
        assert list(got['steer'][0].name) == list(WHEEL_NAMES)
        assert got['steer'][0].position[0] == pytest.approx(np.pi / 4)
        # stamps advance on sim time in IMU periods, the clock leads them
        stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in got['imu']]
        assert np.allclose(np.diff(stamps[:10]), 0.005)
        assert got['clock']
    finally:
        close(ex, sim, probe)


def test_lockstep_waits_for_the_answers_to_each_imu_sample(ctx):
    sim, probe, ex = make(ctx, scenario='flat-drop', lockstep_timeout_s=30.0)
    wheels = probe.create_publisher(WheelCommand, io.WHEEL_COMMAND_TOPIC, io.COMMAND_QOS)
    steer = probe.create_publisher(SteeringCommand, io.STEERING_COMMAND_TOPIC, io.COMMAND_QOS)
    seen = []
    answer = {'on': True}

    def on_imu(msg):
        seen.append(msg.header.stamp)
        if answer['on']:
            wheels.publish(WheelCommand(header=msg.header, mode=WheelCommand.MODE_TORQUE))
            steer.publish(SteeringCommand(header=msg.header,
                                          angle=[np.pi / 4, -np.pi / 4, np.pi / 4, -np.pi / 4]))

    probe.create_subscription(Imu, io.IMU_TOPIC, on_imu, io.SENSOR_QOS)
    try:
        assert spin_until(ex, lambda: len(seen) >= 30)
        answer['on'] = False
        n = len(seen)
        t_end = time.monotonic() + 1.0
        while time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.01)
        # without answers the sim stands still (at most the sample already in flight)
        assert len(seen) <= n + 1
    finally:
        close(ex, sim, probe)


def test_uncontrolled_drop_reports_its_touchdown(ctx):
    sim, probe, ex = make(ctx, scenario='drop', hold_time_s=0.1)
    events = []
    probe.create_subscription(Touchdown, io.SIM_TOUCHDOWN_TOPIC, events.append, io.EVENT_QOS)
    try:
        assert spin_until(ex, lambda: events, timeout_s=60.0)
        td = events[0]
        assert td.touchdown_time - td.release_time == pytest.approx(0.416, abs=0.002)
        assert np.degrees(td.roll) == pytest.approx(16.0, abs=0.05)
        assert td.first_wheel_name in WHEEL_NAMES
        assert td.peak_accel_g > 2.0
    finally:
        close(ex, sim, probe)
