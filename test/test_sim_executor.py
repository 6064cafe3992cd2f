"""The executor of the sim graph: EventsExecutor by default, and the same throw on either.

``agro throw`` and ``agro graph sim`` run the lockstep graph on rclpy's EventsExecutor
(:data:`agro_bringup.graph.SIM_EXECUTOR`), several times faster than the
SingleThreadedExecutor (``bench/bench_sim_node.py``); lockstep must keep the results the
same. Graphs without the sim (the drivers), and the sim free-running without lockstep (one
step per executor pass), keep the SingleThreadedExecutor.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.time import Time
from sensor_msgs.msg import Imu

from agro_bringup import graph
from agro_common import interfaces as io
from agro_bringup.throw import ThrowOptions, run_throw


def test_a_graph_with_the_sim_runs_on_the_events_executor_the_others_do_not():
    with graph.GraphRunner(['sim', 'mode_manager', 'attitude_controller'],
                           use_sim_time=True) as runner:
        assert graph.SIM_EXECUTOR == 'events'
        assert not isinstance(runner.executor, SingleThreadedExecutor)
    with graph.GraphRunner(['mode_manager', 'attitude_controller']) as runner:
        assert isinstance(runner.executor, SingleThreadedExecutor)
    with graph.GraphRunner(['sim'], executor='single') as runner:
        assert isinstance(runner.executor, SingleThreadedExecutor)
    with graph.GraphRunner(['sim'], overrides={'sim': {'real_time_factor': 1.0}}) as runner:
        assert not isinstance(runner.executor, SingleThreadedExecutor)   # paced


@pytest.mark.parametrize('names, overrides', [
    (['sim', 'mode_manager', 'attitude_controller'], {'lockstep': False}),
    (['sim'], {})], ids=['lockstep off', 'no controller'])
def test_a_free_running_sim_gives_every_sample_to_a_subscriber_in_its_process(names,
                                                                             overrides):
    overrides = {'scenario': 'ground', 'imu.noise': False, **overrides}
    with graph.GraphRunner(names, use_sim_time=True, overrides={'sim': overrides}) as runner:
        sim = runner.nodes['sim']
        probe = runner.create_node('probe')
        got = []
        probe.create_subscription(Imu, io.IMU_TOPIC, got.append, io.SENSOR_QOS)
        runner.spin_until(lambda: len(got) >= 5, timeout_s=30.0)
        g0 = len(got)
        # 100 samples, however long the machine takes (it asserted > 50 in 1 s of wall
        # time, a speed check that failed at load 10-18: 18 and 40); then every one of
        # them reached the subscriber: their stamps (sim time = count x period) have no gap
        assert runner.spin_until(lambda: len(got) >= g0 + 100, timeout_s=120.0)
        stamps = np.array([Time.from_msg(m.header.stamp).nanoseconds for m in got[g0:]])
        assert (np.diff(stamps) == sim.imu_period_ns).all(), np.unique(np.diff(stamps))


@pytest.mark.timeout(400)    # two whole throws: 60 s at load 15 here, half the suite's 120 s
def test_a_throw_is_the_same_on_either_executor(monkeypatch):
    opts = dataclasses.replace(ThrowOptions.of('drop'), after_touchdown_s=0.3)
    runs = {}
    for executor in ('single', 'events'):
        monkeypatch.setattr(graph, 'SIM_EXECUTOR', executor)
        runs[executor] = run_throw(opts)
    a, b = runs['single'], runs['events']
    assert a.figures == b.figures
    # the flight: every series from the release on (before it the robot is held on its
    # fixture, and which of the first commands is the controller's zero torque and which
    # the mode manager's ground set-point depends on when discovery connected the two)
    release_s = a.figures['release_time_s']
    assert release_s == b.figures['release_time_s']
    stamps = {'imu': 'imu_t_s', 'cmd': 'cmd_t_s', 'att': 'att_t_s', 'wheel': 'wheel_t_s',
              'steering': 'steer_t_s', 'steer': 'steer_t_s'}
    for field in dataclasses.fields(a.series):
        if field.name == 'modes':       # the 20 Hz /mode republishes a probe happens to see
            continue
        x, y = np.asarray(getattr(a.series, field.name)), \
            np.asarray(getattr(b.series, field.name))
        if x.ndim == 0:
            assert x == y, field.name
            continue
        t = stamps[field.name.split('_')[0]]
        x = x[np.asarray(getattr(a.series, t)) >= release_s]
        y = y[np.asarray(getattr(b.series, t)) >= release_s]
        # the same samples; the run may end a sample or two later on one (when the runner
        # next looks at its end condition)
        n = min(len(x), len(y))
        assert n > 0 and abs(len(x) - len(y)) <= 2, (field.name, len(x), len(y))
        assert np.array_equal(x[:n], y[:n]), field.name
    assert a.sim_time_s == pytest.approx(b.sim_time_s, abs=0.011)
