"""Both nodes in one process on a private context, driven by a probe.

The probe publishes IMU samples (stamped, zero specific force for a fall) and records
every command.
"""
from __future__ import annotations

import math

import pytest
from rclpy.parameter import Parameter

from agro_common import interfaces as ifc
from agro_common.gate_ros import mode_seal
from agro_common.robot_model import STANDARD_GRAVITY_M_S2 as G
from agro_bringup.param_files import robot_overrides

ROBOT_FILE = robot_overrides()
"""robot.* from the robot parameter file, as a launch file passes it."""

DT_NS = 5_000_000   # 200 Hz samples
SLOW_IMU_TIMEOUT_S = 1.0


@pytest.fixture
def graph(ros):
    from agro_control.attitude_controller import AttitudeController
    from agro_control.mode_manager import ModeManager
    return Graph(ros, ModeManager, AttitudeController)


class Graph:
    def __init__(self, ros, manager_cls, controller_cls):
        from agro_msgs.msg import AttitudeControllerState, Mode, SteeringCommand, WheelCommand
        from geometry_msgs.msg import Twist
        from sensor_msgs.msg import Imu
        self.ros, self.Imu, self.Twist = ros, Imu, Twist
        self.manager_cls, self.controller_cls = manager_cls, controller_cls
        self.probe = ros.probe()
        self.imu_pub = self.probe.create_publisher(Imu, ifc.IMU_TOPIC, ifc.SENSOR_QOS)
        self.cmd_vel_pub = self.probe.create_publisher(Twist, ifc.CMD_VEL_TOPIC,
                                                       ifc.LATEST_QOS)
        self.wheels, self.steering, self.modes, self.states = [], [], [], []
        self.probe.create_subscription(WheelCommand, ifc.WHEEL_COMMAND_TOPIC,
                                       self.wheels.append, ifc.COMMAND_QOS)
        self.probe.create_subscription(SteeringCommand, ifc.STEERING_COMMAND_TOPIC,
                                       self.steering.append, ifc.COMMAND_QOS)
        self.probe.create_subscription(Mode, ifc.MODE_TOPIC, self.modes.append,
                                       ifc.LATCHED_QOS)
        self.probe.create_subscription(AttitudeControllerState, ifc.ATTITUDE_STATE_TOPIC,
                                       self.states.append, ifc.COMMAND_QOS)
        self.k = 0
        self._arm_client = None

    def start(self, armed=True, manager=(), controller=(), imu_timeout_s=SLOW_IMU_TIMEOUT_S):
        # the probe's IMU stream is not real-time on a loaded machine: tests that are not
        # about the watchdog give it room (imu_timeout_s=None keeps the default)
        ctx = self.ros.context
        timeout = [] if imu_timeout_s is None else [Parameter('imu_timeout_s',
                                                              value=imu_timeout_s)]
        # the plain arm service, as in the simulator graph
        self.manager = self.ros.add(self.manager_cls(context=ctx, parameter_overrides=[
            *ROBOT_FILE, *timeout, Parameter('allow_unsigned_arm', value=True), *manager]))
        self.controller = self.ros.add(self.controller_cls(context=ctx, parameter_overrides=[
            *ROBOT_FILE, *controller]))
        # discovery: the nodes see the probe's IMU and each other's set-points
        assert self.ros.spin_until(lambda: self.imu_pub.get_subscription_count() >= 2
                                   and self.modes and self.controller.machine is not None
                                   and self.manager.setpoint_pub.get_subscription_count())
        self.sample()
        if armed:
            assert self.arm(True).success
            assert self.ros.spin_until(lambda: self.modes[-1].armed and
                                       self.controller.machine.armed, step=self.sample)

    def arm(self, value):
        from std_srvs.srv import SetBool
        if self._arm_client is None:
            self._arm_client = self.probe.create_client(SetBool, ifc.ARM_SERVICE)
            assert self._arm_client.wait_for_service(timeout_sec=2.0)
        future = self._arm_client.call_async(SetBool.Request(data=value))
        self.ros.spin_until(future.done, timeout_s=2.0, step=self.sample)
        return future.result()

    def stamp(self, k):
        from builtin_interfaces.msg import Time
        ns = 1_000_000_000 + k * DT_NS
        return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    def sample(self, force_z=G, quat=(0.0, 0.0, 0.0, 1.0), rate=(0.0, 0.0, 0.0),
               wait=True, orientation_cov0=0.0):
        """Publish one sample and spin until both commands stamped with it arrived.

        Or a short deadline, for samples nobody should answer.
        """
        msg = self.Imu()
        self.k += 1
        msg.header.stamp = self.stamp(self.k)
        msg.header.frame_id = ifc.IMU_FRAME
        msg.linear_acceleration.z = force_z
        msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w = quat
        msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = rate
        msg.orientation_covariance[0] = orientation_cov0
        self.imu_pub.publish(msg)
        key = self.ns(msg.header.stamp)
        if wait:
            self.ros.spin_until(lambda: self.answered(key, self.wheels)
                                and self.answered(key, self.steering), timeout_s=1.0)
        return key

    @staticmethod
    def ns(stamp):
        return stamp.sec * 1_000_000_000 + stamp.nanosec

    def answered(self, key, msgs):
        return any(self.ns(m.header.stamp) == key for m in msgs)

    def answers(self, key, msgs):
        return [m for m in msgs if self.ns(m.header.stamp) == key]

    def fall(self, n, **kw):
        return [self.sample(force_z=0.0, quat=(math.sin(0.1), 0.0, 0.0, math.cos(0.1)), **kw)
                for _ in range(n)]

    def twist(self, vx=0.0, vy=0.0, wz=0.0):
        msg = self.Twist()
        msg.linear.x, msg.linear.y, msg.angular.z = vx, vy, wz
        return msg


def samples_until_freefall(graph, mode_defaults):
    return int(math.ceil(mode_defaults['freefall_debounce_s'] * 1e9 / DT_NS)) + 1


def test_every_sample_answered_once_through_a_whole_flight(graph, mode_defaults):
    from agro_msgs.msg import Mode, WheelCommand
    graph.start(armed=True)
    ground = [graph.sample() for _ in range(5)]
    air = graph.fall(samples_until_freefall(graph, mode_defaults) + 10)
    impact = graph.sample(force_z=5 * G)
    after = [graph.sample() for _ in range(5)]
    for _ in range(10):
        graph.sample()   # keep the IMU alive while late duplicates would show up
    for key in ground + air + [impact] + after:
        assert len(graph.answers(key, graph.wheels)) == 1, key
        assert len(graph.answers(key, graph.steering)) == 1, key
    states = [m.state for i, m in enumerate(graph.modes)
              if i == 0 or m.state != graph.modes[i - 1].state]
    assert states == [Mode.GROUND, Mode.FREEFALL, Mode.LANDING]
    entry = next(m for m in graph.modes if m.state == Mode.FREEFALL)
    entry_ns = graph.ns(entry.header.stamp)
    assert entry_ns in air   # /mode carries the stamp of the detecting sample
    # torque from the law from the entry sample on (the controller detects the same sample)
    for key in air:
        cmd = graph.answers(key, graph.wheels)[0]
        assert (cmd.mode == WheelCommand.MODE_TORQUE) == (key >= entry_ns) or key < entry_ns
        if key >= entry_ns:
            assert cmd.mode == WheelCommand.MODE_TORQUE and any(cmd.setpoint), key
    # ... which levels the 11.5 deg roll: negative roll torque, the default law (min-time)
    # swinging the axles from the 45 deg preset towards the roll axis (the pd law would
    # hold alpha = 45 deg)
    first = graph.answers(entry_ns, graph.steering)[0]
    assert all(abs(a) > math.pi / 4 + 0.1 for a in first.angle), list(first.angle)
    assert graph.states and graph.states[0].commanded_torque.x < 0
    # landing: wheels braked, the freefall steering held
    held = list(graph.answers(air[-1], graph.steering)[0].angle)
    for key in [impact] + after:
        cmd = graph.answers(key, graph.wheels)[0]
        assert cmd.mode == WheelCommand.MODE_VELOCITY and list(cmd.setpoint) == [0.0] * 4
        steer = graph.answers(key, graph.steering)[0]
        assert list(steer.angle) == pytest.approx(held)


def test_only_the_controller_writes_the_actuators_with_the_mode_session(graph):
    graph.start(armed=True)
    n_wheels, n_steering = len(graph.wheels), len(graph.steering)
    for _ in range(3):
        graph.sample()
    for topic in ifc.ACTUATOR_TOPICS:
        writers = {i.node_name for i in graph.probe.get_publishers_info_by_topic(
            '/' + topic)}
        assert writers == {'attitude_controller'}, topic
    session = graph.modes[-1].session
    assert session != 0 and session == graph.manager.session
    assert len(graph.wheels) > n_wheels
    assert all(m.session == session for m in graph.wheels[n_wheels:])
    assert all(m.session == session for m in graph.steering[n_steering:])


def test_cmd_vel_ignored_in_freefall(graph, mode_defaults):
    from agro_msgs.msg import WheelCommand
    graph.start(armed=True)
    twist = graph.twist(vx=1.0)
    graph.cmd_vel_pub.publish(twist)
    graph.ros.spin_for(0.1)
    driving = graph.sample()
    assert graph.answers(driving, graph.wheels)[0].setpoint[0] > 0   # teleop on the ground
    air = graph.fall(samples_until_freefall(graph, mode_defaults) + 5)
    for _ in range(5):
        graph.cmd_vel_pub.publish(twist)
        air += graph.fall(1)
    for key in air[samples_until_freefall(graph, mode_defaults) - 1:]:
        for cmd in graph.answers(key, graph.wheels):
            assert cmd.mode == WheelCommand.MODE_TORQUE
    # after landing and settling, the old command does not drive off
    graph.sample(force_z=5 * G)
    settled = [graph.sample() for _ in range(int(mode_defaults['settle_time_s'] * 1e9
                                                     / DT_NS) + 5)]
    last = graph.answers(settled[-1], graph.wheels)[0]
    assert last.mode == WheelCommand.MODE_VELOCITY and list(last.setpoint) == [0.0] * 4


def test_unarmed_robot_publishes_zero_torque_and_does_not_fly(graph, mode_defaults):
    from agro_msgs.msg import Mode, WheelCommand
    graph.start(armed=False)
    graph.cmd_vel_pub.publish(graph.twist(vx=2.0))
    keys = [graph.sample() for _ in range(3)] + graph.fall(
        samples_until_freefall(graph, mode_defaults) + 5)
    for key in keys:
        (cmd,) = graph.answers(key, graph.wheels)
        assert cmd.mode == WheelCommand.MODE_TORQUE and list(cmd.setpoint) == [0.0] * 4
    assert all(m.state == Mode.GROUND and not m.armed for m in graph.modes)
    assert not graph.states   # the law never ran


def test_imu_silence_drops_torque_to_zero(graph, mode_defaults):
    import time
    from agro_msgs.msg import Mode, WheelCommand
    timeout_s = 0.2   # long enough for a non-real-time probe, short enough to time
    graph.start(armed=True, imu_timeout_s=timeout_s)
    graph.sample()
    graph.fall(samples_until_freefall(graph, mode_defaults) + 3)
    assert graph.controller.in_freefall
    n_before = len(graph.wheels)
    silent_since = time.monotonic()
    assert graph.ros.spin_until(lambda: graph.modes[-1].state == Mode.FAULT, timeout_s=2.0)
    caught_after_s = time.monotonic() - silent_since
    assert timeout_s <= caught_after_s + 0.03   # not before the timeout (with spin slack)
    assert 'IMU' in graph.modes[-1].reason
    assert graph.ros.spin_until(lambda: not graph.controller.in_freefall
                                and len(graph.wheels) > n_before, timeout_s=1.0)
    stop = graph.wheels[-1]   # at once, not at the next sample
    assert stop.mode == WheelCommand.MODE_TORQUE and list(stop.setpoint) == [0.0] * 4
    assert PARAMS_DEFAULT('imu_timeout_s') + PARAMS_DEFAULT('watchdog_period_s') <= 0.05


def PARAMS_DEFAULT(name):
    from agro_control.mode_manager import PARAMS
    return PARAMS[name].default


@pytest.mark.parametrize('bad', ['nan_orientation', 'inf_gyro', 'nan_accel'])
def test_non_finite_imu_in_freefall_is_dropped_and_faults_after_the_timeout(graph,
                                                                           mode_defaults,
                                                                           bad):
    from agro_msgs.msg import Mode, WheelCommand
    timeout_s = 0.2
    graph.start(armed=True, imu_timeout_s=timeout_s)
    graph.fall(samples_until_freefall(graph, mode_defaults) + 3)
    assert graph.controller.in_freefall
    n = len(graph.wheels)
    nan, inf = float('nan'), float('inf')
    kw = {'nan_orientation': dict(quat=(nan, 0.0, 0.0, nan), force_z=0.0),
          'inf_gyro': dict(rate=(inf, -inf, 0.0), force_z=0.0),
          'nan_accel': dict(force_z=nan)}[bad]
    assert graph.ros.spin_until(lambda: graph.modes[-1].state == Mode.FAULT, timeout_s=3.0,
                                step=lambda: graph.sample(wait=False, **kw))
    assert graph.ros.spin_until(lambda: not graph.controller.in_freefall
                                and len(graph.wheels) > n, timeout_s=2.0)
    assert graph.ros.context.ok()   # no callback raised
    assert graph.manager.dropped_samples > 0 and graph.controller.dropped_samples > 0
    later = graph.wheels[n:]
    assert later and all(all(math.isfinite(v) for v in m.setpoint) for m in graph.wheels)
    assert later[-1].mode == WheelCommand.MODE_TORQUE and list(later[-1].setpoint) == [0.0] * 4
    assert 'IMU' in graph.modes[-1].reason


@pytest.mark.parametrize('quat', [(0.0, 0.0, 0.0, 0.0),
                                  (math.sin(0.1), 0.0, 0.0, math.cos(0.1))])
def test_rep145_no_orientation_in_freefall_gives_zero_torque_not_nan(graph, mode_defaults,
                                                                     quat):
    """An orientation marked not fresh: zero torque, the sample still counts, the law resumes.

    The UM7 driver marks an orientation that is not fresh with covariance[0] = -1 and an
    all-zero quaternion: the controller levels against nothing (zero torque, finite), the
    mode manager still counts the sample (its gyro and accelerometer are live), and the
    law resumes once the orientation is back.
    """
    from agro_msgs.msg import Mode, WheelCommand
    graph.start(armed=True)
    graph.fall(samples_until_freefall(graph, mode_defaults) + 3)
    assert graph.controller.in_freefall
    blind = [graph.sample(force_z=0.0, quat=quat, rate=(2.0, -1.0, 0.5),
                          orientation_cov0=-1.0) for _ in range(10)]
    assert graph.ros.context.ok()   # no callback raised
    assert graph.modes[-1].state == Mode.FREEFALL and graph.controller.in_freefall
    for key in blind:
        (cmd,) = graph.answers(key, graph.wheels)
        assert cmd.mode == WheelCommand.MODE_TORQUE and list(cmd.setpoint) == [0.0] * 4
    (steer,) = graph.answers(blind[-1], graph.steering)
    assert all(math.isfinite(v) for v in steer.angle)
    back = graph.fall(5)
    (cmd,) = graph.answers(back[-1], graph.wheels)
    assert all(math.isfinite(v) for v in cmd.setpoint) and any(v != 0.0 for v in cmd.setpoint)


@pytest.mark.parametrize('vx,vy,wz', [(1e308, 0.0, 0.0), (float('inf'), 0.0, 0.0),
                                      (1e308, -1e308, 1e308), (float('nan'), 1.0, 0.0),
                                      (0.0, 0.0, -float('inf'))])
def test_huge_cmd_vel_never_gives_a_nan_wheel_setpoint(graph, vx, vy, wz):
    graph.start(armed=True)
    for _ in range(3):
        graph.cmd_vel_pub.publish(graph.twist(vx, vy, wz))
        graph.ros.spin_for(0.02)
        graph.sample()
    limit = graph.manager.commands.drive.max_wheel_speed_rad_s
    assert graph.wheels
    for m in graph.wheels:
        assert all(math.isfinite(v) and abs(v) <= limit + 1e-9 for v in m.setpoint)
    for m in graph.steering:
        assert all(math.isfinite(v) for v in m.angle)


def test_a_cmd_vel_flood_does_not_fault_the_mode_manager(graph, stalls):
    """1000 /cmd_vel between two IMU samples, again and again, on one executor.

    With the default 40 ms IMU timeout, on the wall clock: a stall of the process that long
    (seen at load 15: the arm refused with "no IMU data") is inconclusive, not a failure.
    """
    from agro_msgs.msg import Mode
    t0 = stalls.now()
    graph.start(armed=False, imu_timeout_s=None)   # the default 40 ms
    reply = graph.arm(True)
    stalls.expect(reply.success, t0, 0.04, f'arm refused: {reply.message}')
    armed = graph.ros.spin_until(lambda: graph.modes[-1].armed and
                                 graph.controller.machine.armed, step=graph.sample)
    stalls.expect(armed, t0, 0.04, f'not armed: {graph.modes[-1].reason}')
    twist = graph.twist(vx=0.5)
    for _ in range(20):
        for _ in range(1000):
            graph.cmd_vel_pub.publish(twist)
        graph.sample()
    faults = [m.reason for m in graph.modes if m.state == Mode.FAULT]
    stalls.expect(not faults, t0, 0.04, f'FAULT: {faults[:1]}')


def test_arming_needs_neutral_sticks(graph):
    graph.start(armed=False)
    graph.cmd_vel_pub.publish(graph.twist(vx=1.0))
    graph.ros.spin_for(0.05)
    refused = graph.arm(True)
    assert not refused.success and 'neutral' in refused.message
    assert not graph.modes[-1].armed
    graph.cmd_vel_pub.publish(graph.twist())
    graph.ros.spin_for(0.05)
    assert graph.arm(True).success
    assert graph.ros.spin_until(lambda: graph.modes[-1].armed, step=graph.sample)


def _signed_arm(graph, arm, session, key, counter=None):
    """Call arm_signed from the probe with a request signed with ``key``; return the answer."""
    from agro_msgs.srv import SignedArm

    from agro_common import signing
    from agro_common.gate_ros import mac_field
    client = getattr(graph, '_signed_client', None)
    if client is None:
        client = graph._signed_client = graph.probe.create_client(SignedArm,
                                                                  ifc.SIGNED_ARM_SERVICE)
        assert client.wait_for_service(timeout_sec=2.0)
    if isinstance(key, SignedArm.Request):
        request = key
    else:
        signer = signing.Signer(key)
        c, mac = signing.sign_arm(signer, session, arm)
        request = SignedArm.Request(arm=arm, session=session, counter=c, mac=mac_field(mac))
    future = client.call_async(request)
    graph.ros.spin_until(future.done, timeout_s=2.0, step=graph.sample)
    return request, future.result()


def test_robot_arms_only_signed_and_disarms_always(graph, tmp_path):
    """Issue 21: anyone on the domain could call /arm on the robot, then command it."""
    from agro_common import signing
    path = signing.write_key(str(tmp_path / 'robot.key'))
    key = signing.load_key(path)
    keyed = [Parameter('key_file', value=path)]
    graph.start(armed=False, manager=[Parameter('allow_unsigned_arm', value=False), *keyed],
                controller=keyed)
    mode = graph.modes[-1]
    seal = mode_seal(mode)
    assert signing.Verifier(key).check(signing.MODE, mode.session, seal.counter, seal.data,
                                       seal.mac) == ('', ''), 'the keyed /mode is signed'
    refused = graph.arm(True)
    assert not refused.success and 'agro arm' in refused.message
    graph.ros.spin_for(0.1)
    assert not graph.modes[-1].armed
    # signed with another key, or for another session: refused
    _, answer = _signed_arm(graph, True, mode.session, bytes(32))
    assert not answer.success and signing.BAD_MAC in answer.message
    _, answer = _signed_arm(graph, True, mode.session + 1, key)
    assert not answer.success and 'session' in answer.message
    request, answer = _signed_arm(graph, True, mode.session, key)
    assert answer.success, answer.message
    assert graph.ros.spin_until(lambda: graph.modes[-1].armed and
                                graph.controller.machine.armed, step=graph.sample)
    assert graph.arm(False).success, 'the plain service still disarms'
    assert graph.ros.spin_until(lambda: not graph.modes[-1].armed, step=graph.sample)
    # the recorded signed arm request, sent again: a replay
    _, answer = _signed_arm(graph, True, mode.session, request)
    assert not answer.success and signing.REPLAYED in answer.message
    graph.ros.spin_for(0.1)
    assert not graph.modes[-1].armed


def test_plain_arm_when_allowed(graph):
    graph.start(armed=False)             # allow_unsigned_arm true: the simulator graph's way
    assert graph.arm(True).success


def test_arming_refused_with_a_stale_cmd_vel(graph):
    graph.start(armed=False, manager=[Parameter('cmd_vel_timeout_s', value=0.05)])
    graph.cmd_vel_pub.publish(graph.twist())
    graph.ros.spin_for(0.2)
    refused = graph.arm(True)
    assert not refused.success and 'stale' in refused.message


def test_a_real_driver_with_its_port_closed_faults_the_armed_robot(graph):
    """A driver whose serial port cannot open: FAULT, and the controller stops the wheels.

    The LinkDiagnostics of a driver node whose serial port cannot open (what the ODrive
    driver publishes with the board unplugged) reaches the mode manager: FAULT, and the
    controller stops the wheels at once.
    """
    from agro_drivers.ros_common import LinkDiagnostics
    from agro_drivers.serial_link import SerialLink
    from agro_msgs.msg import Mode, WheelCommand
    graph.start(armed=True)
    driver = graph.ros.add(graph.ros.rclpy.create_node('odrive_front',
                                                        context=graph.ros.context))
    link = SerialLink('/dev/agro-test-unplugged', 115200, driver.get_logger())
    assert not link.poll_open() and not link.is_open
    diag = LinkDiagnostics(driver, link, 'odrive', lambda: (b'\x00', 'ok', {}),
                           period_s=1000.0)   # published by hand below
    n = len(graph.wheels)
    assert graph.ros.spin_until(lambda: graph.modes[-1].state == Mode.FAULT,
                                step=lambda: (diag.publish(), graph.sample()))
    mode = graph.modes[-1]
    assert not mode.armed and 'not open' in mode.reason and '/odrive_front: link' in mode.reason
    assert graph.ros.spin_until(lambda: not graph.controller.machine.armed
                                and graph.wheels[-1].mode == WheelCommand.MODE_TORQUE)
    stop = graph.wheels[n:]
    assert stop[-1].mode == WheelCommand.MODE_TORQUE and list(stop[-1].setpoint) == [0.0] * 4
    # re-arm once the driver stopped complaining: back to GROUND, armed
    assert graph.arm(True).success
    assert graph.ros.spin_until(lambda: graph.modes[-1].state == Mode.GROUND
                                and graph.modes[-1].armed, step=graph.sample)
    assert graph.arm(False).success
    assert graph.ros.spin_until(lambda: not graph.modes[-1].armed, step=graph.sample)


def test_statuses_of_other_nodes_are_no_driver_fault(graph):
    from agro_msgs.msg import Mode
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    graph.start(armed=True)
    pub = graph.probe.create_publisher(DiagnosticArray, ifc.DIAGNOSTICS_TOPIC,
                                       ifc.COMMAND_QOS)
    other = DiagnosticArray(status=[
        DiagnosticStatus(level=DiagnosticStatus.ERROR, name='/agro2/odrive_front: link'),
        DiagnosticStatus(level=DiagnosticStatus.ERROR, name='/some_camera: link'),
        DiagnosticStatus(level=DiagnosticStatus.WARN, name='/odrive_front: link')])
    for _ in range(10):
        pub.publish(other)
        graph.sample()
    assert graph.modes[-1].state == Mode.GROUND and graph.modes[-1].armed


def test_controller_off_still_answers_with_zero_torque(graph, mode_defaults):
    from agro_msgs.msg import WheelCommand
    graph.start(armed=True, controller=[Parameter('enabled', value=False)])
    air = graph.fall(samples_until_freefall(graph, mode_defaults) + 5)
    last = graph.answers(air[-1], graph.wheels)
    assert len(last) == 1 and last[0].mode == WheelCommand.MODE_TORQUE
    assert list(last[0].setpoint) == [0.0] * 4
    steer = graph.answers(air[-1], graph.steering)[0]
    assert list(steer.angle) == pytest.approx([math.pi / 4, -math.pi / 4] * 2)


def _pose_of(marker):
    p, q = marker.pose.position, marker.pose.orientation
    return [p.x, p.y, p.z], [q.x, q.y, q.z, q.w]


def test_attitude_markers_draw_what_the_controller_believes(graph, params):
    """Check attitude/markers against what the controller believes.

    ``attitude/markers``: the IMU orientation at the origin lifted by the wheel radius
    the steering state and the wheel positions, in odom; nothing while nobody listens.
    """
    import numpy as np
    from sensor_msgs.msg import JointState
    from visualization_msgs.msg import MarkerArray
    from agro_common.robot_model import WHEEL_NAMES
    from agro_control.robot_shapes import robot_shapes
    graph.start(armed=False)
    probe = graph.probe
    steer = probe.create_publisher(JointState, ifc.STEERING_STATE_TOPIC, ifc.SENSOR_QOS)
    wheels = probe.create_publisher(JointState, ifc.WHEEL_STATE_TOPIC, ifc.SENSOR_QOS)
    steering = [0.3, -0.2, 0.1, -0.4]
    spin = [1.0, 2.0, 3.0, 4.0]
    quat = (math.sin(0.1), 0.0, 0.0, math.cos(0.1))

    def states():
        steer.publish(JointState(name=list(WHEEL_NAMES), position=steering))
        # the robot's two ODrive boards: two wheels each, in their own messages
        wheels.publish(JointState(name=list(WHEEL_NAMES[:2]), position=spin[:2],
                                  velocity=[0.0, 0.0]))
        wheels.publish(JointState(name=list(WHEEL_NAMES[2:]), position=spin[2:],
                                  velocity=[0.0, 0.0]))
        graph.sample(quat=quat, wait=False)
    for _ in range(20):
        states()
        graph.ros.spin_until(lambda: False, timeout_s=0.01)
    assert graph.controller.markers.published == 0     # nobody listens: no marker work
    got = []
    probe.create_subscription(MarkerArray, ifc.ATTITUDE_MARKERS_TOPIC, got.append,
                              ifc.COMMAND_QOS)
    want = robot_shapes(params, [0.0, 0.0, params.wheel_radius_m], quat, steering, spin)

    def drawn(msg):
        return len(msg.markers) == len(want) and all(
            np.allclose(np.concatenate(_pose_of(m)), np.concatenate([s.centre_m, s.quat_xyzw]),
                        atol=1e-9) for m, s in zip(msg.markers, want))
    # the first markers may come before the joint states reached the node: until they did
    graph.ros.spin_until(lambda: got and drawn(got[-1]), step=states)
    assert got, 'no attitude/markers while subscribed'
    msg = got[-1]
    assert len(msg.markers) == len(want)
    assert all(m.header.frame_id == 'odom' and m.ns == 'attitude' for m in msg.markers)
    for m, s in zip(msg.markers, want):
        position, orientation = _pose_of(m)
        assert np.allclose(position, s.centre_m, atol=1e-9), s.name
        assert np.allclose(orientation, s.quat_xyzw, atol=1e-9), s.name
    # the chassis and four wheels, each wheel where its steering puts it
    assert [s.name for s in want if s.part in ('chassis', 'wheel')] == \
        ['chassis'] + [f'{n}_wheel' for n in WHEEL_NAMES]
    # the IMU sample's stamp, not the node's clock
    assert graph.ns(msg.markers[0].header.stamp) <= graph.ns(graph.stamp(graph.k))


def test_parameters_are_declared_with_descriptions_ranges_and_defaults(graph):
    from agro_control.attitude_controller import PARAMS as CONTROL
    from agro_control.mode_manager import PARAMS as MANAGER
    graph.start(armed=False)
    for node, table in ((graph.manager, MANAGER), (graph.controller, CONTROL)):
        for name, spec in table.items():
            desc = node.describe_parameter(name)
            assert desc.description, name
            if spec.type == 'float':
                assert desc.floating_point_range, name
    assert graph.controller.get_parameter('kp_roll_nm_rad').value == 75.0
    assert graph.manager.get_parameter('mode_rate_hz').value == 20.0


@pytest.mark.parametrize('node,params,words', [
    ('controller', {'freefall_alpha_rad': 0.0}, 'freefall_alpha_rad'),
    ('controller', {'kp_roll': 1.0}, 'unknown parameter kp_roll'),
    ('manager', {'armed_on_start': True}, 'armed_on_start'),
    ('manager', {'imu_timeout': 0.001}, 'unknown parameter imu_timeout'),
    ('manager', {'imu_timeout_s': -1.0}, 'imu_timeout_s'),
    ('manager', {'driver_nodes': ['']}, 'driver_nodes'),
    ('manager', {'max_speed_m_s': float('nan')}, 'max_speed_m_s'),
])
def test_bad_parameters_are_refused_with_one_line(ros, node, params, words):
    from agro_control.attitude_controller import AttitudeController
    from agro_control.mode_manager import ModeManager
    from agro_common.param_spec import ParamError
    cls = AttitudeController if node == 'controller' else ModeManager
    with pytest.raises(ParamError) as err:
        cls(context=ros.context, parameter_overrides=ROBOT_FILE + [Parameter(k, value=v)
                                                      for k, v in params.items()])
    assert words in str(err.value) and '\n' not in str(err.value)


def test_armed_on_start_allowed_in_simulation(ros):
    from agro_control.mode_manager import ModeManager
    node = ros.add(ModeManager(context=ros.context, parameter_overrides=ROBOT_FILE + [
        Parameter('armed_on_start', value=True), Parameter('use_sim_time', value=True)]))
    assert node.machine.armed


def test_names_are_relative_so_a_namespace_separates_two_robots(ros):
    from agro_control.attitude_controller import AttitudeController
    from agro_control.mode_manager import ModeManager
    args = ['--ros-args', '-r', '__ns:=/agro2']
    ros.add(ModeManager(context=ros.context, cli_args=args, parameter_overrides=ROBOT_FILE))
    ros.add(AttitudeController(context=ros.context, cli_args=args,
                               parameter_overrides=ROBOT_FILE))
    probe = ros.probe()

    def names():
        return {n for n, _ in probe.get_topic_names_and_types()}
    assert ros.spin_until(lambda: '/agro2/wheels/command' in names())
    got = names()
    for topic in ('/agro2/imu/data', '/agro2/mode', '/agro2/mode_manager/setpoint',
                  '/agro2/steering/command', '/agro2/cmd_vel', '/diagnostics'):
        assert topic in got, topic
    assert '/wheels/command' not in got and '/mode' not in got
    services = {n for n, _ in probe.get_service_names_and_types()}
    assert '/agro2/arm' in services and '/arm' not in services
