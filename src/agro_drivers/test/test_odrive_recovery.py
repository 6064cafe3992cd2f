"""odrive_driver recovers from a watchdog expiry, against a board whose watchdog bites.

Issue 21, finding 6. The emulated board (conftest ``OdriveEmulator(watchdog=True)``) does
what firmware 0.5.6 does when its watchdog is not fed for ``watchdog_timeout``: it latches
axis error 0x800 and puts the axis IDLE, until ``sc`` and a new closed-loop request. One
stall of the driver while disarmed (a loaded machine, a SIGSTOP) kept the robot from
arming until the driver was restarted; and the driver did not feed the watchdog during its
bursts of back-to-back queries.

The stall is made inside the driver's worker: its next serial write blocks for twice the
watchdog (as a process descheduled that long would).
"""
from __future__ import annotations

import threading
import time

import pytest
from agro_bringup.param_files import robot_overrides
from agro_common.interfaces import COMMAND_QOS, DIAGNOSTICS_TOPIC
from agro_msgs.msg import WheelCommand
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.parameter import Parameter

from agro_drivers.odrive import codec
from agro_drivers.odrive.node import OdriveDriver

ROBOT_FILE = robot_overrides()
OK, ERROR = b'\x00', b'\x02'
WATCHDOG_S = 0.5
"""The board's watchdog in these tests: long enough that the shared machine's own stalls of
the worker do not bite on their own (the behaviour does not depend on the scale; the
issue's case was 0.2 s and a 0.4 s stall)."""
STALL_S = 1.0          # twice the watchdog: the board surely bites
CLOSED = [codec.AXIS_STATE_CLOSED_LOOP_CONTROL] * 2
IDLE = [codec.AXIS_STATE_IDLE] * 2


def make_driver(ros, port, **params):
    base = {'port': str(port), 'wheels': ['front_right', 'front_left'], 'directions': [1, -1],
            'feedback_rate_hz': 50.0, 'error_check_period_s': 0.1,
            'diagnostics_period_s': 0.1, 'watchdog_timeout_s': WATCHDOG_S}
    base.update(params)
    return ros.add(OdriveDriver(node_name='odrive_front', context=ros.context,
                                parameter_overrides=ROBOT_FILE + [Parameter(k, value=v)
                                                                  for k, v in base.items()]))


class Stall:
    """Make the driver's worker stall once, inside its next serial write."""

    def __init__(self, link, monkeypatch) -> None:
        self._write = link.write
        self._armed = threading.Event()
        self.done = threading.Event()
        self.seconds = 0.0
        monkeypatch.setattr(link, 'write', self._stalling_write)

    def _stalling_write(self, data: bytes) -> bool:
        if self._armed.is_set():
            self._armed.clear()
            time.sleep(self.seconds)      # the stalled process (this is the worker thread)
            self.done.set()
        return self._write(data)

    def once(self, seconds: float) -> None:
        self.seconds = seconds
        self._armed.set()


def torque(graph, ros, value):
    msg = WheelCommand()
    msg.header.stamp = ros.probe.get_clock().now().to_msg()
    msg.mode = WheelCommand.MODE_TORQUE
    msg.setpoint = [float(value), float(value), 0.0, 0.0]
    msg.session = graph.session
    return msg


def publish_until(ros, pub, msg, cond, timeout_s=15.0):
    def step():
        pub.publish(msg)
        return cond()
    return ros.spin_until(step, timeout_s)


def link_status(diags):
    for arr in reversed(diags):
        for st in arr.status:
            if st.name.endswith(': link'):
                return st
    return None


def lines_since(emu, n):
    with emu._lock:
        return list(emu.lines[n:])


def test_watchdog_expiry_while_disarmed_is_cleared_and_the_next_arm_drives(
        ros, odrive_factory, actuator_graph, monkeypatch):
    graph = actuator_graph                     # disarmed
    emu, dev = odrive_factory(watchdog=True)
    diags = ros.collect(DiagnosticArray, DIAGNOSTICS_TOPIC, COMMAND_QOS)
    node = make_driver(ros, dev.path)
    assert ros.spin_until(lambda: emu.state == CLOSED and emu.feed_times[1])
    stall = Stall(node.link, monkeypatch)
    n = len(emu.lines)
    stall.once(STALL_S)
    # the board bit: 0x800 latched, both axes IDLE
    assert ros.spin_until(lambda: stall.done.is_set() and bool(emu.expiries))
    # cleared and in closed loop again, no restart, no fault
    assert ros.spin_until(lambda: 'sc' in lines_since(emu, n) and emu.state == CLOSED
                          and not any(emu.errors.values()), 10.0), \
        (emu.state, emu.errors, node.device.fault_reason)
    after = lines_since(emu, n)
    assert 'sc' in after
    assert after.index('sc') < after.index('w axis0.requested_state 8')
    assert 'w axis1.requested_state 8' in after[after.index('sc'):]
    assert not node.device.fault
    assert ros.spin_until(lambda: link_status(diags) is not None
                          and link_status(diags).level == OK)
    # the next arm drives the wheels
    graph.armed = True
    n = len(emu.lines)
    assert publish_until(ros, graph.wheels_pub, torque(graph, ros, 2.0),
                         lambda: 'c 0 2.000000' in lines_since(emu, n))
    assert emu.state == CLOSED and not node.device.fault
    assert sorted(a for a, _ in emu.expiries) == [0, 1]   # the stall's, one per axis
    assert node.device.watchdog_recoveries == 1


@pytest.mark.parametrize('path,word', [('axis1.motor.error', 0x1),
                                       ('axis0.error', codec.WATCHDOG_TIMER_EXPIRED | 0x40)],
                         ids=['motor_error', 'watchdog_and_motor_failed'])
def test_a_real_fault_while_disarmed_still_faults(ros, odrive_factory, actuator_graph,
                                                  path, word):
    emu, dev = odrive_factory(watchdog=True)
    diags = ros.collect(DiagnosticArray, DIAGNOSTICS_TOPIC, COMMAND_QOS)
    node = make_driver(ros, dev.path)
    assert ros.spin_until(lambda: emu.state == CLOSED)
    n = len(emu.lines)
    emu.errors[path] = word
    assert ros.spin_until(lambda: node.device.fault)
    assert ros.spin_until(lambda: link_status(diags) is not None
                          and link_status(diags).level == ERROR
                          and f'{path}=0x{word:X}' in link_status(diags).message)
    ros.spin_for(0.3)                          # three more error checks
    assert node.device.fault and 'sc' not in lines_since(emu, n)
    assert emu.state == IDLE                   # the safe state: both axes IDLE


def test_watchdog_expiry_while_armed_faults_and_is_cleared_once_disarmed(
        ros, odrive_factory, actuator_graph, monkeypatch, stalls):
    graph = actuator_graph
    graph.armed = True
    emu, dev = odrive_factory(watchdog=True)
    t0 = time.monotonic()
    node = make_driver(ros, dev.path)
    cmd = torque(graph, ros, 1.0)
    if not publish_until(ros, graph.wheels_pub, cmd,
                         lambda: emu.state == CLOSED and 'c 0 1.000000' in emu.lines):
        # armed from the start, a process stall longer than the board's watchdog before the
        # first command is the fault this test makes on purpose below (not a driver bug)
        stalls.inconclusive_if_stalled(t0, WATCHDOG_S, 'the board reached closed loop')
        raise AssertionError(f'no closed loop: {emu.state}, {node.device.fault_reason}')
    stall = Stall(node.link, monkeypatch)
    stall.once(STALL_S)
    # armed, the board stopping is a fault: zero torque, reported
    assert publish_until(ros, graph.wheels_pub, cmd, lambda: node.device.fault)
    assert 'axis0.error=0x800' in node.device.fault_reason
    # disarmed (as the mode manager's FAULT is): cleared, ready for the next arm
    graph.armed = False
    assert ros.spin_until(lambda: not node.device.fault and emu.state == CLOSED, 10.0), \
        (emu.state, emu.errors)
    graph.armed = True
    n = len(emu.lines)
    assert publish_until(ros, graph.wheels_pub, torque(graph, ros, 3.0),
                         lambda: 'c 0 3.000000' in lines_since(emu, n))
    assert not node.device.fault
    assert node.device.watchdog_recoveries == 1


def test_the_watchdog_is_fed_during_bursts_of_slow_queries(ros, odrive_factory):
    """No feed gap, measured where the board receives them, exceeds half the watchdog.

    A slow board (every error-word read answered after 0.15 s, inside the 0.3 s reply
    timeout) makes each error check a burst of eight queries lasting 1.2 s, longer than
    the 1 s watchdog. The worker feeds a quarter timeout (0.25 s) after the last feed,
    also between and during queries: the limit of half the timeout leaves 0.25 s for the
    worker's read slice and the machine's scheduling.
    """
    watchdog_s = 1.0
    emu, dev = odrive_factory(watchdog=True)
    emu.reply_delay_s = {codec.axis_path(a, p): 0.15 for a in (0, 1)
                         for p in codec.ERROR_PATHS}
    node = make_driver(ros, dev.path, watchdog_timeout_s=watchdog_s, reply_timeout_s=0.3,
                       error_check_period_s=0.2)
    assert ros.spin_until(lambda: emu.state == CLOSED, 15.0)
    start = time.monotonic()
    # three complete bursts after closed loop (each ends with axis1.controller.error)
    first = len(emu.sent('r axis1.controller.error'))
    assert ros.spin_until(lambda: len(emu.sent('r axis1.controller.error')) >= first + 3,
                          30.0)
    for axis in (0, 1):
        times = [t for t in list(emu.feed_times[axis]) if t >= start]
        assert len(times) >= 2, (axis, times)
        gaps = [b - a for a, b in zip(times, times[1:])]
        assert max(gaps) <= 0.5 * watchdog_s, (axis, max(gaps))
    assert emu.expiries == [] and not node.device.fault


def test_a_sigstopped_driver_process_recovers_while_disarmed_and_then_drives(
        ros, odrive_factory, actuator_graph, tmp_path):
    """As the issue reproduced it: ``odrive_front`` as its own process, paused by SIGSTOP.

    Started with the ``--ros-args`` of the graph table (robot.yaml, drivers.yaml, what the
    robot launch passes) plus the emulated board's port; paused for twice the watchdog
    while disarmed, the board latches 0x800 and goes IDLE; resumed, the driver clears it
    and requests closed loop again, and the next arm drives the wheels.
    """
    import os
    import signal
    import subprocess

    from agro_bringup import graph
    from ament_index_python.packages import get_package_prefix

    graph_ = actuator_graph                     # disarmed
    emu, dev = odrive_factory(watchdog=True)
    spec = graph.ALL_NODES['odrive_front']
    exe = os.path.join(get_package_prefix(spec.package), 'lib', spec.package, spec.executable)
    log = open(tmp_path / 'odrive_front.log', 'w+b')
    proc = subprocess.Popen([exe] + graph.ros_arguments(spec) + [
        '-p', f'port:={dev.path}', '-p', f'watchdog_timeout_s:={WATCHDOG_S}',
        '-p', 'error_check_period_s:=0.1'], stdin=subprocess.DEVNULL,
        stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        # start-up of a process on the shared machine: deadlines, not waits
        assert ros.spin_until(lambda: emu.state == CLOSED and bool(emu.feed_times[1]), 60.0)
        n = len(emu.lines)
        os.killpg(proc.pid, signal.SIGSTOP)
        try:
            time.sleep(STALL_S)                 # the pause itself (twice the watchdog)
        finally:
            os.killpg(proc.pid, signal.SIGCONT)
        assert ros.spin_until(lambda: bool(emu.expiries) and 'sc' in lines_since(emu, n)
                              and emu.state == CLOSED and not any(emu.errors.values()),
                              20.0), (emu.state, emu.errors)
        graph_.armed = True
        n = len(emu.lines)
        assert publish_until(ros, graph_.wheels_pub, torque(graph_, ros, 2.0),
                             lambda: 'c 0 2.000000' in lines_since(emu, n), 30.0)
        assert emu.state == CLOSED
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
            try:
                proc.wait(20.0)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        log.seek(0)
        out = log.read().decode(errors='replace')
        log.close()
        assert 'Traceback' not in out, out
