"""Pictures of a throw.

The robot falling and levelling, as an animation (GIF, or MP4 where an ffmpeg writer
exists) or as a filmstrip PNG of a few instants, controller runs side by side, with the
time and roll/pitch drawn in (the way the paper shows its drop).

The pose comes from the simulator's ground truth (``/sim/odom``) when the bag has it, else
from the IMU orientation alone (the robot then turns in place: a real robot bag has no
position). Steering and wheel spin come from ``/steering/state`` and ``/wheels/state``.
The drawing is :mod:`agro_control.robot_shapes`, the same shapes the live 3D markers use.
"""
from __future__ import annotations

import dataclasses
import math
import os
import shutil
from typing import Any, Iterable, Optional, Sequence

import numpy as np

from agro_common import topic_names as tn
from agro_common.robot_model import WHEEL_NAMES, RobotParams
from agro_control.robot_shapes import Shape, box_corners, cylinder_rims, robot_shapes
from agro_common.rotations import euler_from_quat


class AnimationError(Exception):
    """Nothing to draw, or no writer for the file type; the message is one line."""


@dataclasses.dataclass
class Track:
    """One run's pose history. Times [s] from the start of the recording."""

    label: str
    t_s: np.ndarray
    position_m: np.ndarray         # (n, 3)
    quat_xyzw: np.ndarray          # (n, 4)
    steering_rad: np.ndarray       # (n, 4)
    wheel_angle_rad: np.ndarray    # (n, 4)
    from_ground_truth: bool
    start_s: float = 0.0
    """The time (on the clock the messages were given on) that ``t_s`` counts from [s]."""

    def at(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Return the pose at ``t_s`` (the last sample at or before it)."""
        i = int(np.clip(np.searchsorted(self.t_s, t_s, side='right') - 1, 0, len(self.t_s) - 1))
        return self.position_m[i], self.quat_xyzw[i], self.steering_rad[i], \
            self.wheel_angle_rad[i]


class TrackBuilder:
    """Collects the messages a track needs, from a bag or a live run.

    :param topics: absolute topic names of odometry, IMU, steering and wheel states (bags
        recorded under a namespace name theirs).
    """

    def __init__(self, label: str, *, odom_topic: str = tn.absolute(tn.SIM_ODOM_TOPIC),
                 imu_topic: str = tn.absolute(tn.IMU_TOPIC),
                 steering_topic: str = tn.absolute(tn.STEERING_STATE_TOPIC),
                 wheel_topic: str = tn.absolute(tn.WHEEL_STATE_TOPIC),
                 rest_height_m: float = 0.0) -> None:
        self.label = label
        self._topics = {odom_topic: 'odom', imu_topic: 'imu', steering_topic: 'steering',
                        wheel_topic: 'wheels'}
        self._odom: list[list[float]] = []
        self._imu: list[list[float]] = []
        self._joint: dict[str, list[list[float]]] = {'steering': [], 'wheels': []}
        self._last = {'steering': [0.0] * 4, 'wheels': [0.0] * 4}
        self._t0_ns: Optional[int] = None
        self._rest_height_m = rest_height_m

    def add(self, topic: str, msg: Any, log_time_ns: int) -> None:
        """Take one message (``log_time_ns``: its receive time [ns])."""
        kind = self._topics.get(topic)
        if kind is None:
            return
        if self._t0_ns is None:
            self._t0_ns = log_time_ns
        t = (log_time_ns - self._t0_ns) * 1e-9
        if kind == 'odom':
            p, q = msg.pose.pose.position, msg.pose.pose.orientation
            self._odom.append([t, p.x, p.y, p.z, q.x, q.y, q.z, q.w])
        elif kind == 'imu':
            q = msg.orientation
            if msg.orientation_covariance[0] >= 0.0:      # REP-145: -1 = no orientation
                self._imu.append([t, q.x, q.y, q.z, q.w])
        else:
            last = self._last[kind]
            names = list(msg.name) or list(WHEEL_NAMES)
            for name, v in zip(names, msg.position):
                if name in WHEEL_NAMES and math.isfinite(v):
                    last[WHEEL_NAMES.index(name)] = float(v)
            self._joint[kind].append([t, *last])

    def build(self) -> Track:
        """Return the track, on the pose samples' time base.

        AnimationError with nothing to draw.
        """
        truth = len(self._odom) > 0
        poses = np.array(self._odom if truth else self._imu, dtype=float)
        if poses.size == 0:
            raise AnimationError(f'{self.label}: no /sim/odom and no IMU orientation to draw')
        t = poses[:, 0]
        if truth:
            pos, quat = poses[:, 1:4], poses[:, 4:8]
        else:
            pos = np.tile([0.0, 0.0, self._rest_height_m], (len(t), 1))
            quat = poses[:, 1:5]

        def hold(kind: str) -> np.ndarray:
            rows = np.array(self._joint[kind], dtype=float)
            if rows.size == 0:
                return np.zeros((len(t), 4))
            idx = np.clip(np.searchsorted(rows[:, 0], t, side='right') - 1, 0, len(rows) - 1)
            return rows[idx, 1:5]

        return Track(self.label, t, pos, quat, hold('steering'), hold('wheels'), truth,
                     start_s=(self._t0_ns or 0) * 1e-9)


def track_from_messages(label: str, messages: Iterable[tuple[str, Any, int]],
                        **topics: Any) -> Track:
    """Return a track from ``(topic, message, log_time_ns)`` triples (BagReader.decoded())."""
    builder = TrackBuilder(label, **topics)
    for topic, msg, t_ns in messages:
        builder.add(topic, msg, t_ns)
    return builder.build()


# --------------------------------------------------------------------------------------
# drawing

_FACES = ((0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5))
_COLOURS = {'chassis': '#3373cc', 'bracket': '#8c8c8c', 'wheel': '#222222',
            'spoke': '#f29a1a', 'pillar': '#4d4d4d', 'handle': '#b3b3b3'}


def _polygons(shapes: Sequence[Shape]) -> tuple[list[np.ndarray], list[str]]:
    polys, colours = [], []
    for s in shapes:
        if s.kind == 'box':
            c = box_corners(s)
            for f in _FACES:
                polys.append(c[list(f)])
                colours.append(_COLOURS[s.part])
        else:
            rims = cylinder_rims(s, 14)
            for rim in rims:
                polys.append(rim)
                colours.append(_COLOURS[s.part])
            n = rims.shape[1]
            for k in range(n):
                polys.append(np.array([rims[0, k], rims[0, (k + 1) % n],
                                       rims[1, (k + 1) % n], rims[1, k]]))
                colours.append(_COLOURS[s.part])
    return polys, colours


def _draw(ax: Any, robot: RobotParams, track: Track, t_s: float, t_label_s: float) -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection
    pos, quat, steer, spin = track.at(t_s)
    polys, colours = _polygons(robot_shapes(robot, pos, quat, steer, spin))
    ax.cla()
    span = 0.45                       # the view follows the robot; the floor shows as a grid
    cx, cy, cz = pos[0], pos[1], max(pos[2], span - 0.1)
    ax.set_xlim(cx - span, cx + span)
    ax.set_ylim(cy - span, cy + span)
    ax.set_zlim(cz - span, cz + span)
    ax.set_box_aspect((1, 1, 1))
    if cz - span <= 0.0:
        ticks = np.linspace(-span, span, 7)
        gx, gy = np.meshgrid(cx + ticks, cy + ticks)
        ax.plot_wireframe(gx, gy, np.zeros_like(gx), color='#6a8f5a', linewidth=0.5)
    ax.add_collection3d(Poly3DCollection(polys, facecolors=colours, edgecolors='#00000040',
                                         linewidths=0.3))
    roll, pitch, _ = np.degrees(euler_from_quat(quat))
    height = f'  z {pos[2]:.2f} m' if track.from_ground_truth else ''
    ax.set_title(f'{track.label}\nt = {t_label_s:+.2f} s{height}\nroll {roll:+5.1f}  '
                 f'pitch {pitch:+5.1f} deg', fontsize=8)
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_zticks([])
    ax.view_init(elev=15, azim=-55)


def _check_output(path: str, kinds: tuple[str, ...]) -> str:
    ext = os.path.splitext(path)[1].lower()
    if ext not in kinds:
        raise AnimationError(f'{path}: the file name must end in {" or ".join(kinds)}')
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        raise AnimationError(f'{path}: folder {parent} does not exist')
    if os.path.isdir(path):
        raise AnimationError(f'{path} is a folder')
    if ext == '.mp4' and shutil.which('ffmpeg') is None:
        raise AnimationError(f'{path}: no MP4 writer here (ffmpeg is not installed); '
                             'use a .gif name')
    return ext


def check_animation_path(path: str) -> None:
    """Check that an animation can be written at ``path``.

    AnimationError (one line) unless an animation can be written at ``path``: a .gif
    or a .mp4 where ffmpeg exists, in an existing folder (checked before a run starts).
    """
    _check_output(path, ('.gif', '.mp4'))


def check_filmstrip_path(path: str) -> None:
    """AnimationError (one line) unless a filmstrip PNG can be written at ``path``."""
    _check_output(path, ('.png',))


def animate(robot: RobotParams, tracks: Sequence[Track], path: str, *, t_from_s: float,
            t_to_s: float, release_s: float = 0.0, frames_per_s: float = 40.0,
            playback_fps: float = 10.0) -> int:
    """Write an animation of ``tracks`` side by side from ``t_from_s`` to ``t_to_s``.

    Times are on the tracks' base; the label shows time since ``release_s``.
    ``frames_per_s`` frames per second of the throw, played at ``playback_fps`` (4x slow
    motion by default). Returns the number of frames.
    """
    ext = _check_output(path, ('.gif', '.mp4'))
    if not tracks or t_to_s <= t_from_s:
        raise AnimationError('nothing to animate: no track or an empty time range')
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from matplotlib import animation

    frames = max(2, int(round((t_to_s - t_from_s) * frames_per_s)) + 1)
    times = np.linspace(t_from_s, t_to_s, frames)
    fig = plt.figure(figsize=(3.2 * len(tracks), 3.8), dpi=80)
    axes = [fig.add_subplot(1, len(tracks), k + 1, projection='3d') for k in range(len(tracks))]

    def frame(j: int) -> list:
        for ax, tr in zip(axes, tracks):
            _draw(ax, robot, tr, times[j], times[j] - release_s)
        return []

    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.0, top=0.84, wspace=0.0)
    anim = animation.FuncAnimation(fig, frame, frames=frames, blit=False)
    writer = animation.PillowWriter(fps=playback_fps) if ext == '.gif' else \
        animation.FFMpegWriter(fps=playback_fps)
    try:
        with np.errstate(over='ignore', invalid='ignore'):   # mplot3d's projection
            anim.save(path, writer=writer)
    except OSError as exc:
        raise AnimationError(f'{path}: cannot write ({exc.strerror or exc})') from None
    finally:
        plt.close(fig)
    return frames


def filmstrip(robot: RobotParams, tracks: Sequence[Track], path: str, *,
              instants_s: Sequence[float], release_s: float = 0.0) -> None:
    """Return a still PNG.

    One row per track, one column per instant (times on the tracks' base).
    """
    _check_output(path, ('.png',))
    if not tracks or not instants_s:
        raise AnimationError('nothing to draw: no track or no instant')
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    rows, cols = len(tracks), len(instants_s)
    fig = plt.figure(figsize=(2.6 * cols, 2.8 * rows), dpi=90)
    for r, tr in enumerate(tracks):
        for c, t in enumerate(instants_s):
            ax = fig.add_subplot(rows, cols, r * cols + c + 1, projection='3d')
            _draw(ax, robot, tr, t, t - release_s)
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.0, top=0.92, wspace=0.0, hspace=0.15)
    try:
        with np.errstate(over='ignore', invalid='ignore'):
            fig.savefig(path)
    except OSError as exc:
        raise AnimationError(f'{path}: cannot write ({exc.strerror or exc})') from None
    finally:
        plt.close(fig)


# --------------------------------------------------------------------------------------
# a throw's pictures (agro throw / agro report --animate, --filmstrip)

BEFORE_RELEASE_S = 0.2
"""Shown before the release [s]."""
AFTER_TOUCHDOWN_S = 0.4
"""Shown after the last touchdown at least [s] ..."""
TO_REST_MAX_S = 5.0
"""... and on to the end of the record (the run stops once the robot is at rest), at most
this long after it [s] (the sim's ``rest_limit_s``)."""
PICTURE_FRAMES_PER_S = 25.0
"""Frames per second of throw time in ``--animate`` (played at 10 fps: 2.5x slow motion)."""


def from_release(track: Track, release_s: Optional[float]) -> Track:
    """Count the track's times from ``release_s``.

    The track with its times counted from ``release_s`` (on the clock its messages
    were given on; None: from its first sample).
    """
    shift = 0.0 if release_s is None else release_s - track.start_s
    return dataclasses.replace(track, t_s=track.t_s - shift, start_s=track.start_s + shift)


def throw_window_s(tracks: Sequence[Track], touchdowns_s: Sequence[Optional[float]]
                   ) -> tuple[float, float]:
    """Give the time range to draw on tracks counted from their release.

    The time range to draw on tracks counted from their release: a little before the
    release to the end of the record, at rest (at most TO_REST_MAX_S after the last
    touchdown; the tracks' end without one).
    """
    end = max(float(tr.t_s[-1]) for tr in tracks)
    falls = [td for td in touchdowns_s if td is not None]
    t_to = min(end, max(falls) + max(AFTER_TOUCHDOWN_S, TO_REST_MAX_S)) if falls else end
    t_from = max(-BEFORE_RELEASE_S, min(float(tr.t_s[0]) for tr in tracks))
    if t_to <= t_from:
        raise AnimationError('nothing to draw: the recording ends before the release')
    return t_from, t_to


def throw_pictures(robot: RobotParams, runs: Sequence[tuple[Track, Optional[float],
                                                            Optional[float]]], *,
                   animation: Optional[str] = None, strip: Optional[str] = None,
                   frames_per_s: float = PICTURE_FRAMES_PER_S) -> list[str]:
    """Write the animation and/or filmstrip of one or more runs side by side.

    :param runs: ``(track, release_s, touchdown_s)`` per run, the times on the clock of the
        track's messages (None: not found).
    :returns: one line per file written.
    """
    tracks = [from_release(tr, rel) for tr, rel, _ in runs]
    falls = [None if td is None or rel is None else td - rel for _, rel, td in runs]
    t_from, t_to = throw_window_s(tracks, falls)
    out = []
    if animation:
        n = animate(robot, tracks, animation, t_from_s=t_from, t_to_s=t_to,
                    frames_per_s=frames_per_s)
        out.append(f'animation: {os.path.abspath(animation)} ({n} frames, '
                   f'{t_from:+.2f} to {t_to:+.2f} s from release)')
    if strip:
        known = [f for f in falls if f is not None]
        fall = max(known) if known else t_to
        instants = [0.0, fall / 3.0, 2.0 * fall / 3.0, fall,
                    min(fall + 0.5 * AFTER_TOUCHDOWN_S, t_to), t_to]     # the last: at rest
        filmstrip(robot, tracks, strip, instants_s=instants)
        out.append(f'filmstrip: {os.path.abspath(strip)}')
    return out
