"""servo_driver: four steering servos on a Pololu Maestro (compact protocol).

Each ``/steering/command`` angle becomes a Set Target (0x84) on its channel; angles whose
pulse falls outside [min_us, max_us] are clamped and logged; ``/steering/state`` carries
the angles actually commanded. The Maestro never answers Set Target, so writes run in the
executor thread; a lost port is reopened by a timer and the last targets are sent again.
On shutdown the pulses are turned off (target 0).
"""
from __future__ import annotations

import math
from typing import Any, Optional

from agro_control.interfaces import (COMMAND_QOS, SENSOR_QOS,
                                     STEERING_COMMAND_TOPIC, STEERING_STATE_TOPIC)
from agro_control.robot_model import WHEEL_NAMES
from agro_msgs.msg import SteeringCommand
from rclpy.node import Node
from sensor_msgs.msg import JointState

from agro_drivers import maestro_codec as codec, ros_common
from agro_drivers.serial_link import SerialLink
from agro_control.node_main import run_node

LOG_THROTTLE_S = 1.0
NUM_WHEELS = len(WHEEL_NAMES)
# Hitec HS-311 for comparison only (hardware.md 3): ~0.1 deg/us, i.e. 572.96 us/rad. No
# HS-1000SGT source was found; measure and set us_per_rad per wheel.
DEFAULT_US_PER_RAD = 180.0 / math.pi / 0.1


class ServoDriver(Node):
    """ROS side of the Maestro (no worker thread: Set Target has no reply)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('servo_driver', **kwargs)
        d = ros_common.declare
        port = d(self, 'port', '/dev/ttyACM0', 'Maestro Command Port (USB Dual Port mode)')
        baud = d(self, 'baud', 115200, 'baud rate in UART mode (max 200000; ignored on USB)',
                 int_range=(2000, 200000))
        self.channels = d(self, 'channels', [0, 1, 2, 3], 'Maestro channel per wheel '
                          '(front_right, front_left, rear_left, rear_right)', array_of=int)
        center_us = d(self, 'center_us', [1500.0] * NUM_WHEELS, 'pulse at steering angle 0, '
                      'per wheel [us]', array_of=float)
        us_per_rad = d(self, 'us_per_rad', [DEFAULT_US_PER_RAD] * NUM_WHEELS,
                       'pulse change per steering angle, per wheel, sign included [us/rad]',
                       array_of=float)
        # Uncertain: HS-1000SGT pulse range unknown (hardware.md 3); the Maestro's own
        # channel limits (default 992-2000 us) must be widened to match.
        min_us = d(self, 'min_us', 900.0, 'shortest pulse allowed [us]',
                   float_range=(1.0, 4000.0))
        max_us = d(self, 'max_us', 2100.0, 'longest pulse allowed [us]',
                   float_range=(1.0, 4000.0))
        reconnect_s = d(self, 'reconnect_period_s', 0.2, 'try to reopen a lost port this '
                        'often [s]', float_range=(0.01, 60.0))
        diag_period_s = d(self, 'diagnostics_period_s', 1.0, 'diagnostics period [s]',
                          float_range=(0.01, 60.0))
        for name, values in (('channels', self.channels), ('center_us', center_us),
                             ('us_per_rad', us_per_rad)):
            ros_common.check_length(name, values, NUM_WHEELS)
        if len(set(self.channels)) != NUM_WHEELS or not all(
                0 <= c <= codec.MAX_CHANNEL for c in self.channels):
            raise ValueError(f'channels must be {NUM_WHEELS} different Maestro channels '
                             f'0..{codec.MAX_CHANNEL}, got {self.channels}')
        self.calibration = [codec.ServoCalibration(c, k, min_us, max_us)
                            for c, k in zip(center_us, us_per_rad)]
        self._targets: Optional[list[int]] = None
        self._generation_sent = 0
        self.commands = 0
        self.clamped = 0
        self.rejected = 0

        self.link = SerialLink(port, baud, self.get_logger(), name='servo_driver')
        self.link.poll_open()
        self.state_pub = self.create_publisher(JointState, STEERING_STATE_TOPIC, SENSOR_QOS)
        self.create_subscription(SteeringCommand, STEERING_COMMAND_TOPIC, self._on_command,
                                 COMMAND_QOS)
        self.create_timer(reconnect_s, self._keep_link)
        self.diagnostics = ros_common.LinkDiagnostics(self, self.link, 'maestro',
                                                      self._diagnostics, diag_period_s)

    def _on_command(self, msg: SteeringCommand) -> None:
        self.commands += 1
        targets = list(self._targets) if self._targets else [codec.PULSES_OFF] * NUM_WHEELS
        angles: list[float] = []
        for i, (angle, cal) in enumerate(zip(msg.angle, self.calibration)):
            try:
                pulse_us, clamped = cal.pulse_us(float(angle))
            except ValueError:
                self.rejected += 1
                self.get_logger().error(f'{WHEEL_NAMES[i]}: steering angle {angle} rejected; '
                                        'holding the last target',
                                        throttle_duration_sec=LOG_THROTTLE_S)
                angles.append(cal.angle_rad(targets[i] / codec.QUARTER_US_PER_US)
                              if targets[i] else math.nan)
                continue
            if clamped:
                self.clamped += 1
                self.get_logger().warning(
                    f'{WHEEL_NAMES[i]}: steering angle {angle:.3f} rad needs a pulse outside '
                    f'[{cal.min_us:g}, {cal.max_us:g}] us: clamped to '
                    f'{cal.angle_rad(pulse_us):.3f} rad', throttle_duration_sec=LOG_THROTTLE_S)
            targets[i] = codec.us_to_quarter_us(pulse_us)
            angles.append(cal.angle_rad(pulse_us))
        self._targets = targets
        self._send(targets)
        state = JointState()
        state.header.stamp = self.get_clock().now().to_msg()
        state.name = list(WHEEL_NAMES)
        state.position = angles
        self.state_pub.publish(state)

    def _send(self, targets: list[int]) -> bool:
        # a wheel never commanded (target 0 = pulses off) is left off
        data = b''.join(codec.set_target(ch, t) for ch, t in zip(self.channels, targets)
                        if t != codec.PULSES_OFF)
        if not data:
            return True
        ok = self.link.write(data)
        if ok:
            self._generation_sent = self.link.generation
        return ok

    def _keep_link(self) -> None:
        """Reopen a lost port and send the last targets again."""
        if not self.link.is_open:
            self.link.poll_open()
        if (self.link.is_open and self._targets is not None
                and self._generation_sent != self.link.generation):
            self.get_logger().info('servo_driver: port back, last steering targets sent again')
            self._send(self._targets)

    def _diagnostics(self) -> tuple[bytes, str, dict[str, Any]]:
        level, message = ros_common.OK, 'running'
        values = {'commands': self.commands,
                  'clamped': self.clamped, 'rejected': self.rejected,
                  'targets_quarter_us': self._targets}
        return level, message, values

    def destroy_node(self) -> None:
        """Turn the pulses off (target 0) on the four channels, then close the port."""
        off = b''.join(codec.set_target(ch, codec.PULSES_OFF) for ch in self.channels)
        if self.link.is_open:
            self.link.write(off)
        self.link.close()
        super().destroy_node()


def main(args: Optional[list[str]] = None) -> None:
    """Entry point of ``servo_driver``."""
    run_node(ServoDriver, args)


if __name__ == '__main__':
    main()
