"""Um7Core, AccelUnitCheck and the link budget without ROS, on a clock the test sets."""
from __future__ import annotations

import math

import pytest

from agro_drivers.um7 import codec
from agro_drivers.um7.core import AccelUnitCheck, Um7Core, link_budget
from agro_drivers.um7.device import Um7Config

G = 9.80665
LEVEL_EAST = (0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5))   # sensor heading 90 deg (x, y, z, w)


def core(timeout_s=0.05, check=None):
    return Um7Core(codec.FrameConverter(), 'g', timeout_s,
                   check or AccelUnitCheck(0.0, 1.5, 'g'))


def proc(gyro=(0.0, 0.0, 0.0), accel=(0.0, 0.0, -1.0)):
    return codec.Um7Data(gyro_deg_s=gyro, accel=accel)


def test_sample_in_ros_frames_with_a_fresh_orientation():
    c = core()
    c.update(0.0, codec.Um7Data(quaternion_xyzw=LEVEL_EAST))
    out = c.update(0.001, proc(gyro=(0.0, 0.0, 10.0)))
    assert out.imu.gyro_rad_s == pytest.approx((0.0, 0.0, -math.radians(10.0)))
    assert out.imu.accel_m_s2 == pytest.approx((0.0, 0.0, G))
    assert out.imu.orientation_xyzw == pytest.approx((0.0, 0.0, 0.0, 1.0), abs=1e-12)


def test_orientation_is_not_fresh_before_any_after_a_zero_and_when_old():
    c = core(timeout_s=0.05)
    assert c.update(0.0, proc()).imu.orientation_xyzw is None          # none yet
    c.update(0.01, codec.Um7Data(quaternion_xyzw=LEVEL_EAST))
    assert c.update(0.06, proc()).imu.orientation_xyzw is not None     # 50 ms old: fresh
    assert c.update(0.0601, proc()).imu.orientation_xyzw is None       # older: not
    c.update(0.1, codec.Um7Data(quaternion_xyzw=LEVEL_EAST))
    out = c.update(0.1, codec.Um7Data(quaternion_xyzw=(0.0, 0.0, 0.0, 0.0)))
    assert [e.level for e in out.events] == ['warning']
    assert c.update(0.101, proc()).imu.orientation_xyzw is None        # zero: not the last
    assert c.zero_quaternions == 1 and c.stale_orientations == 3
    assert c.update(0.102, codec.Um7Data(quaternion_xyzw=(0.0,) * 4)).events == []  # limited


@pytest.mark.parametrize('data', [
    proc(gyro=(math.nan, 0.0, 0.0)), proc(gyro=(0.0, math.inf, 0.0)),
    proc(accel=(0.0, 0.0, -math.inf)), proc(accel=(math.nan, 0.0, -1.0)),
], ids=['gyro-nan', 'gyro-inf', 'accel-inf', 'accel-nan'])
def test_non_finite_gyro_or_accel_drops_the_sample(data):
    c = core()
    c.update(0.0, proc(accel=(0.0, 0.0, -1.0)))
    out = c.update(0.01, data)
    assert out.imu is None and c.nonfinite_dropped == 1
    assert c.accel_m_s2 == pytest.approx((0.0, 0.0, G))     # the last good accel is kept
    assert out.events and 'NaN/inf' in out.events[0].text


def test_non_finite_temperature_is_not_published():
    c = core()
    assert c.update(0.0, codec.Um7Data(temperature_c=math.nan)).temperature_c is None
    assert c.nonfinite_dropped == 1 and c.temperature_c is None
    assert c.update(0.1, codec.Um7Data(temperature_c=30.0)).temperature_c == 30.0


def test_status_warns_while_drops_continue_and_without_orientation():
    c = core(timeout_s=1.0)
    assert c.status(0.0, 0.5, True) == (True, 'no IMU data')
    c.update(0.0, codec.Um7Data(quaternion_xyzw=LEVEL_EAST))
    c.update(0.0, proc())
    assert c.status(0.1, 0.5, True) == (False, 'streaming')
    c.update(0.2, proc(gyro=(math.nan, 0.0, 0.0)))
    c.update(0.2, proc(gyro=(math.nan, 0.0, 0.0)))
    c.update(0.3, proc())
    warn, message = c.status(0.3, 0.5, True)
    assert warn and message == '2 packets with non-finite values dropped (2 in all)'
    assert c.status(0.4, 0.5, True) == (False, 'streaming')     # no new drops since
    assert c.status(0.4, 0.5, False) == (True, 'configuration not acknowledged')
    c.update(1.5, proc())
    assert c.status(1.5, 0.5, True)[1].startswith('no fresh orientation')
    assert c.status(2.1, 0.5, True) == (True, 'no IMU data')


def test_accel_unit_check_once_per_connection():
    chk = AccelUnitCheck(0.5, 1.5, 'g')
    # 1 m/s^2 at rest: the sensor reports m/s^2 while the parameter says g
    warnings = [chk.add(k * 0.1, (0.0, 0.0, 1.0), generation=1) for k in range(6)]
    assert warnings[:5] == [None] * 5 and "probably 'm/s2'" in warnings[5]
    assert chk.result == '|a| 1.00 m/s^2'
    assert chk.add(1.0, (0.0, 0.0, 1.0), generation=1) is None     # done for this connection
    assert chk.add(2.0, (0.0, 0.0, G), generation=2) is None       # a reconnect: again
    assert chk.add(2.5, (0.0, 0.0, G), generation=2) is None and chk.result == 'ok'
    upside = AccelUnitCheck(0.1, 1.5, 'g')
    upside.add(0.0, (0.0, 0.0, -G), 1)
    assert 'upside down' in upside.add(0.1, (0.0, 0.0, -G), 1)
    off = AccelUnitCheck(0.0, 1.5, 'g')
    assert off.add(0.0, (0.0, 0.0, 0.0), 1) is None and off.result == 'off'


def test_link_budget():
    config = Um7Config(200, 50, 1, True, 0.2, 0.5, 16.0, 230400)
    slow, fast = link_budget(config, 115200), link_budget(config, 230400)
    assert slow.need_bytes_per_s == pytest.approx(200 * (55 + 19) + 50 * 27 + 11)
    assert not slow.ok and '115200 baud carries 11520' in slow.warning()
    assert fast.ok and fast.warning() is None and fast.load == pytest.approx(0.7, abs=0.01)
