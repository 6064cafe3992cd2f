"""Shared fixtures of the agro_bringup tests.

- ``ros_context``: a private, initialized rclpy Context (shut down afterwards).
- ``spin_until``: ``spin_until(executor, predicate, timeout_s=5.0) -> bool``, spinning
  ``spin_once(timeout_sec=0.02)`` against a ``time.monotonic()`` deadline.
- ``synthetic_throw``: a factory of a synthetic throw as real rclpy messages
  ``[(topic, msg, log_time_ns)]`` plus the ground truth it was built from.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable

from agro_common import spinning
import numpy as np
import pytest


@pytest.fixture
def ros_context():
    import rclpy
    import rclpy.context
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    try:
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)


@pytest.fixture
def spin_until() -> Callable[..., bool]:
    def spin(executor: Any, predicate: Callable[[], bool], timeout_s: float = 10.0) -> bool:
        return spinning.spin_until(executor, predicate, timeout_s, period_s=0.02)
    return spin


@dataclasses.dataclass
class SyntheticThrow:
    """A synthetic throw: messages and the truth they encode."""

    messages: list[tuple[str, Any, int]]
    imu_period_s: float
    release_time_s: float            # first IMU sample in free fall
    touchdown_time_s: float          # first IMU sample of the impact
    roll_deg_before_touchdown: float  # at the last sample before the impact
    pitch_deg_before_touchdown: float
    rate_rad_s_before_touchdown: float
    settle_time_s: float | None      # first sample from which |roll|,|pitch| <= 2 deg
    peak_accel_g: float
    peak_wheel_torque_nm: float
    peak_wheel_speed_rad_s: float
    saturated_samples: int


def _stamp(msg: Any, t_s: float) -> None:
    ns = int(round(t_s * 1e9))
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)


def make_synthetic_throw(*, controlled: bool = True, with_touchdown_event: bool = True,
                         imu_rate_hz: float = 200.0, t0_s: float = 100.0,
                         roll0_deg: float = 25.0, pitch0_deg: float = -15.0,
                         release_after_s: float = 0.5, fall_s: float = 0.45,
                         total_s: float = 1.5) -> SyntheticThrow:
    """Rest (1 g), then free fall, then an impact of 8 g for three samples, then rest.

    In the free fall the attitude decays to level (controlled) or drifts (uncontrolled).
    """
    from agro_msgs.msg import AttitudeControllerState, Mode, Touchdown, WheelCommand
    from agro_common.rotations import quat_from_euler
    from sensor_msgs.msg import Imu, JointState

    g = 9.80665
    dt = 1.0 / imu_rate_hz
    n = int(round(total_s / dt))
    t = t0_s + dt * np.arange(n)
    i_rel = int(round(release_after_s / dt))
    i_td = i_rel + int(round(fall_s / dt))
    tau_s = 0.08
    msgs: list[tuple[str, Any, int]] = []
    roll = np.full(n, math.radians(roll0_deg))
    pitch = np.full(n, math.radians(pitch0_deg))
    rate = np.zeros((n, 3))
    for i in range(i_rel, n):
        s = (i - i_rel) * dt if i < i_td else (i_td - 1 - i_rel) * dt
        if controlled:
            decay = math.exp(-s / tau_s)
            roll[i] = math.radians(roll0_deg) * decay
            pitch[i] = math.radians(pitch0_deg) * decay
            if i < i_td:
                rate[i] = [-roll[i] / tau_s, -pitch[i] / tau_s, 0.0]
        else:
            roll[i] = math.radians(roll0_deg) + 0.5 * s
            pitch[i] = math.radians(pitch0_deg) - 0.3 * s
            if i < i_td:
                rate[i] = [0.5, -0.3, 0.0]
    accel = np.zeros((n, 3))
    accel[:i_rel, 2] = g
    accel[i_rel:i_td] = [0.01 * g, -0.02 * g, 0.03 * g]
    accel[i_td:i_td + 3, 2] = 8.0 * g
    accel[i_td + 3:, 2] = g
    q = quat_from_euler(roll, pitch, np.zeros(n))
    modes = [(t[0] - 0.2, Mode.GROUND), (t[i_rel + 2], Mode.FREEFALL),
             (t[i_td + 1], Mode.LANDING), (t[i_td + 60], Mode.GROUND)]
    mode_i = 0
    peak_torque = 0.0
    peak_speed = 0.0
    saturated = 0
    wheel_speed = np.zeros(4)
    for i in range(n):
        log_ns = int(round(t[i] * 1e9)) + 300_000
        while mode_i < len(modes) and modes[mode_i][0] <= t[i]:
            m = Mode(state=modes[mode_i][1], armed=True, reason='synthetic')
            _stamp(m, modes[mode_i][0])
            msgs.append(('/mode', m, int(round(modes[mode_i][0] * 1e9)) + 200_000))
            mode_i += 1
        imu = Imu()
        _stamp(imu, t[i])
        imu.header.frame_id = 'imu_link'
        imu.orientation.x, imu.orientation.y, imu.orientation.z, imu.orientation.w = (
            float(v) for v in q[i])
        imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z = (
            float(v) for v in rate[i])
        imu.linear_acceleration.x, imu.linear_acceleration.y, imu.linear_acceleration.z = (
            float(v) for v in accel[i])
        msgs.append(('/imu/data', imu, log_ns))
        in_flight = i_rel + 2 <= i < i_td + 1
        torques = [0.0] * 4
        if in_flight:
            base = 3.0 * (roll[i] + pitch[i]) if controlled else 0.0
            torques = [max(-2.0, min(2.0, base * s)) for s in (1.0, -1.0, 0.5, -0.5)]
            state = AttitudeControllerState(saturated=any(abs(v) >= 2.0 for v in torques))
            _stamp(state, t[i])
            state.commanded_torque.x = -75.0 * roll[i] if controlled else 0.0
            state.commanded_torque.y = -75.0 * pitch[i] if controlled else 0.0
            state.wheel_torque = torques
            state.wheel_torque_unsaturated = torques
            saturated += int(state.saturated)
            msgs.append(('/attitude/state', state, log_ns + 100_000))
            peak_torque = max(peak_torque, *(abs(v) for v in torques))
            wheel_speed += np.asarray(torques) * dt / 0.002
        else:
            wheel_speed *= 0.9
        cmd = WheelCommand(mode=WheelCommand.MODE_TORQUE if in_flight
                           else WheelCommand.MODE_VELOCITY, setpoint=torques)
        _stamp(cmd, t[i])
        msgs.append(('/wheels/command', cmd, log_ns + 150_000))
        if i % 2 == 0:  # two drivers, two wheels each
            for names, idx in ((['front_right', 'front_left'], [0, 1]),
                               (['rear_left', 'rear_right'], [2, 3])):
                js = JointState(name=names, velocity=[float(wheel_speed[k]) for k in idx])
                _stamp(js, t[i])
                msgs.append(('/wheels/state', js, log_ns + 200_000))
                peak_speed = max(peak_speed, *(abs(wheel_speed[k]) for k in idx))
    if with_touchdown_event:
        td = Touchdown(release_time=float(t[i_rel] - 0.5 * dt),
                       touchdown_time=float(t[i_td] - 0.5 * dt),
                       roll=float(roll[i_td - 1]), pitch=float(pitch[i_td - 1]),
                       first_wheel=2, first_wheel_name='rear_left',
                       contact_time=[t[i_td], t[i_td] + 0.004, t[i_td] - 0.002, math.nan],
                       contact_spread=0.006, peak_accel_g=8.1, max_penetration=0.002)
        _stamp(td, t[i_td] - 0.5 * dt)
        msgs.append(('/sim/touchdown', td, int(round((t[i_td] + 0.5) * 1e9))))
    msgs.sort(key=lambda m: m[2])
    within = (np.abs(np.degrees(roll[i_rel:i_td])) <= 2.0) & (
        np.abs(np.degrees(pitch[i_rel:i_td])) <= 2.0)
    settle = None
    if within[-1]:
        outside = np.nonzero(~within)[0]
        k = int(outside[-1]) + 1 if len(outside) else 0
        settle = float(t[i_rel + k] - t[i_rel])
    return SyntheticThrow(
        messages=msgs, imu_period_s=dt, release_time_s=float(t[i_rel]),
        touchdown_time_s=float(t[i_td]),
        roll_deg_before_touchdown=math.degrees(roll[i_td - 1]),
        pitch_deg_before_touchdown=math.degrees(pitch[i_td - 1]),
        rate_rad_s_before_touchdown=float(np.linalg.norm(rate[i_td - 1])),
        settle_time_s=settle, peak_accel_g=8.0, peak_wheel_torque_nm=peak_torque,
        peak_wheel_speed_rad_s=peak_speed, saturated_samples=saturated)


@pytest.fixture
def synthetic_throw() -> Callable[..., SyntheticThrow]:
    return make_synthetic_throw
