"""rc_bridge: a FrSky SBUS receiver -> /cmd_vel and the mode manager's arm service.

A worker thread reads the port (100000 baud 8E2; the signal inversion is the hardware's
job) and hands frames to the node through a queue and a guard condition. Sticks become a
Twist (per-axis scale, deadband); an arm switch arms on an off->on change and disarms on
on->off. On failsafe, lost frames or no frames for ``timeout_s``: zero Twist and disarm;
after that the switch must go off and on again to re-arm. The arm service is called
asynchronously; a disarm that fails is retried.
"""
from __future__ import annotations

import time
from typing import Any, Optional

from agro_control.interfaces import ARM_SERVICE, CMD_VEL_TOPIC, COMMAND_QOS
from geometry_msgs.msg import Twist
from rclpy.node import Node
import serial
from std_srvs.srv import SetBool

from agro_drivers import ros_common, sbus_codec as codec
from agro_drivers.serial_link import SerialLink, StoppableThread
from agro_control.node_main import run_node

LOG_THROTTLE_S = 2.0
QUEUE_MAX = 200
NUM_MAPPED = 4                      # linear.x, linear.y, angular.z, arm switch
NUM_AXES = 3
UNUSED_CHANNEL = -1
# Fallback when the tty refuses 100000 baud 8E2 (no BOTHER): on a pty or an adapter that
# ignores the rate this is harmless; on a real UART it means no frames (warned).
FALLBACK_SETTINGS = {'baudrate': 115200}


class RcBridge(Node):
    """ROS side of the SBUS receiver."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('rc_bridge', **kwargs)
        d = ros_common.declare
        port = d(self, 'port', '/dev/ttyAMA0', 'serial device of the (inverted) SBUS line')
        baud = d(self, 'baud', codec.BAUD, 'SBUS baud rate (100000, 8E2)',
                 int_range=(1200, 1000000))
        self.channels = d(self, 'channels', [1, 0, 3, 4], 'SBUS channel (0-based) for '
                          'linear.x, linear.y, angular.z and the arm switch; -1 = unused',
                          array_of=int)
        self.scales = d(self, 'scales', [2.0, -1.0, -2.0], 'full-stick value of linear.x '
                        '[m/s], linear.y [m/s], angular.z [rad/s]; the sign maps stick '
                        'direction (right stick right = -y)', array_of=float)
        self.center = d(self, 'center_value', (codec.FRSKY_MIN + codec.FRSKY_MAX) / 2.0,
                        'raw channel value at stick centre', float_range=(0.0, 2047.0))
        self.half_range = d(self, 'half_range_value', (codec.FRSKY_MAX - codec.FRSKY_MIN) / 2.0,
                            'raw value change from centre to full stick (FrSky 172..1811 = '
                            '+-100 %)', float_range=(1.0, 2047.0))
        self.deadband = d(self, 'deadband', 0.05, 'stick deadband, fraction of full stick',
                          float_range=(0.0, 0.9))
        self.arm_threshold = d(self, 'arm_threshold', 0.5, 'arm switch counts as on above '
                               'this stick position (-1..1)', float_range=(-1.0, 1.0))
        self.timeout_s = d(self, 'timeout_s', 0.1, 'no frame this long: zero Twist, disarm '
                           '[s]', float_range=(0.005, 10.0))
        self.frame_lost_timeout_s = d(self, 'frame_lost_timeout_s', 0.0, 'frame-lost flag '
                                      'set this long: zero Twist, disarm (0: at once) [s]',
                                      float_range=(0.0, 10.0))
        check_period_s = d(self, 'check_period_s', 0.02, 'timeout and arm-retry check '
                           'period [s]', float_range=(0.001, 1.0))
        diag_period_s = d(self, 'diagnostics_period_s', 1.0, 'diagnostics period [s]',
                          float_range=(0.01, 60.0))
        ros_common.check_length('channels', self.channels, NUM_MAPPED)
        ros_common.check_length('scales', self.scales, NUM_AXES)
        for ch in self.channels:
            if not (ch == UNUSED_CHANNEL or 0 <= ch < codec.NUM_CHANNELS):
                raise ValueError(f'channels must be 0..{codec.NUM_CHANNELS - 1} or -1, '
                                 f'got {self.channels}')

        self.cmd_pub = self.create_publisher(Twist, CMD_VEL_TOPIC, COMMAND_QOS)
        self.arm_client = self.create_client(SetBool, ARM_SERVICE)
        self._handoff = ros_common.WorkerHandoff(self, self._handle, QUEUE_MAX)
        self._last_frame_mono: Optional[float] = None
        self._lost_since: Optional[float] = None
        self._switch_prev: Optional[bool] = None
        self._link_ok = False                  # frames good: sticks may command
        self._arm_target: Optional[bool] = None
        self._arm_in_flight = False
        self.frames = 0
        self.failsafes = 0
        self.arm_requests: list[bool] = []
        self.outage_reason = 'no frames yet'

        self.parser = codec.SbusParser()
        settings = {'parity': serial.PARITY_EVEN, 'stopbits': serial.STOPBITS_TWO,
                    'bytesize': serial.EIGHTBITS}
        self.link = SerialLink(port, baud, self.get_logger(), name='rc_bridge',
                               settings=settings, fallback=FALLBACK_SETTINGS)
        self._generation = 0
        self.create_timer(check_period_s, self._check)
        self.diagnostics = ros_common.LinkDiagnostics(self, self.link, 'sbus',
                                                      self._diagnostics, diag_period_s)
        self._thread = StoppableThread('rc_io', self._read_step, self.get_logger())
        self._thread.start()

    # --- worker thread -----------------------------------------------------------------------
    def _read_step(self) -> None:
        data = self.link.read()
        if self.link.generation != self._generation:
            self._generation = self.link.generation
            self.parser.reset()
        if not data:
            return
        self._handoff.put_many(self.parser.feed(data))

    # --- executor thread -----------------------------------------------------------------------
    def _handle(self, frame: codec.SbusFrame) -> None:
        now = time.monotonic()
        self.frames += 1
        self._last_frame_mono = now
        if frame.failsafe:
            self._outage('failsafe')
            return
        if frame.frame_lost:
            if self._lost_since is None:
                self._lost_since = now
            if now - self._lost_since >= self.frame_lost_timeout_s:
                self._outage('frame lost')
            return           # never drive from a frame the receiver marked as lost
        self._lost_since = None
        if not self._link_ok:
            self._link_ok = True
            self.get_logger().info('rc_bridge: receiving SBUS frames')
        self.cmd_pub.publish(self.twist(frame))
        arm_ch = self.channels[NUM_AXES]
        if arm_ch == UNUSED_CHANNEL:
            return
        switch = codec.normalized(frame.channels[arm_ch], self.center,
                                  self.half_range) > self.arm_threshold
        if self._switch_prev is None:
            if switch:
                self.get_logger().warning('rc_bridge: arm switch is on; turn it off and on '
                                          'again to arm', throttle_duration_sec=LOG_THROTTLE_S)
        elif switch != self._switch_prev:
            self._request_arm(switch)
        self._switch_prev = switch

    def twist(self, frame: codec.SbusFrame) -> Twist:
        """Sticks -> Twist (scales and deadband from the parameters)."""
        axes = []
        for ch, scale in zip(self.channels[:NUM_AXES], self.scales):
            if ch == UNUSED_CHANNEL:
                axes.append(0.0)
                continue
            x = codec.normalized(frame.channels[ch], self.center, self.half_range)
            axes.append(scale * codec.apply_deadband(x, self.deadband))
        msg = Twist()
        msg.linear.x, msg.linear.y, msg.angular.z = axes
        return msg

    def _outage(self, reason: str) -> None:
        """Zero Twist and disarm, once per outage (the Twist on every failsafe frame)."""
        self.cmd_pub.publish(Twist())
        if self._link_ok or self._switch_prev is not None:
            self.failsafes += 1
            self.outage_reason = reason
            self.get_logger().error(f'rc_bridge: {reason}: zero velocity, disarming')
            self._request_arm(False)
        self._link_ok = False
        self._switch_prev = None             # re-arming needs the switch off, then on

    def _check(self) -> None:
        now = time.monotonic()
        if (self._last_frame_mono is not None and self._link_ok
                and now - self._last_frame_mono > self.timeout_s):
            self._outage(f'no SBUS frame for {self.timeout_s:g} s')
        self._send_arm()

    # --- arm service -----------------------------------------------------------------------
    def _request_arm(self, value: bool) -> None:
        self._arm_target = value
        self._send_arm()

    def _send_arm(self) -> None:
        if self._arm_target is None or self._arm_in_flight:
            return
        if not self.arm_client.service_is_ready():
            self.get_logger().warning(f'rc_bridge: {ARM_SERVICE} not available yet',
                                      throttle_duration_sec=LOG_THROTTLE_S)
            return
        value = self._arm_target
        self._arm_in_flight = True
        self.arm_requests.append(value)
        future = self.arm_client.call_async(SetBool.Request(data=value))
        future.add_done_callback(lambda f: self._arm_done(f, value))

    def _arm_done(self, future: Any, value: bool) -> None:
        self._arm_in_flight = False
        result = future.result() if not future.cancelled() else None
        ok = result is not None and result.success
        word = 'arm' if value else 'disarm'
        if ok:
            self.get_logger().info(f'rc_bridge: {word} accepted')
        else:
            self.get_logger().error(f'rc_bridge: {word} refused '
                                    f'({result.message if result else "no answer"})')
        if self._arm_target == value and (ok or value):
            self._arm_target = None          # done, or an arm refusal (not retried)
        # a failed disarm stays as target and is retried by the check timer

    def _diagnostics(self) -> tuple[bytes, str, dict[str, Any]]:
        st = self.parser.stats
        if not self._link_ok:
            level, message = ros_common.WARN, self.outage_reason
        else:
            level, message = ros_common.OK, 'receiving'
        values = {'queue_dropped': self._handoff.dropped, 'frames': st.frames,
                  'bad_frames': st.bad_frames, 'resyncs': st.resyncs,
                  'bytes_discarded': st.bytes_discarded, 'outages': self.failsafes}
        return level, message, values

    def destroy_node(self) -> None:
        """Stop the reader thread and close the port."""
        self._thread.stop()
        self.link.close()
        super().destroy_node()


def main(args: Optional[list[str]] = None) -> None:
    """Entry point of ``rc_bridge``."""
    run_node(RcBridge, args)


if __name__ == '__main__':
    main()
