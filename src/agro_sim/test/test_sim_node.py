"""The sim node in one process.

The drivers' topics, lockstep on sim time, touchdowns, the actuator gate, the fixture
and its services, the parameter checks.
"""
import math
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import rclpy
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_srvs.srv import Trigger

from agro_bringup.param_files import config_path, robot_overrides
from agro_common import interfaces as io, spinning
from agro_control.msg_conv import stamp_s
from agro_common.param_spec import ParamError
from agro_common.robot_model import WHEEL_NAMES
from agro_msgs.msg import Mode, SteeringCommand, Touchdown, WheelCommand
from agro_sim.scenarios import FREEFALL_STEERING_RAD, OVERRIDES
from agro_sim.sim_node import PACER_THREAD, SimNode

ROBOT_FILE = robot_overrides()
"""robot.* from the robot parameter file, as a launch file passes it."""

SESSION = 4242
G = 9.80665


@pytest.fixture
def ctx():
    context = rclpy.context.Context()
    rclpy.init(context=context)
    yield context
    rclpy.shutdown(context=context)


def spin_until(ex, cond, timeout_s=20.0):
    return spinning.spin_until(ex, cond, timeout_s)


def make(ctx, **params):
    overrides = ROBOT_FILE + [Parameter('imu.noise', value=False)] + [
        Parameter(k, value=v) for k, v in params.items()]
    sim = SimNode(context=ctx, parameter_overrides=overrides)
    probe = rclpy.create_node('probe', context=ctx)
    ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
    ex.add_node(sim)
    ex.add_node(probe)
    return sim, probe, ex


def _collect(node, msg_type, topic, qos):
    """Return a list that every message ``node`` receives on ``topic`` is appended to."""
    got = []
    node.create_subscription(msg_type, topic, got.append, qos)
    return got


def close(ex, *nodes):
    for n in nodes:
        n.destroy_node()
    ex.shutdown()


class FakeModeManager:
    """A node named mode_manager publishing /mode (armed or not) at 20 Hz of wall time."""

    def __init__(self, ctx, ex, armed, session=SESSION, state=Mode.GROUND):
        self.node = rclpy.create_node('mode_manager', context=ctx)
        self.pub = self.node.create_publisher(Mode, io.MODE_TOPIC, io.LATCHED_QOS)
        self.armed, self.session, self.state = armed, session, state
        self.node.create_timer(0.05, self.publish)
        ex.add_node(self.node)
        self.publish()

    def publish(self):
        self.pub.publish(Mode(state=self.state, armed=self.armed, session=self.session))


class Controller:
    """A node named attitude_controller (the one actuator writer) answering every IMU sample.

    It answers with the wheel command ``wheel`` and the freefall steering.
    """

    def __init__(self, ctx, ex, name='attitude_controller', mode=WheelCommand.MODE_TORQUE,
                 setpoint=(0.0,) * 4, session=SESSION):
        self.node = rclpy.create_node(name, context=ctx)
        self.wheels = self.node.create_publisher(WheelCommand, io.WHEEL_COMMAND_TOPIC,
                                                 io.COMMAND_QOS)
        self.steer = self.node.create_publisher(SteeringCommand, io.STEERING_COMMAND_TOPIC,
                                                io.COMMAND_QOS)
        self.mode, self.setpoint, self.session = mode, list(setpoint), session
        self.steering = list(FREEFALL_STEERING_RAD)
        self.on = True
        self.seen = []
        self.node.create_subscription(Imu, io.IMU_TOPIC, self.on_imu, io.SENSOR_QOS)
        ex.add_node(self.node)

    def on_imu(self, msg):
        self.seen.append(msg)
        if self.on:
            self.wheels.publish(WheelCommand(header=msg.header, mode=self.mode,
                                             setpoint=self.setpoint, session=self.session))
            self.steer.publish(SteeringCommand(header=msg.header, angle=self.steering,
                                               session=self.session))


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
        assert np.linalg.norm(a) == pytest.approx(G, abs=1e-3)
        assert imu.orientation_covariance[0] > 0
        assert list(got['wheels'][0].name) == list(WHEEL_NAMES)
        assert list(got['steer'][0].name) == list(WHEEL_NAMES)
        assert got['steer'][0].position[0] == pytest.approx(np.pi / 4)
        # stamps advance on sim time in IMU periods, none lost, the clock leads them
        stamps = [stamp_s(m.header.stamp) for m in got['imu']]
        assert np.allclose(np.diff(stamps), 0.005)
        assert got['clock']
    finally:
        close(ex, sim, probe)


@pytest.mark.parametrize('rtf', [0.0, 1.0], ids=['free-running', 'paced'])
def test_lockstep_waits_for_the_answers_to_each_imu_sample(ctx, rtf):
    sim, probe, ex = make(ctx, scenario='flat-drop', lockstep_timeout_s=30.0,
                          real_time_factor=rtf)
    ctl = Controller(ctx, ex)
    try:
        assert spin_until(ex, lambda: len(ctl.seen) >= 30)
        ctl.on = False
        n = len(ctl.seen)
        t_end = time.monotonic() + 1.0
        while time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.01)
        # without answers the sim stands still (at most the sample already in flight)
        assert len(ctl.seen) <= n + 1
        assert sim.timeouts == 0
        ctl.on = True                     # the late answers: it goes on
        ctl.on_imu(ctl.seen.pop())
        assert spin_until(ex, lambda: len(ctl.seen) >= n + 30)
        stamps = [stamp_s(m.header.stamp) for m in ctl.seen]
        assert np.allclose(np.diff(stamps), 0.005)     # every sample, in order
    finally:
        close(ex, sim, probe, ctl.node)


def test_paced_sim_keeps_the_wall_clock_from_its_own_thread(ctx, stalls):
    """``real_time_factor`` 1: sim time follows wall time, published by the sim's own thread.

    Also while the sim's executor is not spinning at all; ``destroy_node`` stops and joins
    the thread.
    """
    sim, probe, ex = make(ctx, scenario='ground', real_time_factor=1.0, lockstep=False)
    ex.remove_node(probe)
    other = rclpy.executors.SingleThreadedExecutor(context=ctx)
    other.add_node(probe)
    got = []
    probe.create_subscription(Imu, io.IMU_TOPIC, lambda m: got.append(
        (time.monotonic(), stamp_s(m.header.stamp))), io.SENSOR_QOS)
    try:
        assert spin_until(ex, lambda: sim.started)   # its executor starts it, then rests
        assert spin_until(other, lambda: len(got) >= 5)
        n = len(got)
        t0 = stalls.now()
        spinning.spin_for(other, 1.0)                # only the probe's executor spins
        wall, stamps = np.array(got[n:]).T
        ratio = (stamps[-1] - stamps[0]) / (wall[-1] - wall[0])
        if len(stamps) <= 100 or not 0.5 < ratio < 1.5:
            # a process that could run less than half of that second cannot keep pace
            # (seen at load 15: 56 samples, ratio 0.33)
            stalls.inconclusive_if_starved(t0, 0.5, f'{len(stamps)} samples, ratio {ratio:.2f}')
        assert len(stamps) > 100
        assert np.all(np.diff(stamps) > 0)
        assert 0.5 < ratio < 1.5, ratio               # free-running it is 4-12 here
    finally:
        sim.destroy_node()
        assert PACER_THREAD not in [t.name for t in threading.enumerate()]
        last = sim.sample_count
        spinning.spin_for(other, 0.2)
        # nothing published after the join (the probe may still take what was queued)
        assert sim.sample_count == last
        assert max(t for _, t in got) <= sim.now_s() + 1e-9
        other.shutdown()
        probe.destroy_node()
        ex.shutdown()


def test_uncontrolled_drop_reports_its_touchdown(ctx):
    sim, probe, ex = make(ctx, scenario='drop', hold_time_s=0.1, release_on_arm=False)
    events = _collect(probe, Touchdown, io.SIM_TOUCHDOWN_TOPIC, io.EVENT_QOS)
    try:
        assert spin_until(ex, lambda: events, timeout_s=60.0)
        td = events[0]
        assert td.touchdown_time - td.release_time == pytest.approx(0.416, abs=0.002)
        assert np.degrees(td.roll) == pytest.approx(16.0, abs=0.05)
        assert td.first_wheel_name in WHEEL_NAMES
        assert td.peak_accel_g > 2.0
        # reported once the landing is over: at rest, or rest_limit_s after the contact
        assert min(td.peak_wheel_force) > 0.0 and td.body_strike == ''
        assert td.body_strike_force == 0.0
        assert sim.sim.time_s >= td.touchdown_time - td.release_time + 0.2
    finally:
        close(ex, sim, probe)


def _odom(probe):
    got = []
    probe.create_subscription(Odometry, io.SIM_ODOM_TOPIC,
                              lambda m: got.append((stamp_s(m.header.stamp),
                                                    m.pose.pose.position.x,
                                                    m.pose.pose.position.z)), io.SENSOR_QOS)
    return got


def test_the_robot_stays_on_its_fixture_until_armed_then_the_hold_time(ctx):
    sim, probe, ex = make(ctx, scenario='drop', hold_time_s=0.2)
    odom = _odom(probe)
    events = _collect(probe, Touchdown, io.SIM_TOUCHDOWN_TOPIC, io.EVENT_QOS)
    mm = FakeModeManager(ctx, ex, armed=False)
    try:
        # disarmed: 2 s of sim time and the robot has not moved from its fixture
        assert spin_until(ex, lambda: odom and odom[-1][0] >= 2.0, timeout_s=60.0)
        z = np.array([o[2] for o in odom])
        assert np.ptp(z) == 0.0 and sim.held()
        mm.armed = True
        mm.publish()
        armed_at = odom[-1][0]
        assert spin_until(ex, lambda: events, timeout_s=60.0)
        # released hold_time_s after the arming was seen (within one IMU period and /mode's
        # wall-clock delivery)
        assert armed_at + 0.2 <= events[0].release_time <= armed_at + 0.2 + 0.1, \
            (armed_at, events[0].release_time)
    finally:
        close(ex, sim, probe, mm.node)


def _drive(ctx, ex, probe, sim, mm_armed, writer, session=SESSION, sim_s=1.0):
    """Command 20 rad/s forward on every wheel from ``writer``; return how far the robot went [m].

    For sim_s of sim time on the flat ground.
    """
    odom = _odom(probe)
    mm = FakeModeManager(ctx, ex, armed=mm_armed)
    ctl = Controller(ctx, ex, name=writer, mode=WheelCommand.MODE_VELOCITY,
                     setpoint=(20.0,) * 4, session=session)
    ctl.steering = [0.0] * 4
    try:
        assert spin_until(ex, lambda: odom and odom[-1][0] >= sim_s, timeout_s=90.0)
        x = np.array([o[1] for o in odom])
        return float(np.ptp(x))
    finally:
        for n in (mm.node, ctl.node):
            ex.remove_node(n)
            n.destroy_node()


def test_an_armed_owner_drives_the_robot(ctx):
    sim, probe, ex = make(ctx, scenario='ground')
    try:
        moved = _drive(ctx, ex, probe, sim, True, 'attitude_controller')
        assert moved > 0.5, moved
    finally:
        close(ex, sim, probe)


@pytest.mark.parametrize('case', ['disarmed', 'foreign writer', 'wrong session'])
def test_commands_are_obeyed_only_through_the_gate(ctx, case):
    sim, probe, ex = make(ctx, scenario='ground')
    armed, writer, session = {
        'disarmed': (False, 'attitude_controller', SESSION),
        'foreign writer': (True, 'teleop_script', SESSION),
        'wrong session': (True, 'attitude_controller', SESSION + 1)}[case]
    try:
        moved = _drive(ctx, ex, probe, sim, armed, writer, session)
        assert moved < 1e-3, (case, moved)
        assert sim.refused > 0
    finally:
        close(ex, sim, probe)


def _call(ex, node, name):
    client = node.create_client(Trigger, name)
    assert client.wait_for_service(timeout_sec=5.0)
    future = client.call_async(Trigger.Request())
    assert spin_until(ex, future.done, timeout_s=10.0)
    return future.result()


@pytest.mark.parametrize('rtf', [0.0, 4.0], ids=['free-running', 'paced'])
def test_reset_and_release_serve_many_throws_from_one_graph(ctx, rtf):
    sim, probe, ex = make(ctx, scenario='flat-drop', hold_time_s=0.1, real_time_factor=rtf)
    events = _collect(probe, Touchdown, io.SIM_TOUCHDOWN_TOPIC, io.EVENT_QOS)
    odom = _odom(probe)
    mm = FakeModeManager(ctx, ex, armed=True)
    try:
        assert spin_until(ex, lambda: events, timeout_s=60.0)
        start_z = odom[0][2]
        r = _call(ex, probe, '/sim/reset')
        assert r.success, r.message
        n = len(odom)
        # (paced, a few samples from before the reset may still arrive after the answer)
        assert spin_until(ex, lambda: len(odom) > n + 120, timeout_s=60.0)
        # back on the fixture at the start height, and held there (no auto-release)
        assert odom[-1][2] == pytest.approx(start_z) and odom[-100][2] == odom[-1][2]
        assert len(events) == 1
        r = _call(ex, probe, '/sim/release')
        assert r.success, r.message
        assert not _call(ex, probe, '/sim/release').success   # once is enough
        assert spin_until(ex, lambda: len(events) == 2, timeout_s=60.0)
        first, second = events
        assert second.release_time > first.touchdown_time
        # the same throw again: the same fall
        assert (second.touchdown_time - second.release_time) == pytest.approx(
            first.touchdown_time - first.release_time, abs=1e-9)
    finally:
        close(ex, sim, probe, mm.node)


def test_a_thrown_robot_feels_the_arm_swing_then_free_fall(ctx):
    sim, probe, ex = make(ctx, scenario='throw', hold_time_s=0.5, release_on_arm=False)
    imu = _collect(probe, Imu, io.IMU_TOPIC, io.SENSOR_QOS)
    events = _collect(probe, Touchdown, io.SIM_TOUCHDOWN_TOPIC, io.EVENT_QOS)
    try:
        assert spin_until(ex, lambda: events, timeout_s=120.0)
        release = events[0].release_time
        t = np.array([stamp_s(m.header.stamp) for m in imu])
        f = np.array([np.linalg.norm([m.linear_acceleration.x, m.linear_acceleration.y,
                                      m.linear_acceleration.z]) for m in imu]) / G
        w = np.array([m.angular_velocity.z for m in imu])
        before = (t > release - 0.3) & (t <= release)
        after = (t > release + 0.01) & (t < events[0].touchdown_time - 0.01)
        assert f[t < 0.2].max() == pytest.approx(1.0, abs=1e-6)      # at rest in the hand
        assert f[before].max() > 2.5                                  # the arm's swing
        assert f[after].max() < 0.05                                  # then free fall
        assert w[after][0] == pytest.approx(math.radians(45.0), rel=0.05)  # the wrist spin
        # landing below the release point: released at 1.8 m rising, falls further
        assert events[0].touchdown_time - release > math.sqrt(2 * 1.8 / G)
    finally:
        close(ex, sim, probe)


@pytest.mark.parametrize('params', [
    {'roll_rate_deg_s': 1e6}, {'height_m': 1e308}, {'forward_speed_m_s': 1e6},
    {'scenario': ''}, {'scenario': 'ground', 'height_m': 1.0}, {'hieght_m': 1.0},
    {'imu_rate_hz': 300.0}, {'terrain': 'nope'}])
def test_nonsense_parameters_are_refused(ctx, params):
    with pytest.raises(ParamError) as err:
        SimNode(context=ctx, parameter_overrides=ROBOT_FILE + [Parameter(k, value=v)
                                                  for k, v in params.items()])
    assert '\n' not in str(err.value)


def test_every_scenario_override_is_a_parameter(ctx):
    sim, probe, ex = make(ctx)
    try:
        for o in OVERRIDES:
            assert sim.has_parameter(o.name), o.name
            d = sim.describe_parameter(o.name)
            assert d.read_only and o.range_text() in d.additional_constraints
    finally:
        close(ex, sim, probe)


def test_a_bad_parameter_ends_the_sim_process_with_one_line(tmp_path):
    r = subprocess.run([sys.executable, '-m', 'agro_sim.sim_node', '--ros-args',
                        '--params-file', config_path('robot.yaml'), '-p',
                        'roll_rate_deg_s:=1000000.0'], capture_output=True, text=True,
                       timeout=60, cwd=str(tmp_path), env=dict(os.environ))
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and 'roll_rate_deg_s' in lines[0], r.stderr
    assert 'Traceback' not in r.stderr


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_a_paced_sim_process_stops_cleanly_with_its_thread(ctx, tmp_path, sig):
    """Ctrl-C or SIGTERM to a paced sim process: the pacing thread stops first, exit 0."""
    probe = rclpy.create_node('probe', context=ctx)
    ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
    ex.add_node(probe)
    imu = _collect(probe, Imu, io.IMU_TOPIC, io.SENSOR_QOS)
    proc = subprocess.Popen([sys.executable, '-m', 'agro_sim.sim_node', '--ros-args',
                             '--params-file', config_path('robot.yaml'), '-p',
                             'real_time_factor:=1.0', '-p', 'scenario:=ground', '-p',
                             'lockstep:=false'], cwd=str(tmp_path), env=dict(os.environ),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert spin_until(ex, lambda: len(imu) >= 50 or proc.poll() is not None,
                          timeout_s=60.0)
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=30.0)
        assert proc.returncode == 0, (out, err)
        assert 'Traceback' not in err and 'pacing thread' not in err, err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        close(ex, probe)


def test_sim_markers_draw_the_ground_truth(ctx):
    """Check sim/markers against the ground truth.

    ``sim/markers``: the chassis and the four wheel modules posed in odom from the truth
    (base pose, steering, wheel spin), stamped on sim time; no marker work unsubscribed.
    """
    from visualization_msgs.msg import MarkerArray
    from agro_control.robot_shapes import robot_shapes
    sim, probe, ex = make(ctx, scenario='drop', hold_time_s=0.3)
    odom = []
    probe.create_subscription(Odometry, io.SIM_ODOM_TOPIC, odom.append, io.SENSOR_QOS)
    try:
        assert spin_until(ex, lambda: len(odom) >= 20)
        assert sim.markers.published == 0
        got = []
        probe.create_subscription(MarkerArray, io.SIM_MARKERS_TOPIC, got.append,
                                  io.COMMAND_QOS)
        assert spin_until(ex, lambda: got)
        msg = got[-1]
        # on its fixture (disarmed): the pose is the scenario's start, still
        o = odom[-1].pose.pose
        pos = [o.position.x, o.position.y, o.position.z]
        quat = [o.orientation.x, o.orientation.y, o.orientation.z, o.orientation.w]
        want = robot_shapes(sim.robot, pos, quat, FREEFALL_STEERING_RAD, np.zeros(4))
        assert len(msg.markers) == len(want)
        assert all(m.header.frame_id == 'odom' and m.ns == 'sim' for m in msg.markers)
        by_name = dict(zip((s.name for s in want), msg.markers))
        for s in want:
            if s.part in ('chassis', 'wheel'):
                p, q = by_name[s.name].pose.position, by_name[s.name].pose.orientation
                assert np.allclose([p.x, p.y, p.z], s.centre_m, atol=1e-9), s.name
                assert np.allclose([q.x, q.y, q.z, q.w], s.quat_xyzw, atol=1e-9), s.name
        assert pos[2] > 0.5 and abs(quat[3]) < 0.99     # up in the air, tilted
        stamp = msg.markers[0].header.stamp
        stamp_ns = stamp.sec * 10 ** 9 + stamp.nanosec
        assert stamp_ns % sim.imu_period_ns == 0
        assert 0 < stamp_ns <= sim.sample_count * sim.imu_period_ns
    finally:
        close(ex, sim, probe)
