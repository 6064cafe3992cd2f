"""JointReader: wheel values from JointState messages as the drivers and the sim send them."""
import math

import numpy as np

from agro_control.msg_conv import JointReader
from agro_common.robot_model import WHEEL_NAMES


def test_two_boards_each_sending_two_wheels_give_all_four_in_wheel_order():
    reader = JointReader()
    # odrive_front and odrive_rear: two wheels each, in the board's own axis order
    assert reader.read(['front_left', 'front_right'], [2.0, 1.0]) is None
    got = reader.read(['rear_left', 'rear_right'], [3.0, 4.0])
    assert list(got) == [1.0, 2.0, 3.0, 4.0]          # FR, FL, RL, RR
    got = reader.read(['front_right', 'front_left'], [10.0, 20.0])   # front updates alone
    assert list(got) == [10.0, 20.0, 3.0, 4.0]


def test_one_message_with_all_wheels_and_other_joints_in_any_order():
    reader = JointReader()
    names = ['camera_tilt'] + list(reversed(WHEEL_NAMES))
    got = reader.read(names, [9.0, 4.0, 3.0, 2.0, 1.0])
    assert list(got) == [1.0, 2.0, 3.0, 4.0]


def test_bad_messages_are_ignored_and_the_last_values_kept():
    reader = JointReader()
    good = reader.read(list(WHEEL_NAMES), [1.0, 2.0, 3.0, 4.0])
    assert reader.read(list(WHEEL_NAMES), [1.0, 2.0]) is not None          # lengths disagree
    got = reader.read(['front_right', 'front_left'], [math.nan, 5.0])      # not finite
    assert np.array_equal(got, good)
    got[0] = 99.0                                     # a copy: the caller cannot corrupt it
    assert reader.read(['rear_right'], [7.0])[0] == 1.0


def test_imu_finite_finds_any_nan_or_inf():
    from sensor_msgs.msg import Imu
    from agro_control.msg_conv import imu_finite
    msg = Imu()
    msg.orientation.w = 1.0
    assert imu_finite(msg)
    for field, attr in (('orientation', 'x'), ('angular_velocity', 'z'),
                        ('linear_acceleration', 'y')):
        for bad in (float('nan'), float('inf')):
            m = Imu()
            setattr(getattr(m, field), attr, bad)
            assert not imu_finite(m), (field, bad)
