"""odrive_driver: one ODrive v3.6 board (two hub motors) over the 0.5.x ASCII protocol.

Subscribes ``/wheels/command`` (its two wheels of the four, by name), publishes
``/wheels/state`` and diagnostics. A worker thread (:class:`OdriveDevice`, plain Python)
owns the port: it initialises the board on every (re)connect (watchdog, closed loop),
sends setpoints as soon as they arrive, feeds the watchdog when commands pause, polls
``f <axis>`` at ``feedback_rate_hz`` and reads the error words every
``error_check_period_s``; any error puts both axes in a safe state (zero torque, IDLE).
"""
from __future__ import annotations

from typing import Any, Optional

from agro_control.interfaces import (COMMAND_QOS, SENSOR_QOS,
                                     WHEEL_COMMAND_TOPIC, WHEEL_STATE_TOPIC)
from agro_control.robot_model import WHEEL_NAMES
from agro_control.ros_params import declare_robot_parameters
from agro_msgs.msg import WheelCommand
from rclpy.node import Node
from sensor_msgs.msg import JointState

from agro_drivers import odrive_codec as codec, ros_common
from agro_drivers.serial_link import SerialLink, StoppableThread
from agro_control.node_main import run_node
from agro_drivers.odrive_device import (LOG_THROTTLE_S, QUEUE_MAX, AXES, OdriveConfig,
                                        AxisFeedback, OdriveDevice)


class OdriveDriver(Node):
    """ROS side of one ODrive board."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(kwargs.pop('node_name', 'odrive_driver'), **kwargs)
        d = ros_common.declare
        port = d(self, 'port', '/dev/ttyACM0', 'serial device of the ODrive (USB CDC or UART)')
        baud = d(self, 'baud', 115200, 'baud rate (UART_A default 115200; ignored on USB)',
                 int_range=(9600, 2000000))
        self.wheels = d(self, 'wheels', ['front_right', 'front_left'],
                        'wheel names driven by axis 0 and axis 1', array_of=str)
        self.directions = d(self, 'directions', [1, -1], 'motor sign per axis (+1/-1): '
                            'motor turns = direction * wheel turns (drive-forward)',
                            array_of=int)
        # the clamps are the motor's own limits, from the robot parameter file
        robot = declare_robot_parameters(self)
        self.torque_limit_nm = robot.motor_torque_limit_nm
        self.velocity_limit_rad_s = robot.motor_no_load_speed_rad_s
        watchdog_s = d(self, 'watchdog_timeout_s', 0.2, 'ODrive watchdog: the board stops '
                       'if not fed this long [s]', float_range=(0.01, 10.0))
        feedback_hz = d(self, 'feedback_rate_hz', 100.0, '/wheels/state poll rate [Hz]',
                        float_range=(0.1, 1000.0))
        error_period_s = d(self, 'error_check_period_s', 0.5, 'read the error words this '
                           'often [s]', float_range=(0.01, 60.0))
        reply_timeout_s = d(self, 'reply_timeout_s', 0.05, 'wait for one ASCII reply [s]',
                            float_range=(0.001, 5.0))
        command_timeout_s = d(self, 'command_timeout_s', 0.5, 'no /wheels/command this long: '
                              'zero torque (the watchdog is still fed) [s]',
                              float_range=(0.01, 60.0))
        diag_period_s = d(self, 'diagnostics_period_s', 1.0, 'diagnostics period [s]',
                          float_range=(0.01, 60.0))
        ros_common.check_length('wheels', self.wheels, codec.NUM_AXES)
        ros_common.check_length('directions', self.directions, codec.NUM_AXES)
        for name in self.wheels:
            if name not in WHEEL_NAMES:
                raise ValueError(f'unknown wheel {name!r}; expected one of {WHEEL_NAMES}')
        if len(set(self.wheels)) != codec.NUM_AXES:
            raise ValueError(f'wheels must be two different names, got {self.wheels}')
        if any(s not in (1, -1) for s in self.directions):
            raise ValueError(f'directions must be +1 or -1, got {self.directions}')
        self._index = [WHEEL_NAMES.index(w) for w in self.wheels]
        self._effort_nm = [0.0] * codec.NUM_AXES
        self.clamped = 0
        self.rejected = 0

        self.state_pub = self.create_publisher(JointState, WHEEL_STATE_TOPIC, SENSOR_QOS)
        self.create_subscription(WheelCommand, WHEEL_COMMAND_TOPIC, self._on_command,
                                 COMMAND_QOS)
        self._handoff = ros_common.WorkerHandoff(self, self._publish_feedback, QUEUE_MAX)
        self.link = SerialLink(port, baud, self.get_logger(), name=self.get_name())
        config = OdriveConfig(watchdog_s, 1.0 / feedback_hz, error_period_s, reply_timeout_s,
                              command_timeout_s)
        self.device = OdriveDevice(self.link, config, self.get_logger(),
                                   lambda: self.get_clock().now(),
                                   lambda stamp, feedback: self._handoff.put((stamp, feedback)))
        self.diagnostics = ros_common.LinkDiagnostics(self, self.link, 'odrive',
                                                      self._diagnostics, diag_period_s)
        self._thread = StoppableThread(f'{self.get_name()}_io', self.device.step,
                                       self.get_logger())
        self._thread.start()

    def _on_command(self, msg: WheelCommand) -> None:
        if msg.mode not in (WheelCommand.MODE_TORQUE, WheelCommand.MODE_VELOCITY):
            self.get_logger().error(f'wheel command mode {msg.mode} unknown: zero torque',
                                    throttle_duration_sec=LOG_THROTTLE_S)
            self.rejected += 1
            self._effort_nm = [0.0] * codec.NUM_AXES
            self.device.submit([codec.torque_command(a, 0.0) for a in AXES])
            return
        velocity = msg.mode == WheelCommand.MODE_VELOCITY
        lines = []
        for axis, idx in enumerate(self._index):
            sp = codec.make_setpoint(axis, velocity, float(msg.setpoint[idx]),
                                     self.directions[axis], self.torque_limit_nm,
                                     self.velocity_limit_rad_s)
            if sp.rejected:
                self.rejected += 1
                self.get_logger().error(
                    f'{WHEEL_NAMES[idx]}: setpoint {msg.setpoint[idx]} rejected: zero torque',
                    throttle_duration_sec=LOG_THROTTLE_S)
            elif sp.clamped:
                self.clamped += 1
                unit = 'rad/s' if velocity else 'N m'
                limit = self.velocity_limit_rad_s if velocity else self.torque_limit_nm
                self.get_logger().warning(
                    f'{WHEEL_NAMES[idx]}: setpoint {msg.setpoint[idx]:.3f} {unit} clamped to '
                    f'+-{limit:g}', throttle_duration_sec=LOG_THROTTLE_S)
            self._effort_nm[axis] = sp.torque_nm
            lines.append(sp.line)
        self.device.submit(lines)

    def _publish_feedback(self, item: tuple[Any, list[AxisFeedback]]) -> None:
        stamp, feedback = item
        msg = JointState()
        msg.header.stamp = stamp.to_msg()
        msg.name = list(self.wheels)
        msg.position = [codec.turns_to_rad(f.position_turns) * s
                        for f, s in zip(feedback, self.directions)]
        msg.velocity = [codec.turns_to_rad(f.velocity_turns_s) * s
                        for f, s in zip(feedback, self.directions)]
        msg.effort = [0.0 if self.device.fault else e for e in self._effort_nm]
        self.state_pub.publish(msg)

    def _diagnostics(self) -> tuple[bytes, str, dict[str, Any]]:
        dev = self.device
        if dev.fault:
            level, message = ros_common.ERROR, f'axis error: {dev.fault_reason}'
        elif dev.reply_timeouts and dev.polls == 0:
            level, message = ros_common.WARN, 'board not answering'
        else:
            level, message = ros_common.OK, 'running'
        values: dict[str, Any] = {
            'queue_dropped': self._handoff.dropped,
            'wheels': ','.join(self.wheels),
            'fault': dev.fault, 'polls': dev.polls, 'setpoints_sent': dev.sent_setpoints,
            'watchdog_feeds': dev.watchdog_feeds, 'reply_timeouts': dev.reply_timeouts,
            'bad_replies': dev.bad_replies, 'device_messages': dev.device_messages,
            'clamped': self.clamped, 'rejected': self.rejected,
        }
        values.update({k: f'0x{v:X}' for k, v in dev.error_words.items()})
        return level, message, values

    def destroy_node(self) -> None:
        """Stop the worker, then zero torque and request IDLE."""
        self._thread.stop_event.set()
        self.device.stop_wait()
        self._thread.stop()
        self.device.shutdown()
        self.link.close()
        super().destroy_node()


def main(args: Optional[list[str]] = None) -> None:
    """Entry point of ``odrive_driver`` (run one per board, e.g. as odrive_front)."""
    run_node(OdriveDriver, args)


if __name__ == '__main__':
    main()
