"""Mode manager node: freefall detection, landing, teleop on the ground, arming and faults.

Subscribes ``/imu/data``, ``/cmd_vel``, ``/diagnostics``, ``/steering/state`` and
``/steering/command``; publishes ``/mode`` (transient local, on every change and at
``mode_rate_hz``) and, whenever it owns the actuators, ``/wheels/command`` and
``/steering/command``; serves ``/arm`` (std_srvs/SetBool). The logic is
:class:`agro_control.mode_machine.ModeMachine` and :class:`agro_control.ground_drive.GroundDrive`.

One writer for the actuators
----------------------------
``/mode`` is the ownership token, and ownership is decided per IMU sample by its stamp, so
both nodes reach the same answer for every sample whatever order their callbacks run in.
Let ``k`` be the sample at which the mode manager enters FREEFALL and ``k'`` the sample (or,
for asynchronous exits, the node-clock time) at which it leaves it. ``/mode`` carries the
stamp of the sample (or time) of the transition, also in its steady republication.

- Samples before ``k`` and after ``k'``: the mode manager answers each with exactly one
  wheel and one steering command stamped with the sample's stamp (GROUND: ground drive in
  MODE_VELOCITY; LANDING: wheel velocity 0 with the freefall steering held; FAULT or
  disarmed: zero torque in MODE_TORQUE, steering held).
- Entering FREEFALL at ``k``: the mode manager publishes ``/mode`` (stamp ``k``) and no
  commands for ``k``. The attitude controller answers every sample with stamp >= ``k``: on
  receiving the ``/mode`` it at once answers the samples >= ``k`` it already holds (in
  lockstep that is ``k`` itself), and then every later sample as it arrives; it tracks the
  last stamp it answered, so ``k`` is answered exactly once whether ``k`` reached it before
  or after the ``/mode``. Nobody else answers ``k``, so the change takes effect within one
  IMU period.
- Leaving FREEFALL at ``k'`` (impact): the mode manager publishes ``/mode`` (stamp ``k'``)
  and starts answering with the sample after ``k'``; the controller answers samples up to
  and including ``k'`` (``k'`` even if the ``/mode`` reached it first) and none after. The
  hand-back therefore also takes effect within one IMU period. (Handing back *at* ``k'``,
  as a first draft had it, cannot be made exact: the controller answers ``k'`` before it can
  know that ``k'`` is the impact sample; in one executor that double answer happens every
  time.) Asynchronous exits (disarm, driver fault, IMU timeout) use the node-clock time of
  the transition as ``k'``; on them the mode manager also publishes zero-torque commands at
  once, stamped with that time.

The remaining race is outside the lockstep simulator: with nodes in separate processes and
a free-running IMU, the controller can receive sample ``k'+1`` before the ``/mode`` stamped
``k'`` and answer it too. That needs the mode manager to fall a whole IMU period behind;
the two commands then agree on zero-ish torque after an impact and the next sample is
clean. In the lockstep simulator with all nodes in one executor it cannot happen: sample
``k'+1`` is published only after ``k'`` was answered, by which time the ``/mode`` stamped
``k'`` is already waiting in the controller's queue and is taken before the new sample.
"""
from __future__ import annotations

import math
from typing import Optional

from agro_msgs.msg import Mode, SteeringCommand, WheelCommand
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Twist
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState
from std_srvs.srv import SetBool

from agro_control import interfaces as ifc
from agro_control.ground_drive import GroundDrive, GroundDriveConfig, ModeCommander
from agro_control.mode_machine import ModeConfig, ModeMachine, ModeState, Transition
from agro_control.msg_conv import JointReader, stamp_ns, stamp_s, steering_command, wheel_command
from agro_control.ros_params import ParamSpec, declare_node_parameters, declare_robot_parameters
from agro_control.node_main import run_node

PARAMS = {
    'freefall_threshold_m_s2': ParamSpec('|specific force| below this counts as falling '
                                         '[m/s^2]', 0.0, 9.0),
    'freefall_debounce_s': ParamSpec('|f| below the threshold this long -> FREEFALL [s]',
                                     0.0, 1.0),
    'impact_threshold_m_s2': ParamSpec('|f| above this in FREEFALL = impact [m/s^2]',
                                       0.0, 500.0),
    'contact_threshold_m_s2': ParamSpec('|f| above this ... [m/s^2]', 0.0, 500.0),
    'contact_debounce_s': ParamSpec('... this long in FREEFALL = ground contact [s]', 0.0, 1.0),
    'settle_rate_rad_s': ParamSpec('LANDING -> GROUND once |body rate| stays below this '
                                   '[rad/s]', 0.0, 100.0),
    'settle_accel_tolerance_m_s2': ParamSpec('... and ||f| - g| below this [m/s^2]',
                                             0.0, 100.0),
    'settle_time_s': ParamSpec('... for this long [s]', 0.0, 10.0),
    'imu_timeout_s': ParamSpec('IMU silent this long while armed -> FAULT [s]', 0.001, 10.0),
    'watchdog_period_s': ParamSpec('IMU watchdog timer period, node clock [s]', 0.001, 1.0),
    'cmd_vel_timeout_s': ParamSpec('no /cmd_vel this long -> stop [s]', 0.001, 100.0),
    'max_speed_m_s': ParamSpec('teleop wheel ground-speed limit [m/s]', 0.001, 100.0),
    'steering_slowdown_rad': ParamSpec('wheels stop while steering is this far from its '
                                       'target [rad]', 0.001, math.pi),
    'armed_on_start': ParamSpec('start armed (simulation only)'),
    'mode_rate_hz': ParamSpec('steady /mode republish rate [Hz]', 0.01, 100.0),
    'driver_status_prefixes': ParamSpec('/diagnostics status names (prefixes) of drivers: '
                                        'ERROR = driver fault'),
    'driver_hardware_ids': ParamSpec('/diagnostics hardware_ids of drivers: ERROR = fault'),
}


def _level(value) -> int:
    """A DiagnosticStatus level (bytes in rclpy) as an int."""
    return value[0] if isinstance(value, (bytes, bytearray)) else int(value)


class ModeManager(Node):
    """The mode manager (node name ``mode_manager``). ``kwargs`` go to ``Node``."""

    def __init__(self, **kwargs) -> None:
        super().__init__('mode_manager', **kwargs)
        self.robot = declare_robot_parameters(self)
        p = declare_node_parameters(self, 'mode_manager.yaml', 'mode_manager', PARAMS)
        self.p = p
        self.machine = ModeMachine(ModeConfig.from_mapping(p), armed=bool(p['armed_on_start']))
        self.commands = ModeCommander(GroundDrive(self.robot, GroundDriveConfig.from_mapping(p)))
        self._driver_prefixes = tuple(s for s in p['driver_status_prefixes'] if s)
        self._driver_ids = frozenset(s for s in p['driver_hardware_ids'] if s)

        self._last_imu_rx_ns: Optional[int] = None       # node clock
        self._resume_after_ns = -1                         # answer samples with stamp > this
        self._mode_stamp = self.get_clock().now().to_msg()
        self._steering_reader = JointReader()

        self.mode_pub = self.create_publisher(Mode, ifc.MODE_TOPIC, ifc.LATCHED_QOS)
        self.wheel_pub = self.create_publisher(WheelCommand, ifc.WHEEL_COMMAND_TOPIC,
                                               ifc.COMMAND_QOS)
        self.steering_pub = self.create_publisher(SteeringCommand, ifc.STEERING_COMMAND_TOPIC,
                                                  ifc.COMMAND_QOS)
        self.create_subscription(Imu, ifc.IMU_TOPIC, self._on_imu, ifc.SENSOR_QOS)
        self.create_subscription(Twist, ifc.CMD_VEL_TOPIC, self._on_cmd_vel, ifc.COMMAND_QOS)
        self.create_subscription(DiagnosticArray, ifc.DIAGNOSTICS_TOPIC, self._on_diagnostics,
                                 ifc.COMMAND_QOS)
        self.create_subscription(JointState, ifc.STEERING_STATE_TOPIC, self._on_steering_state,
                                 ifc.SENSOR_QOS)
        self.create_subscription(SteeringCommand, ifc.STEERING_COMMAND_TOPIC,
                                 self._on_steering_command, ifc.COMMAND_QOS)
        self.create_service(SetBool, ifc.ARM_SERVICE, self._on_arm)
        self.create_timer(float(p['watchdog_period_s']), self._on_watchdog)
        self.create_timer(1.0 / float(p['mode_rate_hz']), self._publish_mode)
        self._publish_mode()

    # -- helpers -------------------------------------------------------------------------
    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _imu_silence_s(self) -> float:
        if self._last_imu_rx_ns is None:
            return math.inf
        return (self.get_clock().now().nanoseconds - self._last_imu_rx_ns) * 1e-9

    def _publish_mode(self) -> None:
        msg = Mode()
        msg.header.stamp = self._mode_stamp
        msg.header.frame_id = ifc.BASE_FRAME
        msg.state = int(self.machine.state)
        msg.armed = self.machine.armed
        msg.reason = self.machine.reason
        self.mode_pub.publish(msg)

    def _apply(self, tr: Transition, stamp) -> None:
        """Side effects of a transition, then /mode (stamped ``stamp``)."""
        self._mode_stamp = stamp
        self.commands.on_transition(tr.previous, tr.state, tr.armed)
        text = f'{tr.previous.name} -> {tr.state.name} (armed={tr.armed}): {tr.reason}'
        if tr.state == ModeState.FAULT:
            self.get_logger().warning(text)
        else:
            self.get_logger().info(text)
        self._publish_mode()

    def _publish_commands(self, stamp) -> None:
        """This node's answer for one sample (or an unscheduled zero-torque command)."""
        m = self.machine
        cmd = self.commands.command(m.state, m.armed, self._now_s())
        self.wheel_pub.publish(wheel_command(stamp, int(cmd.wheel_mode), cmd.wheel_setpoint))
        self.steering_pub.publish(steering_command(stamp, cmd.steering_rad))

    def _async_transition(self, tr: Optional[Transition]) -> None:
        """A transition not caused by an IMU sample: stamp it with the node clock; the
        controller answers samples up to that time, this node those after it."""
        if tr is None:
            return
        now = self.get_clock().now()
        was_freefall = tr.previous == ModeState.FREEFALL
        if was_freefall:
            self._resume_after_ns = now.nanoseconds
        self._apply(tr, now.to_msg())
        if was_freefall or not tr.armed:
            self._publish_commands(now.to_msg())   # stop at once, not at the next sample

    # -- callbacks -----------------------------------------------------------------------
    def _on_imu(self, msg: Imu) -> None:
        self._last_imu_rx_ns = self.get_clock().now().nanoseconds
        a, w = msg.linear_acceleration, msg.angular_velocity
        previous = self.machine.state
        tr = self.machine.update(stamp_s(msg.header.stamp), (a.x, a.y, a.z), (w.x, w.y, w.z))
        ns = stamp_ns(msg.header.stamp)
        if tr is not None:
            if previous == ModeState.FREEFALL:
                self._resume_after_ns = ns   # the controller answers this sample
            self._apply(tr, msg.header.stamp)
        if self.machine.state != ModeState.FREEFALL and ns > self._resume_after_ns:
            self._publish_commands(msg.header.stamp)

    def _on_cmd_vel(self, msg: Twist) -> None:
        if self.machine.state == ModeState.GROUND:   # ignored in the air and landing
            self.commands.drive.set_cmd_vel(self._now_s(), msg.linear.x, msg.linear.y,
                                            msg.angular.z)

    def _on_steering_state(self, msg: JointState) -> None:
        angles = self._steering_reader.read(msg.name, msg.position)
        if angles is not None:
            self.commands.measured_steering_rad = angles

    def _on_steering_command(self, msg: SteeringCommand) -> None:
        if self.machine.state == ModeState.FREEFALL:   # the controller's freefall steering
            self.commands.steering_commanded(msg.angle)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if _level(status.level) != _level(DiagnosticStatus.ERROR):
                continue
            if status.name.startswith(self._driver_prefixes) or \
                    status.hardware_id in self._driver_ids:
                self._async_transition(self.machine.driver_fault(
                    self._now_s(), f'{status.name}: {status.message}'))

    def _on_watchdog(self) -> None:
        if self._last_imu_rx_ns is None:
            return   # the watchdog starts with the first sample
        self._async_transition(self.machine.check_imu_timeout(self._now_s(),
                                                              self._imu_silence_s()))

    def _on_arm(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        if request.data:
            ok, message, tr = self.machine.arm(self._now_s(), self._imu_silence_s())
        else:
            tr = self.machine.disarm(self._now_s())
            ok, message = True, 'disarmed' if tr is not None else 'already disarmed'
        self._async_transition(tr)
        response.success, response.message = ok, message
        return response


def main(args=None) -> None:
    """Entry point ``mode_manager``."""
    run_node(ModeManager, args)


if __name__ == '__main__':
    main()
