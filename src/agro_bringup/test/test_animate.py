"""Pictures of a throw.

An animation and a filmstrip from recorded messages, and a clear refusal where no
picture can be made.
"""
import math

import numpy as np
import pytest
from nav_msgs.msg import Odometry
from PIL import Image
from sensor_msgs.msg import Imu, JointState

from agro_bringup.animate import (AnimationError, animate, filmstrip, track_from_messages)
from agro_common.robot_model import WHEEL_NAMES
from agro_bringup.param_files import robot_params
from agro_common.rotations import quat_from_euler

ROBOT = robot_params()


def _messages(n=40, dt=0.02, with_odom=True):
    """Return a robot falling from 1 m, rolling level, steering at 45 deg, wheels spinning."""
    out = []
    for k in range(n):
        t_ns = 1_000_000_000 + int(k * dt * 1e9)
        roll = math.radians(20.0) * (1 - k / n)
        q = quat_from_euler(roll, 0.0, 0.0)
        if with_odom:
            odom = Odometry()
            odom.pose.pose.position.z = max(1.0 - 0.5 * 9.8 * (k * dt) ** 2, 0.1)
            (odom.pose.pose.orientation.x, odom.pose.pose.orientation.y,
             odom.pose.pose.orientation.z, odom.pose.pose.orientation.w) = (float(v) for v in q)
            out.append(('/sim/odom', odom, t_ns))
        imu = Imu()
        (imu.orientation.x, imu.orientation.y, imu.orientation.z,
         imu.orientation.w) = (float(v) for v in q)
        out.append(('/imu/data', imu, t_ns))
        st = JointState(name=list(WHEEL_NAMES), position=[0.785, -0.785, 0.785, -0.785])
        out.append(('/steering/state', st, t_ns))
        wh = JointState(name=list(WHEEL_NAMES), position=[k * 0.3] * 4)
        out.append(('/wheels/state', wh, t_ns))
    return out


def test_track_follows_the_recording():
    tr = track_from_messages('on', _messages())
    assert tr.from_ground_truth and len(tr.t_s) == 40
    pos, quat, steer, spin = tr.at(0.5)
    assert pos[2] < 1.0 and np.allclose(steer, [0.785, -0.785, 0.785, -0.785])
    assert spin[0] == pytest.approx(25 * 0.3)
    imu_only = track_from_messages('robot', _messages(with_odom=False))
    assert not imu_only.from_ground_truth and np.allclose(imu_only.position_m[:, 2], 0.0)


def test_gif_and_filmstrip(tmp_path):
    tracks = [track_from_messages('on', _messages()), track_from_messages('off', _messages())]
    gif = tmp_path / 'throw.gif'
    frames = animate(ROBOT, tracks, str(gif), t_from_s=0.0, t_to_s=0.5, frames_per_s=10)
    with Image.open(gif) as im:
        assert im.n_frames == frames == 6
        assert im.size[0] > im.size[1], 'two runs side by side'
    png = tmp_path / 'strip.png'
    filmstrip(ROBOT, tracks, str(png), instants_s=[0.0, 0.3, 0.7])
    with Image.open(png) as im:
        w, h = im.size
        assert w > h > 0


@pytest.mark.parametrize('name,words', [
    ('throw.txt', 'must end in .gif or .mp4'),
    ('no/such/dir/throw.gif', 'does not exist'),
])
def test_bad_output_refused(tmp_path, name, words):
    tracks = [track_from_messages('on', _messages())]
    with pytest.raises(AnimationError, match=words):
        animate(ROBOT, tracks, str(tmp_path / name), t_from_s=0.0, t_to_s=0.5)


def test_nothing_to_draw():
    with pytest.raises(AnimationError, match='no /sim/odom and no IMU'):
        track_from_messages('empty', [])
