"""One simulated throw through the whole ROS graph, recorded in memory and optionally as a bag.

The graph is sim + mode manager + attitude controller on sim time, in one process.
"""
from __future__ import annotations

import dataclasses
import sys
import time
from typing import Any, Callable, Optional

from geometry_msgs.msg import Twist
from rclpy.node import Node

from agro_bringup.graph import GraphRunner
from agro_bringup.metrics import (SERIES_TOPICS, SeriesBuilder, ThrowSeries,
                                  compute_figures)
from agro_bringup.msgdefs import message_class
from agro_bringup.recorder_node import TOPIC_TABLE, adapted_qos
from agro_common import interfaces as io
from agro_control.msg_conv import stamp_s
from agro_msgs.msg import Touchdown
from agro_sim.scenarios import Scenario, apply_overrides, get_scenario

@dataclasses.dataclass(frozen=True)
class ThrowOptions:
    """What to throw and how.

    ``overrides`` are ``(name, value)`` pairs of :data:`agro_sim.scenarios.OVERRIDES`
    (the sim node's parameters of the same names); what is not given keeps the
    scenario's value. ``mode`` are ``(name, value)`` pairs of mode manager parameters
    (``(('freefall_still_time_s', 0.0),)``: every fall detected after the 40 ms debounce).
    """

    scenario: str = 'ledge'
    overrides: tuple[tuple[str, Any], ...] = ()
    controller: bool = True
    law: str = 'min-time'                # the attitude controller's law: min-time or pd
    imu_noise: bool = True
    seed: int = 0
    after_touchdown_s: float = 1.5       # keep simulating this long after the first contact
    max_sim_time_s: float = 10.0
    mode: tuple[tuple[str, Any], ...] = ()

    @classmethod
    def of(cls, scenario: str = 'ledge', *, controller: bool = True, imu_noise: bool = True,
           seed: int = 0, law: str = 'min-time', mode: Optional[dict[str, Any]] = None,
           **overrides: Any) -> 'ThrowOptions':
        """Options with the overrides as keywords: ``of('drop', from_driving=True)``."""
        return cls(scenario=scenario, overrides=tuple(sorted(overrides.items())),
                   controller=controller, law=law, imu_noise=imu_noise, seed=seed,
                   mode=tuple(sorted((mode or {}).items())))

    @property
    def label(self) -> str:
        """The scenario and its overrides, for progress lines."""
        extra = ', '.join(f'{k}={v}' for k, v in self.overrides)
        return self.scenario + (f' ({extra})' if extra else '')

    def scenario_data(self) -> Scenario:
        """Return the scenario with these overrides applied (ValueError: a bad name or value)."""
        return apply_overrides(get_scenario(self.scenario), dict(self.overrides))

    def sim_overrides(self) -> dict[str, Any]:
        """Parameters of the sim node for this throw."""
        return {'scenario': self.scenario, 'imu.noise': self.imu_noise, 'seed': self.seed,
                **dict(self.overrides)}


class Operator:
    """An operator holding a constant forward speed on /cmd_vel (20 Hz on sim time)."""

    def __init__(self, node: Node, speed_m_s: float, rate_hz: float = 20.0) -> None:
        self.speed_m_s = speed_m_s
        self.pub = node.create_publisher(Twist, io.CMD_VEL_TOPIC, io.COMMAND_QOS)
        node.create_timer(1.0 / rate_hz, self._tick)

    def _tick(self) -> None:
        msg = Twist()
        msg.linear.x = float(self.speed_m_s)
        self.pub.publish(msg)


class Collector:
    """Collect what the figures, plots and pictures need.

    Everything the figures and plots need, straight from the topics into a series; with
    ``track`` also the robot's pose history for the pictures (agro_bringup.animate).
    """

    def __init__(self, node: Node, *, track: Optional[str] = None) -> None:
        self.node = node
        self.builder = SeriesBuilder()
        self.touchdown: Optional[Touchdown] = None
        self.sim_time_s = 0.0
        self.track = None
        topics = list(SERIES_TOPICS)
        if track is not None:
            from agro_bringup.animate import TrackBuilder
            self.track = TrackBuilder(track)
            topics.append(io.absolute(io.SIM_ODOM_TOPIC))
        for topic in topics:              # typed and QoS'd like the recorder does
            type_name, qos = TOPIC_TABLE[topic]
            node.create_subscription(message_class(type_name), topic, self._handler(topic),
                                     adapted_qos([qos]))

    def _handler(self, topic: str) -> Callable[[Any], None]:
        def on_message(msg: Any) -> None:
            now_ns = self.node.get_clock().now().nanoseconds
            self.builder.add(topic, msg, now_ns)
            if self.track is not None:    # on the stamps' clock, like the figures
                stamp = getattr(getattr(msg, 'header', None), 'stamp', None)
                self.track.add(topic, msg, stamp.sec * 1_000_000_000 + stamp.nanosec
                               if stamp is not None else now_ns)
            if topic == io.absolute(io.SIM_TOUCHDOWN_TOPIC):
                self.touchdown = msg
            elif topic == io.absolute(io.IMU_TOPIC):
                self.sim_time_s = stamp_s(msg.header.stamp)
        return on_message

    @property
    def mode(self) -> str:
        """The latest mode seen."""
        return self.builder.latest_mode or 'unknown'

    def series(self) -> ThrowSeries:
        """Return the run so far as a series."""
        return self.builder.build()


@dataclasses.dataclass
class ThrowResult:
    """A finished throw: its figures, its series and where its bag is (if recorded)."""

    figures: dict[str, Any]
    series: ThrowSeries
    scenario: Scenario
    bag: Optional[str]
    wall_time_s: float
    sim_time_s: float
    track: Optional[Any] = None
    """The pose history (agro_bringup.animate.Track) when asked for (``track=``)."""


def run_throw(opts: ThrowOptions, *, bag: Optional[str] = None,
              progress: Optional[Callable[[str], None]] = None,
              track: Optional[str] = None) -> ThrowResult:
    """Run one throw headless on sim time, as fast as the graph goes.

    :param bag: record a rosbag2 bag into this directory.
    :param track: keep the robot's pose history too, under this label (for pictures).
    :param progress: called now and then with a one-line status.
    """
    scenario = opts.scenario_data()
    overrides: dict[str, dict[str, Any]] = {
        'sim': opts.sim_overrides(),
        'mode_manager': {'armed_on_start': True, **dict(opts.mode)},
        'attitude_controller': {'enabled': opts.controller, 'law': opts.law},
    }
    names = ['sim', 'mode_manager', 'attitude_controller']
    if bag:
        names.append('recorder')
        overrides['recorder'] = {'output': bag}
    started = time.monotonic()
    with GraphRunner(names, use_sim_time=True, overrides=overrides) as runner:
        probe = runner.create_node('throw_probe', use_sim_time=True)
        collector = Collector(probe, track=track)
        if scenario.operator_speed_m_s:
            Operator(probe, scenario.operator_speed_m_s)
        last_report = [0.0]

        def done() -> bool:
            td, t = collector.touchdown, collector.sim_time_s
            if t >= opts.max_sim_time_s:
                return True
            return td is not None and t >= td.touchdown_time + opts.after_touchdown_s

        def tick() -> None:
            now = time.monotonic()
            if progress and now - last_report[0] > 0.5:
                last_report[0] = now
                progress(f'sim time {collector.sim_time_s:5.2f} s, mode {collector.mode}')

        finished = runner.spin_until(done, timeout_s=300.0, tick=tick)
        if not finished:
            raise RuntimeError('the throw did not finish within 300 s of wall time')
        sim_time = collector.sim_time_s
    series = collector.series()
    figures = compute_figures(series)
    return ThrowResult(figures=figures, series=series, scenario=scenario, bag=bag,
                       wall_time_s=time.monotonic() - started, sim_time_s=sim_time,
                       track=collector.track.build() if collector.track else None)


def stderr_progress(label: str) -> Callable[[str], None]:
    """Return a progress printer for long runs (one line each, on stderr)."""
    def show(text: str) -> None:
        print(f'[agro throw {label}] {text}', file=sys.stderr, flush=True)
    return show

