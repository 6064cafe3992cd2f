"""um7_driver against an emulated UM7 on a pty.

Configuration, values end to end, services, bad data, a silent sensor and an unplugged
cable.
"""
from __future__ import annotations

import math

from agro_common.interfaces import (DIAGNOSTICS_TOPIC, IMU_RESET_EKF_SERVICE, IMU_RPY_TOPIC,
                                    IMU_TEMPERATURE_TOPIC, IMU_TOPIC, IMU_ZERO_GYROS_SERVICE,
                                    COMMAND_QOS, SENSOR_QOS)
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import Imu, Temperature
from std_srvs.srv import Trigger

from agro_common import rotations as rot
from agro_common.param_spec import ParamError

from agro_drivers.um7 import codec
from agro_drivers.um7.node import Um7Driver

G = 9.80665


def make_driver(ros, port, **params):
    base = {'port': str(port), 'rate_hz': 100.0, 'euler_rate_hz': 100.0,
            'temperature_rate_hz': 10.0, 'diagnostics_period_s': 0.1,
            'command_timeout_s': 0.1, 'accel_check_duration_s': 0.2}
    base.update(params)
    overrides = [Parameter(k, value=v) for k, v in base.items()]
    return ros.add(Um7Driver(context=ros.context, parameter_overrides=overrides))


def streaming_driver(ros, um7_device, **params):
    """Start a um7_driver on the emulated sensor: (emu, dev, imu, diags, node).

    /imu/data and /diagnostics are collected; it returns once a few samples came.
    """
    emu, dev = um7_device
    imu = ros.collect(Imu, IMU_TOPIC, SENSOR_QOS)
    diags = ros.collect(DiagnosticArray, DIAGNOSTICS_TOPIC, COMMAND_QOS)
    node = make_driver(ros, dev.path, **params)
    assert ros.spin_until(lambda: len(imu) > 3)
    return emu, dev, imu, diags, node


def diag_values(msgs):
    """Key -> value of the last um7 diagnostics status."""
    st = msgs[-1].status[0]
    return st, {kv.key: kv.value for kv in st.values}


def _um7_quat(roll_deg, pitch_deg, yaw_deg):
    """Return what the emulated sensor sends (A, B, C, D = w, x, y, z) for an attitude.

    The attitude is an aerospace one.
    """
    return rot.quat_wxyz_from_xyzw(rot.quat_xyzw_from_rpy(
        *(math.radians(a) for a in (roll_deg, pitch_deg, yaw_deg))))


def _rpy(msg):
    o = msg.orientation
    return rot.rpy_from_quat_xyzw((o.x, o.y, o.z, o.w))


def test_configures_sensor_and_publishes_ros_conventions(ros, um7_device):
    emu, dev = um7_device
    emu.gyro_deg_s = (10.0, 20.0, 30.0)          # FRD deg/s
    emu.accel = (0.1, 0.0, -1.0)                 # g; at rest z down reads -1 g
    emu.quat = _um7_quat(0.0, 10.0, 90.0)        # nose up 10 deg, heading east (aerospace)
    emu.euler_deg = (5.0, 10.0, 90.0)
    imu = ros.collect(Imu, IMU_TOPIC, SENSOR_QOS)
    rpy = ros.collect(Vector3Stamped, IMU_RPY_TOPIC, SENSOR_QOS)
    temp = ros.collect(Temperature, IMU_TEMPERATURE_TOPIC, SENSOR_QOS)
    node = make_driver(ros, dev.path, linear_acceleration_stddev=0.05,
                       angular_velocity_stddev=0.002, orientation_stddev=0.03)
    assert ros.spin_until(lambda: len(imu) >= 5 and rpy and temp)

    # configuration reached the sensor: rates, zero gyros, firmware query
    assert emu.writes[codec.CREG_COM_RATES4] == 100
    assert emu.writes[codec.CREG_COM_RATES5] == (100 << 24) | (100 << 16)
    assert emu.writes[codec.CREG_COM_RATES2] >> 24 == 10
    assert emu.writes[codec.CREG_COM_RATES6] == 4 << 16
    assert codec.CMD_ZERO_GYROS in emu.commands and codec.CMD_GET_FW_REVISION in emu.commands
    assert node.device.firmware == 'U71C'

    m = imu[-1]
    assert m.header.frame_id == 'imu_link'
    now_ns = node.get_clock().now().nanoseconds
    stamp_ns = m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec
    assert 0 <= now_ns - stamp_ns < 2 * 10 ** 9
    av = m.angular_velocity
    assert (av.x, av.y, av.z) == pytest.approx(tuple(math.radians(v) for v in (10, -20, -30)),
                                               rel=1e-6)
    la = m.linear_acceleration
    assert (la.x, la.y, la.z) == pytest.approx((0.1 * G, 0.0, G), rel=1e-6)
    roll, pitch, yaw = _rpy(m)               # REP-103 ENU: east is yaw 0
    assert pitch == pytest.approx(math.radians(-10.0), abs=1e-4)
    assert roll == pytest.approx(0.0, abs=1e-4) and yaw == pytest.approx(0.0, abs=1e-4)
    assert list(m.linear_acceleration_covariance) == pytest.approx(
        [0.05 ** 2, 0, 0, 0, 0.05 ** 2, 0, 0, 0, 0.05 ** 2])
    assert list(m.angular_velocity_covariance)[::4] == pytest.approx([0.002 ** 2] * 3)
    assert list(m.orientation_covariance)[::4] == pytest.approx([0.03 ** 2] * 3)

    v = rpy[-1].vector                       # heading east: yaw 0 in ENU
    assert (v.x, v.y, v.z) == pytest.approx(
        tuple(math.radians(a) for a in (5.0, -10.0, 0.0)), abs=2e-4)
    assert temp[-1].temperature == pytest.approx(31.5)
    assert node.accel_check_result in ('pending', 'ok')


def test_services_zero_gyros_and_reset_ekf(ros, um7_device):
    emu, dev = um7_device
    imu = ros.collect(Imu, IMU_TOPIC, SENSOR_QOS)
    make_driver(ros, dev.path, zero_gyros_on_start=False)
    assert ros.spin_until(lambda: len(imu) > 0)
    assert codec.CMD_ZERO_GYROS not in emu.commands
    results = {}
    for name in (IMU_ZERO_GYROS_SERVICE, IMU_RESET_EKF_SERVICE):
        client = ros.probe.create_client(Trigger, name)
        assert ros.spin_until(client.service_is_ready)
        fut = client.call_async(Trigger.Request())
        assert ros.spin_until(fut.done)
        results[name] = fut.result()
    assert all(r.success for r in results.values())
    assert emu.commands.count(codec.CMD_ZERO_GYROS) == 1
    assert emu.commands.count(codec.CMD_RESET_EKF) == 1
    emu.answer = False                           # the sensor stops answering commands
    client = ros.probe.create_client(Trigger, IMU_RESET_EKF_SERVICE)
    fut = client.call_async(Trigger.Request())
    assert ros.spin_until(fut.done, 10.0)
    assert not fut.result().success and 'no answer' in fut.result().message


def test_wrong_accel_unit_is_detected(ros, um7_device):
    emu, dev = um7_device                        # the emulator reports g
    imu = ros.collect(Imu, IMU_TOPIC, SENSOR_QOS)
    node = make_driver(ros, dev.path, accel_unit='m/s2')
    assert ros.spin_until(lambda: node.accel_check_result != 'pending')
    assert node.accel_check_result.startswith('|a|')
    assert imu[-1].linear_acceleration.z == pytest.approx(1.0)


@pytest.mark.parametrize('name, value, match', [
    ('accel_unit', 'ft/s2', 'accel_unit'),
    ('world_frame', 'ned', 'world_frame'),
    ('baud', 200000, 'baud = 200000: not a UM7 baud rate'),
    ('stream_baud', 200000, 'stream_baud = 200000: not a UM7 baud rate'),
    ('port', '', 'port'),
    ('frame_id', '', 'frame_id'),
    ('rate_hz', math.nan, 'rate_hz'),
    ('orientation_stddev', 1e9, 'orientation_stddev'),
    ('orientation_timeout_s', 0.005, 'orientation_timeout_s = 0.005: shorter than 2'),
    ('rate', 100.0, 'unknown parameter rate'),
])
def test_bad_parameters_refused_with_one_line(refused, um7_device, name, value, match):
    _, dev = um7_device
    refused(Um7Driver, {'port': str(dev.path), name: value}, match, 'um7_driver')


def test_garbage_and_corrupt_packets_are_counted_and_survived(ros, um7_device):
    emu, dev, imu, diags, node = streaming_driver(ros, um7_device)
    good = emu.packets()
    corrupt = bytearray(good)
    corrupt[20] ^= 0x10                          # a flipped bit inside the first packet
    for _ in range(20):
        dev.write(b'\x00snp\xff garbage ' + bytes(corrupt) + b'sn')
    n = len(imu)
    emu.gyro_deg_s = (0.0, 0.0, 57.29577951308232)
    assert ros.spin_until(lambda: len(imu) > n + 10
                          and imu[-1].angular_velocity.z == pytest.approx(-1.0))
    assert ros.spin_until(lambda: diags and int(diag_values(diags)[1]['bad_checksums']) >= 20)
    _, values = diag_values(diags)
    assert int(values['resyncs']) >= 20
    assert int(values['bytes_discarded']) > 0
    assert node.device.parser.stats.bad_checksums >= 20


def test_silent_sensor_is_reported_and_reconfigured(ros, um7_device):
    emu, _, imu, diags, _ = streaming_driver(ros, um7_device, silence_timeout_s=0.3)
    emu.stream = False
    writes_before = len(emu.write_log)
    assert ros.spin_until(lambda: diags and diag_values(diags)[0].message == 'no IMU data')
    assert diag_values(diags)[0].level == b'\x01'
    assert ros.spin_until(lambda: len(emu.write_log) > writes_before)   # configured again
    emu.stream = True
    n = len(imu)
    assert ros.spin_until(lambda: len(imu) > n + 3)
    assert ros.spin_until(lambda: diag_values(diags)[0].message == 'streaming')


def test_unplugged_sensor_recovers_without_restart(ros, um7_device):
    emu, dev, imu, diags, node = streaming_driver(ros, um7_device)
    dev.unplug()
    assert ros.spin_until(lambda: not node.link.is_open)
    assert ros.spin_until(lambda: diags and diag_values(diags)[1]['port_open'] == 'False')
    assert diag_values(diags)[0].level == b'\x02'
    ros.spin_for(0.5)                            # several reopen attempts on a dead path
    assert node.link.losses == 1
    emu.writes.clear()                           # a freshly powered sensor: no rates set
    dev.replug()
    n = len(imu)
    assert ros.spin_until(lambda: len(imu) > n + 5, 10.0)
    assert emu.writes[codec.CREG_COM_RATES4] == 100
    assert node.link.generation == 2
    assert ros.spin_until(lambda: diag_values(diags)[1]['port_open'] == 'True')


def test_shutdown_joins_worker(ros, um7_device):
    _, dev = um7_device
    imu = ros.collect(Imu, IMU_TOPIC, SENSOR_QOS)
    node = make_driver(ros, dev.path)
    assert ros.spin_until(lambda: len(imu) > 0)
    ros.remove(node)
    assert not node._thread.is_alive()
    assert not node.link.is_open


# --- the baud switch (200 Hz needs more than the sensor's 115200 baud after power-up) -------
def com_settings_writes(emu):
    return [v for a, v in emu.write_log if a == codec.CREG_COM_SETTINGS]


@pytest.mark.parametrize('ack_first', [True, False], ids=['ack-at-old-rate', 'ack-at-new-rate'])
def test_switches_the_sensor_to_the_stream_baud(ros, um7_device, ack_first):
    emu, dev = um7_device
    emu.ack_baud_switch_first = ack_first
    imu = ros.collect(Imu, IMU_TOPIC, SENSOR_QOS)
    diags = ros.collect(DiagnosticArray, DIAGNOSTICS_TOPIC, COMMAND_QOS)
    node = make_driver(ros, dev.path)                       # stream_baud: the 230400 default
    assert ros.spin_until(lambda: len(imu) > 5)
    assert emu.baud == 230400 and dev.line_baud() == 230400
    # only the baud field changed: the GPS broadcast bit the sensor had is kept
    assert com_settings_writes(emu) == [8 << 28 | 1 << 8]
    assert emu.writes[codec.CREG_COM_RATES4] == 100         # configured at the new rate
    assert ros.spin_until(lambda: diags and diag_values(diags)[1]['line_baud'] == '230400')
    assert node.device.config_ok


@pytest.mark.parametrize('sensor_baud, stream_baud', [
    (460800, 460800),     # switched by an earlier run and not power-cycled: left alone
    (115200, 0),          # stream_baud 0: the sensor's rate is never touched
], ids=['already-there', 'switch-off'])
def test_no_baud_write_when_none_is_needed(ros, um7_device, sensor_baud, stream_baud):
    emu, dev = um7_device
    emu.baud = sensor_baud
    imu = ros.collect(Imu, IMU_TOPIC, SENSOR_QOS)
    make_driver(ros, dev.path, stream_baud=stream_baud)
    assert ros.spin_until(lambda: len(imu) > 5)
    assert com_settings_writes(emu) == [] and dev.line_baud() == sensor_baud


def test_a_power_cycled_sensor_is_switched_again_after_a_replug(ros, um7_device):
    emu, dev = um7_device
    imu = ros.collect(Imu, IMU_TOPIC, SENSOR_QOS)
    node = make_driver(ros, dev.path)
    assert ros.spin_until(lambda: len(imu) > 3)
    dev.unplug()
    assert ros.spin_until(lambda: not node.link.is_open)
    emu.baud = 115200                        # power-cycled with the cable: back to its default
    dev.replug()
    n = len(imu)
    assert ros.spin_until(lambda: len(imu) > n + 5, 10.0)
    assert len(com_settings_writes(emu)) == 2 and emu.baud == 230400
    assert dev.line_baud() == 230400


def test_a_sensor_that_keeps_its_rate_still_streams_at_the_old_one(ros, um7_device):
    emu, dev = um7_device
    emu.switches_baud = False
    imu = ros.collect(Imu, IMU_TOPIC, SENSOR_QOS)
    node = make_driver(ros, dev.path)
    assert ros.spin_until(lambda: len(imu) > 5)
    assert len(com_settings_writes(emu)) == 1                # it was asked once
    assert dev.line_baud() == 115200 and node.link.line_baud == 115200


def test_a_rate_the_um7_does_not_have_is_refused_at_start(ros, um7_device):
    _, dev = um7_device
    with pytest.raises(ParamError, match='stream_baud = 200000: not a UM7 baud rate'):
        make_driver(ros, dev.path, stream_baud=200000)


# --- values the sensor should not send (issue 10.4) -------------------------------------------
def _finite_imu(m):
    values = ([m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z,
               m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z,
               m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w]
              + list(m.orientation_covariance) + list(m.angular_velocity_covariance)
              + list(m.linear_acceleration_covariance))
    return all(math.isfinite(v) for v in values)


@pytest.mark.parametrize('field, bad', [
    ('gyro_deg_s', (math.nan, 0.0, 0.0)),
    ('accel', (0.0, math.inf, -1.0)),
    ('temperature_c', math.nan),
])
def test_non_finite_values_are_dropped_and_reported(ros, um7_device, field, bad):
    emu, dev = um7_device
    imu = ros.collect(Imu, IMU_TOPIC, SENSOR_QOS)
    temp = ros.collect(Temperature, IMU_TEMPERATURE_TOPIC, SENSOR_QOS)
    diags = ros.collect(DiagnosticArray, DIAGNOSTICS_TOPIC, COMMAND_QOS)
    node = make_driver(ros, dev.path)
    assert ros.spin_until(lambda: len(imu) > 3 and temp and diags
                          and diag_values(diags)[0].message == 'streaming')
    good = getattr(emu, field)
    setattr(emu, field, bad)                 # checksum-valid packets carrying NaN/inf
    assert ros.spin_until(lambda: node.core.nonfinite_dropped >= 5)
    assert ros.spin_until(lambda: diag_values(diags)[0].message.endswith(' in all)'))
    st, values = diag_values(diags)
    assert st.level == b'\x01' and 'non-finite' in st.message
    assert int(values['nonfinite_dropped']) >= 1
    setattr(emu, field, good)
    n, k = len(imu), len(temp)
    assert ros.spin_until(lambda: len(imu) > n + 5 and len(temp) > k + 1)
    assert ros.spin_until(lambda: diag_values(diags)[0].message == 'streaming')
    assert all(_finite_imu(m) for m in imu)
    assert all(math.isfinite(t.temperature) for t in temp)


def test_zero_quaternion_marks_the_orientation_not_fresh(ros, um7_device):
    emu, dev = um7_device
    emu.quat = _um7_quat(0.0, 20.0, 0.0)
    imu = ros.collect(Imu, IMU_TOPIC, SENSOR_QOS)
    diags = ros.collect(DiagnosticArray, DIAGNOSTICS_TOPIC, COMMAND_QOS)
    node = make_driver(ros, dev.path)
    assert ros.spin_until(lambda: len(imu) > 3 and imu[-1].orientation_covariance[0] > 0)
    emu.quat = (0.0, 0.0, 0.0, 0.0)          # the sensor's EKF has no estimate
    assert ros.spin_until(lambda: node.core.zero_quaternions >= 5)
    n = len(imu)
    assert ros.spin_until(lambda: len(imu) > n + 5)
    for m in imu[n:]:                        # never the last good one as if it were new
        assert m.orientation_covariance[0] == -1.0
        assert (m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w) == \
            (0.0, 0.0, 0.0, 0.0)
        assert m.angular_velocity_covariance[0] > 0       # the rest of the sample is valid
    assert ros.spin_until(lambda: diag_values(diags)[0].message.startswith(
        'no fresh orientation'))
    assert diag_values(diags)[0].level == b'\x01'
    emu.quat = _um7_quat(0.0, 20.0, 0.0)
    assert ros.spin_until(lambda: imu[-1].orientation_covariance[0] > 0)
    assert _rpy(imu[-1])[1] == pytest.approx(math.radians(-20.0), abs=1e-4)


def test_orientation_that_stops_coming_is_not_republished(ros, um7_device, stalls):
    emu, dev = um7_device
    all_packets = emu.packets

    def without_quaternion():              # the 19-byte quaternion batch from 109 goes
        out = all_packets()
        i = out.find(b'snp' + bytes((0xCC, codec.DREG_QUAT_AB)))
        return out[:i] + out[i + 19:] if i >= 0 else out

    imu = ros.collect(Imu, IMU_TOPIC, SENSOR_QOS)
    node = make_driver(ros, dev.path, orientation_timeout_s=0.05)
    assert ros.spin_until(lambda: len(imu) > 3 and imu[-1].orientation_covariance[0] > 0)
    stale = node.core.stale_orientations    # a stall over 50 ms makes some before this
    t0 = stalls.now()
    emu.packets = without_quaternion
    assert ros.spin_until(lambda: node.core.stale_orientations >= stale + 5)
    # the samples counted stale reach the probe after the driver counted them: wait for
    # them (the event), then every later one must be stale too, never the last good one
    assert ros.spin_until(lambda: imu[-1].orientation_covariance[0] == -1.0)
    n = len(imu)
    assert ros.spin_until(lambda: len(imu) >= n + 5)
    covariances = [m.orientation_covariance[0] for m in imu[n:]]
    # a stall over the 50 ms timeout before the last quaternions were read made a stale
    # sample before them (inconclusive)
    stalls.expect(covariances == [-1.0] * len(covariances), t0, 0.05,
                  f'orientation covariances after the first stale sample: {covariances}')
    assert node.core.zero_quaternions == 0


def test_world_frame_nwu_on_request(ros, um7_device):
    emu, dev = um7_device
    emu.quat = _um7_quat(5.0, 10.0, 90.0)     # heading east
    emu.euler_deg = (5.0, 10.0, 90.0)
    imu = ros.collect(Imu, IMU_TOPIC, SENSOR_QOS)
    rpy = ros.collect(Vector3Stamped, IMU_RPY_TOPIC, SENSOR_QOS)
    make_driver(ros, dev.path, world_frame='nwu')
    assert ros.spin_until(lambda: len(imu) > 3 and rpy)
    expected = tuple(math.radians(a) for a in (5.0, -10.0, -90.0))   # east = -90 deg in NWU
    assert _rpy(imu[-1]) == pytest.approx(expected, abs=2e-4)
    v = rpy[-1].vector
    assert (v.x, v.y, v.z) == pytest.approx(expected, abs=2e-4)
