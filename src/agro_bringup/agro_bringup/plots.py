"""Throw plots (PNG, matplotlib Agg): the paper's Figs. 6 and 9 as a user expects them.

Six stacked panels against time from release [s]: roll and pitch [deg], their body rates
[deg/s], the commanded base torques tau_x, tau_y [N m], the four wheel torques [N m], each
wheel's steering angle [deg] against the servo range and each wheel's speed [rad/s]
against the no-load speed (the limits drawn dashed when the robot parameters are given),
with a vertical line at each run's touchdown. Given several runs (controller off, pd,
min-time) they are overlaid: one colour per signal, one line style per run.
"""
from __future__ import annotations

import os
import textwrap
from typing import Any, Optional

import matplotlib

matplotlib.use('Agg')

from agro_common.robot_model import WHEEL_NAMES  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .metrics import detect_events, ThrowSeries, WHEEL_MODE_TORQUE  # noqa: E402

RUN_STYLES = ('-', '--', ':', '-.')
"""Line style of the 1st, 2nd, ... run."""

SIGNAL_COLOURS = ('tab:blue', 'tab:orange', 'tab:green', 'tab:red')

MARGIN_BEFORE_S = 0.1
"""Time shown before release [s]."""
TO_REST_MAX_S = 5.0
"""Time shown after the last touchdown: on to the end of the record (the run stops once the
robot is at rest), at most this long [s] (the sim's ``rest_limit_s``)."""

FIGURE_SIZE_IN = (9.0, 14.0)
TITLE_FONT_PT = 12.0
TITLE_CHAR_WIDTH = 0.6
"""Width of an average title character, in font sizes (DejaVu Sans is about 0.55)."""


def wrap_title(title: str, width_in: float = FIGURE_SIZE_IN[0],
               font_pt: float = TITLE_FONT_PT) -> str:
    """Break the title into lines that fit a figure ``width_in`` wide.

    A scenario's description is longer than one line.
    """
    chars = max(int(width_in * 72.0 * 0.95 / (TITLE_CHAR_WIDTH * font_pt)), 20)
    return '\n'.join(textwrap.wrap(title, chars, break_long_words=True)) or title


def _wheel_torques(series: ThrowSeries) -> tuple[np.ndarray, np.ndarray]:
    """Commanded wheel torques: /attitude/state if present, else torque-mode commands."""
    if len(series.att_t_s):
        return series.att_t_s, series.att_wheel_torque_nm
    torque = series.cmd_mode == WHEEL_MODE_TORQUE
    return series.cmd_t_s[torque], series.cmd_setpoint[torque]


def plot_throw(runs: dict[str, ThrowSeries], path: str | os.PathLike[str], *,
               title: Optional[str] = None, robot: Optional[Any] = None) -> str:
    """Draw one or more throws into a PNG file.

    :param runs: ``{label: series}``, e.g. ``{'controlled': a, 'uncontrolled': b}``; the
        time axis of each starts at its own IMU release (first sample if none found).
    :param path: the PNG file to write (directories are created).
    :param title: figure title (default: the run labels), wrapped to the figure's width.
    :param robot: the robot parameters (agro_common.robot_model.RobotParams): the steering
        range and the no-load speed are drawn as the limits of their panels.
    :returns: the path written.
    :raises ValueError: no runs, or a run without IMU samples.
    :raises OSError: the file cannot be written.
    """
    fig = draw_throw(runs, title=title, robot=robot)
    out = os.fspath(path)
    try:
        os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
        fig.savefig(out, dpi=110, format='png')
    finally:
        plt.close(fig)
    return out


def draw_throw(runs: dict[str, ThrowSeries], *, title: Optional[str] = None,
               robot: Optional[Any] = None) -> Figure:
    """Return the figure of :func:`plot_throw`, not saved (the caller closes it)."""
    if not runs:
        raise ValueError('plot_throw needs at least one run')
    fig, axes = plt.subplots(6, 1, sharex=True, figsize=FIGURE_SIZE_IN,
                             constrained_layout=True)
    ax_att, ax_rate, ax_tau, ax_wheel, ax_steer, ax_speed = axes
    t_min, t_max = -MARGIN_BEFORE_S, 0.0
    for k, (label, s) in enumerate(runs.items()):
        if len(s.imu_t_s) == 0:
            plt.close(fig)
            raise ValueError(f"run '{label}' has no IMU samples to plot")
        style = RUN_STYLES[k % len(RUN_STYLES)]
        ev = detect_events(s)
        t0 = float(s.imu_t_s[ev.release_index if ev.release_index is not None else 0])
        t = s.imu_t_s - t0
        t_max = max(t_max, float(t[-1]) if ev.touchdown_index is None
                    else min(float(t[-1]), float(t[ev.touchdown_index]) + TO_REST_MAX_S))
        rp_deg = np.degrees(s.roll_pitch_rad)
        rates_deg_s = np.degrees(s.imu_gyro_rad_s)
        suffix = f' ({label})' if len(runs) > 1 else ''
        ax_att.plot(t, rp_deg[:, 0], style, color=SIGNAL_COLOURS[0], label='roll' + suffix)
        ax_att.plot(t, rp_deg[:, 1], style, color=SIGNAL_COLOURS[1], label='pitch' + suffix)
        ax_rate.plot(t, rates_deg_s[:, 0], style, color=SIGNAL_COLOURS[0],
                     label='roll rate p' + suffix)
        ax_rate.plot(t, rates_deg_s[:, 1], style, color=SIGNAL_COLOURS[1],
                     label='pitch rate q' + suffix)
        if len(s.att_t_s):
            ta = s.att_t_s - t0
            ax_tau.plot(ta, s.att_commanded_torque_nm[:, 0], style, color=SIGNAL_COLOURS[0],
                        label=r'$\tau_x$' + suffix)
            ax_tau.plot(ta, s.att_commanded_torque_nm[:, 1], style, color=SIGNAL_COLOURS[1],
                        label=r'$\tau_y$' + suffix)
        tw, torques = _wheel_torques(s)
        for i, wheel in enumerate(WHEEL_NAMES):
            if len(tw):
                # decreasing widths keep wheels with equal torques (diagonal pairs) visible
                ax_wheel.step(tw - t0, torques[:, i], style, where='post',
                              color=SIGNAL_COLOURS[i], linewidth=2.4 - 0.5 * i,
                              label=wheel + suffix)
        for i, wheel in enumerate(WHEEL_NAMES):
            width = 2.0 - 0.4 * i
            if len(s.steer_t_s):
                ax_steer.plot(s.steer_t_s - t0, np.degrees(s.steering_rad[:, i]), style,
                              color=SIGNAL_COLOURS[i], linewidth=width, label=wheel + suffix)
            if len(s.wheel_t_s):
                ax_speed.plot(s.wheel_t_s - t0, s.wheel_velocity_rad_s[:, i], style,
                              color=SIGNAL_COLOURS[i], linewidth=width, label=wheel + suffix)
        if ev.touchdown_index is not None:
            t_td = float(t[ev.touchdown_index])
            for ax in axes:
                ax.axvline(t_td, color='k', linestyle=style, linewidth=1.0, alpha=0.7,
                           label=f'touchdown{suffix}' if ax is ax_att else None)
    ax_att.set_ylabel('angle [deg]')
    ax_att.set_title('roll and pitch')
    ax_rate.set_ylabel('rate [deg/s]')
    ax_rate.set_title('body rates')
    ax_tau.set_ylabel('torque [N m]')
    ax_tau.set_title('commanded base torque')
    ax_wheel.set_ylabel('torque [N m]')
    ax_wheel.set_title('wheel torques')
    ax_steer.set_ylabel('angle [deg]')
    ax_steer.set_title('steering angles' + (' (servo range dashed)' if robot else ''))
    ax_speed.set_ylabel('speed [rad/s]')
    ax_speed.set_title('wheel speeds' + (' (no-load speed dashed)' if robot else ''))
    ax_speed.set_xlabel('time from release [s]')
    if robot is not None:
        for v in (robot.steering_min_rad, robot.steering_max_rad):
            ax_steer.axhline(float(np.degrees(v)), color='k', linestyle='--', linewidth=0.9,
                             alpha=0.6)
        for v in (-robot.motor_no_load_speed_rad_s, robot.motor_no_load_speed_rad_s):
            ax_speed.axhline(float(v), color='k', linestyle='--', linewidth=0.9, alpha=0.6)
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.axhline(0.0, color='0.6', linewidth=0.6)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc='best', fontsize=7, ncol=min(len(runs), 3))
        else:
            ax.text(0.5, 0.5, 'no data', transform=ax.transAxes, ha='center', va='center',
                    color='0.5')
    ax_speed.set_xlim(t_min, max(t_max, t_min + 0.1))
    fig.suptitle(wrap_title(title or 'AGRO throw: ' + ' vs '.join(runs)),
                 fontsize=TITLE_FONT_PT)
    return fig
