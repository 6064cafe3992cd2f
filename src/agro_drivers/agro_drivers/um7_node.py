"""um7_driver: the UM7 IMU on a serial port -> /imu/data, /imu/rpy, /imu/temperature.

A worker thread owns the port (:class:`Um7Device`, plain Python): it configures the sensor
on every (re)connect, parses the stream, answers service commands and hands stamped
samples to the node through a queue and a guard condition, so the executor never blocks
on the port and publishing happens in the executor thread. Frames: see um7_codec.
"""
from __future__ import annotations

import math
import time
from typing import Any, Optional

import numpy as np
from agro_control.interfaces import (IMU_FRAME, IMU_RESET_EKF_SERVICE,
                                     IMU_RPY_TOPIC, IMU_TEMPERATURE_TOPIC, IMU_TOPIC,
                                     IMU_ZERO_GYROS_SERVICE, SENSOR_QOS)
from agro_control.robot_model import STANDARD_GRAVITY_M_S2
from geometry_msgs.msg import Vector3Stamped
from rclpy.node import Node
from rclpy.time import Time
from sensor_msgs.msg import Imu, Temperature
from std_srvs.srv import Trigger

from agro_drivers import ros_common, um7_codec as codec
from agro_drivers.serial_link import SerialLink, StoppableThread
from agro_control.node_main import run_node
from agro_drivers.um7_device import (COMMAND_TRIES, ACCEL_UNITS, RATE_MIN_HZ, BITS_PER_BYTE_8N1,
                                     LINK_BUDGET_FRACTION, QUEUE_MAX, Um7Config, Um7Device)


class Um7Driver(Node):
    """ROS side: parameters, conversion to ROS frames and units, publishing, services."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('um7_driver', **kwargs)
        d = ros_common.declare
        port = d(self, 'port', '/dev/ttyUSB0', 'serial device of the UM7')
        baud = d(self, 'baud', 115200, 'UM7 baud rate (115200: driver/um7py default, no '
                 'datasheet page; hardware.md)', int_range=(9600, 921600))
        stream_baud = d(self, 'stream_baud', 230400, 'baud rate to switch the UM7 to on every '
                        'connect (CREG_COM_SETTINGS, not flashed); 0 keeps baud. One of '
                        f'{", ".join(str(b) for b in codec.BAUD_CODES)}',
                        int_range=(0, 921600))
        self.frame_id = d(self, 'frame_id', IMU_FRAME, 'frame_id of the published messages')
        rate_hz = d(self, 'rate_hz', 200.0, 'broadcast rate requested for processed gyro/'
                    'accel and quaternion [Hz]', float_range=(RATE_MIN_HZ, codec.MAX_RATE_HZ))
        euler_rate_hz = d(self, 'euler_rate_hz', 50.0, 'broadcast rate of the Euler packet '
                          '(/imu/rpy) [Hz]', float_range=(0.0, codec.MAX_RATE_HZ))
        temperature_rate_hz = d(self, 'temperature_rate_hz', 1.0, 'temperature broadcast '
                                'rate [Hz]', float_range=(0.0, codec.MAX_RATE_HZ))
        zero_gyros = d(self, 'zero_gyros_on_start', True, 'send ZERO_GYROS after configuring '
                       '(keep the robot still at start)')
        # Uncertain (hardware.md 1, "conflict"): the vendor register map says m/s^2, both
        # ROS drivers multiply by 9.80665 (g). The node warns when |a| at rest is not 1 g.
        self.accel_unit = d(self, 'accel_unit', 'g', "unit of DREG_ACCEL_PROC: 'g' or 'm/s2'")
        # Uncertain: the datasheet (p74) divides Euler rates by 16, um7py by 91.02222.
        euler_rate_lsb = d(self, 'euler_rate_lsb_per_deg_s',
                           codec.EULER_RATE_LSB_PER_DEG_S_DATASHEET,
                           'Euler rate scale [LSB per deg/s] (16: datasheet; 91.02222: um7py)',
                           float_range=(1.0, 1000.0))
        # stddev defaults: ros-drivers/um7's 4e-3 g, 0.06 deg/s and 3 deg (hardware.md 1)
        self.accel_stddev = d(self, 'linear_acceleration_stddev', 4e-3 * STANDARD_GRAVITY_M_S2,
                              'REP-145 accelerometer noise stddev [m/s^2]',
                              float_range=(0.0, 100.0))
        self.gyro_stddev = d(self, 'angular_velocity_stddev', math.radians(0.06),
                             'REP-145 gyro noise stddev [rad/s]', float_range=(0.0, 10.0))
        self.orientation_stddev = d(self, 'orientation_stddev', math.radians(3.0),
                                    'REP-145 orientation stddev [rad]',
                                    float_range=(0.0, math.pi))
        # Uncertain: how the UM7 sits in the robot; "NED when sticker side up" is from
        # ros-drivers/um7 issue #19 only. Rotation sensor(FLU) -> base_link, ZYX.
        mount = [d(self, f'mount_{a}_rad', 0.0, f'mounting rotation sensor -> base_link, {a} '
                   '[rad] (R = Rz(yaw) Ry(pitch) Rx(roll))', float_range=(-math.pi, math.pi))
                 for a in ('roll', 'pitch', 'yaw')]
        command_timeout_s = d(self, 'command_timeout_s', 0.2, 'wait for a UM7 reply [s], '
                              f'{COMMAND_TRIES} tries', float_range=(0.001, 10.0))
        silence_timeout_s = d(self, 'silence_timeout_s', 0.5, 'no data this long with the port '
                              'open: reconfigure the sensor [s]', float_range=(0.01, 60.0))
        self.accel_check_s = d(self, 'accel_check_duration_s', 0.5, 'average |a| over this '
                               'long after connecting to check the accel unit [s]',
                               float_range=(0.0, 60.0))
        self.accel_tol_m_s2 = d(self, 'accel_check_tolerance_m_s2', 1.5, 'warn when mean |a| '
                                'at start differs from 1 g by more [m/s^2]',
                                float_range=(0.0, 100.0))
        diag_period_s = d(self, 'diagnostics_period_s', 1.0, 'diagnostics period [s]',
                          float_range=(0.01, 60.0))
        if self.accel_unit not in ACCEL_UNITS:
            raise ValueError(f'accel_unit must be one of {ACCEL_UNITS}, got {self.accel_unit!r}')
        self._accel_scale = STANDARD_GRAVITY_M_S2 if self.accel_unit == 'g' else 1.0
        self.converter = codec.FrameConverter(*mount)
        # REP-145 diagonal covariances, the same for every message
        self._cov_gyro, self._cov_accel, self._cov_orientation = (
            np.diag([sd ** 2] * 3).ravel() for sd in (self.gyro_stddev, self.accel_stddev,
                                                      self.orientation_stddev))

        config = Um7Config(int(round(rate_hz)), int(round(euler_rate_hz)),
                           int(round(temperature_rate_hz)), zero_gyros, command_timeout_s,
                           silence_timeout_s, euler_rate_lsb, stream_baud)
        line_baud = stream_baud or baud
        capacity = line_baud / BITS_PER_BYTE_8N1
        if config.bytes_per_s() > LINK_BUDGET_FRACTION * capacity:
            self.get_logger().warning(
                f'UM7 rates need {config.bytes_per_s():.0f} bytes/s but {line_baud} baud '
                f'carries {capacity:.0f}: packets will be dropped. Lower rate_hz/euler_rate_hz '
                'or raise stream_baud.')

        self.imu_pub = self.create_publisher(Imu, IMU_TOPIC, SENSOR_QOS)
        self.rpy_pub = self.create_publisher(Vector3Stamped, IMU_RPY_TOPIC, SENSOR_QOS)
        self.temp_pub = self.create_publisher(Temperature, IMU_TEMPERATURE_TOPIC, SENSOR_QOS)
        self.create_service(Trigger, IMU_ZERO_GYROS_SERVICE, self._on_zero_gyros)
        self.create_service(Trigger, IMU_RESET_EKF_SERVICE, self._on_reset_ekf)

        self._handoff = ros_common.WorkerHandoff(self, self._handle_item, QUEUE_MAX)
        self._accel: Optional[tuple[float, float, float]] = None
        self._quat: Optional[codec.Quat] = None
        self._health = 0
        self._temperature_c: Optional[float] = None
        self._euler_rate: Optional[tuple[float, float, float]] = None
        self._published = 0
        self._last_publish_s: Optional[float] = None
        self._accel_check: list[float] = []
        self._accel_check_z: list[float] = []
        self._accel_check_start: Optional[float] = None
        self._accel_check_generation = 0
        self.accel_check_result = 'pending'
        self._command_wait_s = command_timeout_s * COMMAND_TRIES * 2 + 0.5

        self.link = SerialLink(port, baud, self.get_logger(), name='um7_driver')
        self.device = Um7Device(self.link, config, self.get_logger(),
                                lambda: self.get_clock().now(),
                                lambda stamp, data: self._handoff.put((stamp, data)))
        self.diagnostics = ros_common.LinkDiagnostics(self, self.link, 'um7',
                                                      self._diagnostics, diag_period_s)
        self._thread = StoppableThread('um7_io', self.device.step, self.get_logger())
        self._thread.start()

    # --- data path -----------------------------------------------------------------------
    def _handle_item(self, item: tuple[Time, codec.Um7Data]) -> None:
        self._handle(*item)

    def _handle(self, stamp: Time, data: codec.Um7Data) -> None:
        if data.quaternion_wxyz is not None:
            try:
                self._quat = self.converter.orientation(data.quaternion_wxyz)
            except ValueError:
                self.get_logger().warning('UM7: zero quaternion ignored',
                                          throttle_duration_sec=1.0)
        if data.accel is not None:
            self._accel = self.converter.vector([a * self._accel_scale for a in data.accel])
            self._check_accel(self._accel)
        if data.health is not None:
            if data.health != self._health and codec.health_flags(data.health):
                self.get_logger().warning(
                    f'UM7 health: {", ".join(codec.health_flags(data.health))}')
            self._health = data.health
        if data.euler_rate_deg_s is not None:
            self._euler_rate = data.euler_rate_deg_s
        if data.temperature_c is not None:
            self._temperature_c = data.temperature_c
            msg = Temperature()
            msg.header.stamp = stamp.to_msg()
            msg.header.frame_id = self.frame_id
            msg.temperature = float(data.temperature_c)
            self.temp_pub.publish(msg)
        if data.euler_deg is not None:
            roll, pitch, yaw = self.converter.euler(data.euler_deg)
            msg = Vector3Stamped()
            msg.header.stamp = stamp.to_msg()
            msg.header.frame_id = self.frame_id
            msg.vector.x, msg.vector.y, msg.vector.z = roll, pitch, yaw
            self.rpy_pub.publish(msg)
        if data.gyro_deg_s is not None:
            self._publish_imu(stamp, data.gyro_deg_s)

    def _publish_imu(self, stamp: Time, gyro_deg_s: tuple[float, float, float]) -> None:
        msg = Imu()
        msg.header.stamp = stamp.to_msg()
        msg.header.frame_id = self.frame_id
        gx, gy, gz = self.converter.vector([math.radians(g) for g in gyro_deg_s])
        msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = gx, gy, gz
        msg.angular_velocity_covariance = self._cov_gyro
        if self._accel is not None:
            ax, ay, az = self._accel
            msg.linear_acceleration.x, msg.linear_acceleration.y = ax, ay
            msg.linear_acceleration.z = az
            msg.linear_acceleration_covariance = self._cov_accel
        else:
            msg.linear_acceleration_covariance[0] = -1.0   # REP-145: not reported yet
        if self._quat is not None:
            w, x, y, z = self._quat
            msg.orientation.w, msg.orientation.x = w, x
            msg.orientation.y, msg.orientation.z = y, z
            msg.orientation_covariance = self._cov_orientation
        else:
            msg.orientation_covariance[0] = -1.0
        self.imu_pub.publish(msg)
        self._published += 1
        self._last_publish_s = time.monotonic()

    def _check_accel(self, accel_m_s2: tuple[float, float, float]) -> None:
        """Once per connection: mean |a| over the first seconds must be about 1 g."""
        if self._accel_check_generation == self.link.generation or self.accel_check_s <= 0.0:
            return
        now = time.monotonic()
        if self._accel_check_start is None:
            self._accel_check_start = now
        self._accel_check.append(math.sqrt(sum(a * a for a in accel_m_s2)))
        self._accel_check_z.append(accel_m_s2[2])
        if now - self._accel_check_start < self.accel_check_s:
            return
        mean = sum(self._accel_check) / len(self._accel_check)
        mean_z = sum(self._accel_check_z) / len(self._accel_check_z)
        self._accel_check, self._accel_check_z = [], []
        self._accel_check_start = None
        self._accel_check_generation = self.link.generation
        g = STANDARD_GRAVITY_M_S2
        if abs(mean - g) > self.accel_tol_m_s2:
            other = 'm/s2' if self.accel_unit == 'g' else 'g'
            self.accel_check_result = f'|a| {mean:.2f} m/s^2'
            self.get_logger().warning(
                f"UM7: mean |accel| at start is {mean:.3f} m/s^2 with accel_unit "
                f"'{self.accel_unit}', expected {g:.3f} at rest: the unit is probably "
                f"'{other}' (or the robot was moving)")
        elif mean_z < 0.0:
            self.accel_check_result = f'z {mean_z:.2f} m/s^2'
            self.get_logger().warning(
                f'UM7: z acceleration at start is {mean_z:.3f} m/s^2; REP-145 wants +g with '
                'z up: sensor upside down or mount_* parameters wrong')
        else:
            self.accel_check_result = 'ok'

    # --- services --------------------------------------------------------------------------
    def _command_service(self, address: int, response: Trigger.Response) -> Trigger.Response:
        ok, message = self.device.request_command(address, self._command_wait_s)
        response.success, response.message = ok, message
        if not ok:
            self.get_logger().error(f'UM7: {message}')
        return response

    def _on_zero_gyros(self, _req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        return self._command_service(codec.CMD_ZERO_GYROS, res)

    def _on_reset_ekf(self, _req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        return self._command_service(codec.CMD_RESET_EKF, res)

    # --- diagnostics -------------------------------------------------------------------------
    def _diagnostics(self) -> tuple[bytes, str, dict[str, Any]]:
        st = self.device.parser.stats
        flags = codec.health_flags(self._health)
        timeout_s = self.device.config.silence_timeout_s
        silent = (self._last_publish_s is None
                  or time.monotonic() - self._last_publish_s > timeout_s)
        if silent:
            level, message = ros_common.WARN, 'no IMU data'
        elif flags or self.device.config_ok is False:
            level, message = ros_common.WARN, ('health: ' + ', '.join(flags) if flags
                                               else 'configuration not acknowledged')
        else:
            level, message = ros_common.OK, 'streaming'
        values = {
            'line_baud': self.link.line_baud,
            'firmware': self.device.firmware,
            'packets': st.packets, 'data_packets': self.device.data_packets,
            'bad_checksums': st.bad_checksums, 'bad_headers': st.bad_headers,
            'resyncs': st.resyncs, 'bytes_discarded': st.bytes_discarded,
            'imu_published': self._published, 'queue_dropped': self._handoff.dropped,
            'command_failures': self.device.command_failures,
            'health': f'0x{self._health:X}', 'temperature_c': self._temperature_c,
            'euler_rate_deg_s': self._euler_rate, 'accel_unit': self.accel_unit,
            'accel_check': self.accel_check_result,
        }
        return level, message, values

    def destroy_node(self) -> None:
        """Stop the worker thread and close the port before the node goes."""
        self._thread.stop()
        self.link.close()
        super().destroy_node()


def main(args: Optional[list[str]] = None) -> None:
    """Entry point of ``um7_driver``."""
    run_node(Um7Driver, args)


if __name__ == '__main__':
    main()
