"""Both nodes in one process on a private context, driven by a probe publishing IMU samples
(stamped, zero specific force for a fall) and recording every command."""
from __future__ import annotations

import math

import pytest
from rclpy.parameter import Parameter

from agro_control import interfaces as ifc
from agro_control.robot_model import STANDARD_GRAVITY_M_S2 as G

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
                                                       ifc.COMMAND_QOS)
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

    def start(self, armed=True, manager=(), controller=(), imu_timeout_s=SLOW_IMU_TIMEOUT_S):
        # the probe's IMU stream is not real-time on a loaded machine: tests that are not
        # about the watchdog give it room (imu_timeout_s=None keeps the file's default)
        ctx = self.ros.context
        timeout = [] if imu_timeout_s is None else [Parameter('imu_timeout_s',
                                                              value=imu_timeout_s)]
        self.manager = self.ros.add(self.manager_cls(context=ctx, parameter_overrides=[
            Parameter('armed_on_start', value=armed), *timeout, *manager]))
        self.controller = self.ros.add(self.controller_cls(context=ctx, parameter_overrides=[
            *controller]))
        # discovery: wait until the nodes see the probe's IMU publisher
        assert self.ros.spin_until(lambda: self.imu_pub.get_subscription_count() >= 2
                                   and self.modes)

    def stamp(self, k):
        from builtin_interfaces.msg import Time
        ns = 1_000_000_000 + k * DT_NS
        return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    def sample(self, force_z=G, quat=(0.0, 0.0, 0.0, 1.0), rate=(0.0, 0.0, 0.0)):
        """Publish one sample and spin until both commands stamped with it arrived (or a
        short deadline, for samples nobody should answer)."""
        msg = self.Imu()
        self.k += 1
        msg.header.stamp = self.stamp(self.k)
        msg.header.frame_id = ifc.IMU_FRAME
        msg.linear_acceleration.z = force_z
        msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w = quat
        msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = rate
        self.imu_pub.publish(msg)
        key = self.ns(msg.header.stamp)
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

    def fall(self, n):
        return [self.sample(force_z=0.0, quat=(math.sin(0.1), 0.0, 0.0, math.cos(0.1)))
                for _ in range(n)]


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
    # torque from the controller from the entry sample up to the impact sample ...
    for key in air + [impact]:
        cmd = graph.answers(key, graph.wheels)[0]
        if key >= entry_ns:
            assert cmd.mode == WheelCommand.MODE_TORQUE
    # ... which levels the 11.5 deg roll: negative roll torque, alpha = 45 deg steering
    first = graph.answers(entry_ns, graph.steering)[0]
    assert list(first.angle) == pytest.approx([math.pi / 4, -math.pi / 4] * 2)
    assert graph.states and graph.states[0].commanded_torque.x < 0
    # landing: the mode manager brakes the wheels
    for key in after:
        cmd = graph.answers(key, graph.wheels)[0]
        assert cmd.mode == WheelCommand.MODE_VELOCITY and list(cmd.setpoint) == [0.0] * 4


def test_cmd_vel_ignored_in_freefall(graph, mode_defaults):
    from agro_msgs.msg import WheelCommand
    graph.start(armed=True)
    twist = graph.Twist()
    twist.linear.x = 1.0
    graph.cmd_vel_pub.publish(twist)
    graph.ros.spin_for(0.1)
    driving = graph.sample()
    assert graph.answers(driving, graph.wheels)[0].setpoint[0] > 0   # teleop on the ground
    air = graph.fall(samples_until_freefall(graph, mode_defaults) + 5)
    for _ in range(5):
        graph.cmd_vel_pub.publish(twist)
        air += graph.fall(1)
    for key in air:
        for cmd in graph.answers(key, graph.wheels):
            # in the air only torque commands or the last ground answers before detection
            assert cmd.mode == WheelCommand.MODE_TORQUE or key < air[
                samples_until_freefall(graph, mode_defaults) - 1]
    # after landing and settling, the old command does not drive off
    graph.sample(force_z=5 * G)
    settled = [graph.sample() for _ in range(int(mode_defaults['settle_time_s'] * 1e9
                                                     / DT_NS) + 5)]
    last = graph.answers(settled[-1], graph.wheels)[0]
    assert last.mode == WheelCommand.MODE_VELOCITY and list(last.setpoint) == [0.0] * 4


def test_unarmed_robot_publishes_zero_torque_and_does_not_fly(graph, mode_defaults):
    from agro_msgs.msg import Mode, WheelCommand
    graph.start(armed=False)
    twist = graph.Twist()
    twist.linear.x = 2.0
    graph.cmd_vel_pub.publish(twist)
    keys = [graph.sample() for _ in range(3)] + graph.fall(
        samples_until_freefall(graph, mode_defaults) + 5)
    for key in keys:
        (cmd,) = graph.answers(key, graph.wheels)
        assert cmd.mode == WheelCommand.MODE_TORQUE and list(cmd.setpoint) == [0.0] * 4
    assert all(m.state == Mode.GROUND and not m.armed for m in graph.modes)
    assert not graph.states   # the controller never ran


def test_imu_silence_drops_torque_to_zero(graph, mode_defaults):
    import time
    from agro_msgs.msg import Mode, WheelCommand
    timeout_s = 0.2   # long enough for a non-real-time probe, short enough to time
    graph.start(armed=True, imu_timeout_s=timeout_s)
    graph.sample()
    graph.fall(samples_until_freefall(graph, mode_defaults) + 3)
    assert graph.controller.owner
    n_before = len(graph.wheels)
    silent_since = time.monotonic()
    assert graph.ros.spin_until(lambda: graph.modes[-1].state == Mode.FAULT, timeout_s=2.0)
    caught_after_s = time.monotonic() - silent_since
    assert timeout_s <= caught_after_s + 0.03   # not before the timeout (with spin slack)
    fault_cmds = graph.wheels[n_before:]
    assert fault_cmds, 'no zero-torque command at the fault'
    assert fault_cmds[-1].mode == WheelCommand.MODE_TORQUE
    assert list(fault_cmds[-1].setpoint) == [0.0] * 4
    assert 'IMU' in graph.modes[-1].reason
    assert graph.ros.spin_until(lambda: not graph.controller.owner, timeout_s=1.0)
    # the file's default catches a silence well within 50 ms (timeout + watchdog period)
    assert mode_defaults['imu_timeout_s'] + mode_defaults['watchdog_period_s'] <= 0.05


def test_arm_service_and_rearm_after_fault(graph):
    from agro_msgs.msg import Mode
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from std_srvs.srv import SetBool
    graph.start(armed=False)
    graph.sample()
    client = graph.probe.create_client(SetBool, ifc.ARM_SERVICE)
    assert client.wait_for_service(timeout_sec=2.0)

    def call(value):
        future = client.call_async(SetBool.Request(data=value))
        graph.ros.spin_until(future.done, timeout_s=2.0, step=graph.sample)
        return future.result()

    assert call(True).success
    assert graph.ros.spin_until(lambda: graph.modes[-1].armed, step=graph.sample)
    diag_pub = graph.probe.create_publisher(DiagnosticArray, ifc.DIAGNOSTICS_TOPIC,
                                            ifc.COMMAND_QOS)
    ok = DiagnosticArray(status=[DiagnosticStatus(level=DiagnosticStatus.WARN,
                                                  name='agro_drivers: odrive_node')])
    diag_pub.publish(ok)
    for _ in range(10):
        graph.sample()   # the IMU keeps talking: a silence would be a fault of its own
    assert graph.modes[-1].state == Mode.GROUND
    bad = DiagnosticArray(status=[DiagnosticStatus(level=DiagnosticStatus.ERROR,
                                                   name='agro_drivers: odrive_node',
                                                   message='axis error')])
    assert graph.ros.spin_until(lambda: graph.modes[-1].state == Mode.FAULT,
                                step=lambda: (diag_pub.publish(bad), graph.sample()))
    assert not graph.modes[-1].armed and 'axis error' in graph.modes[-1].reason
    assert call(True).success
    assert graph.ros.spin_until(lambda: graph.modes[-1].state == Mode.GROUND
                                and graph.modes[-1].armed, step=graph.sample)
    assert call(False).success
    assert graph.ros.spin_until(lambda: not graph.modes[-1].armed, step=graph.sample)


def test_controller_off_still_owns_with_zero_torque(graph, mode_defaults):
    from agro_msgs.msg import WheelCommand
    graph.start(armed=True, controller=[Parameter('enabled', value=False)])
    air = graph.fall(samples_until_freefall(graph, mode_defaults) + 5)
    last = graph.answers(air[-1], graph.wheels)
    assert len(last) == 1 and last[0].mode == WheelCommand.MODE_TORQUE
    assert list(last[0].setpoint) == [0.0] * 4
    steer = graph.answers(air[-1], graph.steering)[0]
    assert list(steer.angle) == pytest.approx([math.pi / 4, -math.pi / 4] * 2)


def test_parameters_are_declared_with_descriptions(graph):
    graph.start(armed=False)
    for node, name in ((graph.manager, 'freefall_debounce_s'),
                       (graph.controller, 'kp_roll_nm_rad')):
        desc = node.describe_parameter(name)
        assert desc.description and desc.floating_point_range
    assert graph.controller.get_parameter('kp_roll_nm_rad').value == 75.0
