#!/usr/bin/env python3
r"""How long each safety reaction takes, with the nodes as real processes.

The mode manager and the ODrive driver run as their own processes, started the way the
launch file starts them (their installed executables, the graph table's parameter files,
``--ros-args``); the ODrive is the test suite's emulator on a pty. This process plays the
IMU (200 Hz at rest), the operator (zero ``cmd_vel``, the ``arm`` service) and, where the
mode manager is not running, the mode manager and the attitude controller (``/mode`` at
20 Hz, wheel torque at 100 Hz). Each reaction is timed ``--trials`` times from the cause
(last IMU sample, last ``/mode``, port unplugged, board silent, stray command) to the
effect seen here (``/mode`` FAULT with that cause's reason, the ``c 0 0`` line on the pty,
a ``/diagnostics`` status); every figure includes this process's own receive latency. The
last line says whether the stray publisher's torque ever reached the pty. No asserts.

    eval "$(./agro env)" && . install/local_setup.bash
    ROS_DOMAIN_ID=<free id> ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST \
        python bench/bench_safety_timings.py [--trials 3]
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / 'src' / 'agro_drivers' / 'test'))   # the pty ODrive emulator

import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402

from agro_bringup.graph import GRAPHS, config_dir  # noqa: E402
from agro_common import interfaces as ifc, spinning  # noqa: E402
from agro_common.robot_model import STANDARD_GRAVITY_M_S2 as G  # noqa: E402

WAIT_S = 20.0


def spec(name):
    return next(s for g in GRAPHS.values() for s in g if s.name == name)


def start(name, cwd, *params):
    """Return a node process as launch starts it (its own session), output in files."""
    import subprocess
    s = spec(name)
    exe = str(REPO / 'install' / s.package / 'lib' / s.package / s.executable)
    cmd = [exe, '--ros-args', '-r', f'__node:={name}']
    for f in s.config:
        cmd += ['--params-file', os.path.join(config_dir(), f)]
    for p in params:
        cmd += ['-p', p]
    out = open(os.path.join(cwd, f'{name}.log'), 'wb')
    return subprocess.Popen(cmd, cwd=cwd, stdout=out, stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL, start_new_session=True)


def stop(proc):
    import signal
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(10)
        except Exception:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


class Bench:
    def __init__(self):
        from agro_msgs.msg import Mode, WheelCommand
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import Twist
        from sensor_msgs.msg import Imu
        self.Mode, self.WheelCommand, self.Imu, self.Twist = Mode, WheelCommand, Imu, Twist
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.node = self.add('safety_bench')
        self.modes, self.diags = [], []
        self.node.create_subscription(Mode, ifc.MODE_TOPIC,
                                      lambda m: self.modes.append((time.monotonic(), m)),
                                      ifc.LATCHED_QOS)
        self.node.create_subscription(DiagnosticArray, ifc.DIAGNOSTICS_TOPIC,
                                      lambda m: self.diags.append((time.monotonic(), m)),
                                      ifc.COMMAND_QOS)
        self.imu_pub = self.node.create_publisher(Imu, ifc.IMU_TOPIC, ifc.SENSOR_QOS)
        self.cmd_pub = self.node.create_publisher(Twist, ifc.CMD_VEL_TOPIC, ifc.LATEST_QOS)
        self.imu_on, self.last_imu = False, 0.0
        self.node.create_timer(0.005, self._imu)
        self.node.create_timer(0.05, lambda: self.cmd_pub.publish(Twist()))

    def add(self, name):
        n = rclpy.create_node(name, context=self.ctx)
        self.ex.add_node(n)
        return n

    def _imu(self):
        if not self.imu_on:
            return
        m = self.Imu()
        m.header.stamp = self.node.get_clock().now().to_msg()
        m.header.frame_id = ifc.IMU_FRAME
        m.orientation.w = 1.0
        m.linear_acceleration.z = G
        self.imu_pub.publish(m)
        self.last_imu = time.monotonic()

    def spin_until(self, cond, timeout_s=WAIT_S):
        return spinning.spin_until(self.ex, cond, timeout_s, period_s=0.002)

    def fault_after(self, t0, reason_part=''):
        for t, m in self.modes:
            if t >= t0 and m.state == self.Mode.FAULT and reason_part in m.reason:
                return t - t0, m.reason
        return None

    def status_after(self, t0, name_part, level, message_part=''):
        for t, arr in self.diags:
            if t < t0:
                continue
            for s in arr.status:
                if name_part in s.name and s.level == level and message_part in s.message:
                    return t - t0, s.message
        return None

    def arm(self):
        from std_srvs.srv import SetBool
        cli = self.node.create_client(SetBool, ifc.ARM_SERVICE)
        assert cli.wait_for_service(timeout_sec=WAIT_S)
        for _ in range(50):
            fut = cli.call_async(SetBool.Request(data=True))
            self.spin_until(fut.done, 3.0)
            if fut.result() is not None and fut.result().success:
                break
            self.spin_until(lambda: False, 0.2)
        self.node.destroy_client(cli)
        return self.spin_until(lambda: self.modes and self.modes[-1][1].armed)

    def close(self):
        self.ex.shutdown()
        rclpy.shutdown(context=self.ctx)


def with_mode_manager(bench, tmp, trial, cause):
    """One trial with the real mode manager (and, for the ODrive causes, the real driver)."""
    from conftest import OdriveEmulator, PtyDevice
    from diagnostic_msgs.msg import DiagnosticStatus
    emu = OdriveEmulator()
    dev = PtyDevice(Path(tmp) / f'ttyODrive{cause}{trial}', handler=emu.on_bytes)
    procs = [start('mode_manager', tmp, 'allow_unsigned_arm:=true')]
    if cause != 'imu':
        procs.append(start('odrive_front', tmp, f'port:={dev.path}'))
    try:
        bench.modes.clear()
        bench.imu_on = True
        ok = bench.arm()
        if cause != 'imu':
            ok = ok and bench.spin_until(lambda: bench.status_after(
                0.0, '/odrive_front', DiagnosticStatus.OK) is not None)
        if not ok:
            return None
        bench.spin_until(lambda: False, 1.0)
        t0 = time.monotonic()
        if cause == 'imu':
            bench.imu_on = False
            t0 = bench.last_imu
        elif cause == 'unplug':
            dev.unplug()
        elif cause == 'silent':
            emu.answer = False
        why = {'imu': 'IMU silent', 'unplug': 'not open', 'silent': 'not answering'}[cause]
        bench.spin_until(lambda: bench.fault_after(t0, why) is not None)
        bench.spin_until(lambda: False, 0.2)
        err = bench.status_after(t0, '/odrive_front', DiagnosticStatus.ERROR)
        return bench.fault_after(t0, why), err
    finally:
        bench.imu_on = False
        for p in procs:
            stop(p)
        dev.close()


def with_driver_only(bench, tmp, trial):
    """/mode stale and a stray publisher, against the real ODrive driver.

    This process is the mode manager and the attitude controller (their node names).
    """
    from conftest import OdriveEmulator, PtyDevice
    from diagnostic_msgs.msg import DiagnosticStatus
    emu = OdriveEmulator()
    dev = PtyDevice(Path(tmp) / f'ttyODriveMode{trial}', handler=emu.on_bytes)
    proc = start('odrive_front', tmp, f'port:={dev.path}')
    mm, ac, stray = bench.add('mode_manager'), bench.add('attitude_controller'), None
    session = 1000 + trial
    state = {'mode': True, 'stray': False}
    mode_pub = mm.create_publisher(bench.Mode, ifc.MODE_TOPIC, ifc.LATCHED_QOS)
    wheel_pub = ac.create_publisher(bench.WheelCommand, ifc.WHEEL_COMMAND_TOPIC,
                                    ifc.COMMAND_QOS)
    last_mode = [0.0]

    def mode():
        if state['mode']:
            m = bench.Mode()
            m.header.stamp = mm.get_clock().now().to_msg()
            m.state, m.armed, m.session, m.reason = bench.Mode.GROUND, True, session, 'bench'
            mode_pub.publish(m)
            last_mode[0] = time.monotonic()

    def command(pub, torque_nm):
        c = bench.WheelCommand()
        c.header.stamp = ac.get_clock().now().to_msg()
        c.mode, c.setpoint, c.session = bench.WheelCommand.MODE_TORQUE, [torque_nm] * 4, session
        pub.publish(c)

    timers = [mm.create_timer(0.05, mode), ac.create_timer(0.01, lambda: command(wheel_pub, 2.0))]
    try:
        if not bench.spin_until(lambda: 'c 0 2.000000' in emu.lines):
            return None
        # /mode stops: zero torque
        n = len(emu.lines)
        state['mode'] = False
        t0 = last_mode[0]
        bench.spin_until(lambda: 'c 0 0.000000' in emu.lines[n:], 5.0)
        t_zero = time.monotonic() - t0 if 'c 0 0.000000' in emu.lines[n:] else None
        # /mode back (the same session): obeyed again, then a stray publisher appears
        state['mode'] = True
        if not bench.spin_until(lambda: 'c 0 2.000000' in emu.lines[n:]):
            return None
        # a stray publisher of the same topic, same session
        stray = bench.add('stray_teleop')
        stray_pub = stray.create_publisher(bench.WheelCommand, ifc.WHEEL_COMMAND_TOPIC,
                                           ifc.COMMAND_QOS)
        bench.spin_until(lambda: stray_pub.get_subscription_count() > 0)
        t_stray = time.monotonic()
        timers.append(stray.create_timer(0.01, lambda: command(stray_pub, 5.0)))
        bench.spin_until(lambda: bench.status_after(t_stray, '/odrive_front',
                                                    DiagnosticStatus.WARN, 'foreign')
                         is not None)
        refused = bench.status_after(t_stray, '/odrive_front', DiagnosticStatus.WARN, 'foreign')
        obeyed_stray = any(ln.startswith('c ') and '5.000000' in ln for ln in emu.lines)
        timers.pop().cancel()
        bench.ex.remove_node(stray)
        stray.destroy_node()
        return refused, obeyed_stray, t_zero
    finally:
        for t in timers:
            t.cancel()
        stop(proc)
        for n in (mm, ac):
            bench.ex.remove_node(n)
            n.destroy_node()
        dev.close()


def summary(values):
    vals = [v for v in values if v is not None]
    if not vals:
        return 'no result'
    ms = sorted(1e3 * v for v in vals)
    return f'{ms[0]:7.0f} {ms[len(ms) // 2]:7.0f} {ms[-1]:7.0f}   ({len(vals)}/{len(values)})'


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--trials', type=int, default=3)
    args = ap.parse_args()
    bench = Bench()
    rows = {}
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for cause in ('imu', 'unplug', 'silent'):
                fault, err = [], []
                for k in range(args.trials):
                    r = with_mode_manager(bench, tmp, k, cause)
                    fault.append(r[0][0] if r and r[0] else None)
                    err.append(r[1][0] if r and r[1] else None)
                    if r:
                        print(f'# {cause} {k}: FAULT {r[0]}, driver ERROR {r[1]}', flush=True)
                rows[f'{cause}: -> /mode FAULT'] = fault
                if cause != 'imu':
                    rows[f'{cause}: -> driver /diagnostics ERROR'] = err
            stale, stray, obeyed = [], [], []
            for k in range(args.trials):
                r = with_driver_only(bench, tmp, k)
                print(f'# mode/stray {k}: {r}', flush=True)
                stale.append(r[2] if r else None)
                stray.append(r[0][0] if r and r[0] else None)
                obeyed.append(r[1] if r else None)
            rows['/mode stops: -> c 0 0 (zero torque) on the pty'] = stale
            rows['stray publisher starts: -> driver /diagnostics WARN'] = stray
    finally:
        bench.close()
    print(f'{"reaction":55s} {"min ms":>7s} {"median":>7s} {"max":>7s}')
    for k, v in rows.items():
        print(f'{k:55s} {summary(v)}')
    print(f'stray torque written to the pty in any trial: {any(o for o in obeyed if o)}')


if __name__ == '__main__':
    from results import run_recorded
    sys.exit(run_recorded('bench_safety_timings', main))
