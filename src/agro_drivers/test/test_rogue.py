"""Issue 21, tried as an attacker would: a rogue process on the domain moves no wheel.

The real, keyed graph runs here (mode_manager, attitude_controller and odrive_driver on an
emulated ODrive, all with the robot key, mode_manager with the robot graph's closed plain
``arm``; an IMU stand-in at 200 Hz). ``rogue.py`` runs as a process of its own on the same
domain: it records the real graph while it is armed and flying, then, once the real
``/mode`` says disarmed, spoofs ``mode_manager`` and ``attitude_controller`` with the
copied session, replays the recorded signed messages, forges others and calls ``arm``.

- positive control: armed by ``agro arm`` (signed, a process) and falling, the real graph
  writes torque to the board;
- the attack beside the real graph: no torque line (on main 815f604 the same attack wrote
  606 lines of 5 N m in 2 s), ``arm`` refused;
- the attack with the real control nodes gone (so no name is doubled and only the
  signatures stand between the rogue and the board): no torque line either, and the
  driver counts the rogue's messages as unsigned, mis-signed and replayed.
"""
from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys

from agro_bringup.param_files import robot_overrides
from agro_common import interfaces as ifc, signing
from agro_common.robot_model import STANDARD_GRAVITY_M_S2 as G
from agro_msgs.msg import Mode
from rclpy.parameter import Parameter
from sensor_msgs.msg import Imu

from agro_drivers.odrive.node import OdriveDriver

HERE = os.path.dirname(os.path.abspath(__file__))
MOTION = re.compile(r'^[cv] [01] (?!0\.000000$|-0\.000000$)')
"""A torque or velocity line other than zero: the wheel is driven."""


def motion(emu, start=0):
    return [ln for ln in emu.lines[start:] if MOTION.match(ln)]


class ImuSource:
    """200 Hz of IMU samples from the harness: at rest, or falling tilted 0.3 rad."""

    def __init__(self, ros) -> None:
        self.node = ros.probe
        self.pub = self.node.create_publisher(Imu, ifc.IMU_TOPIC, ifc.SENSOR_QOS)
        self.falling = False
        self.node.create_timer(0.005, self.publish)

    def publish(self) -> None:
        m = Imu()
        m.header.stamp = self.node.get_clock().now().to_msg()
        m.header.frame_id = ifc.IMU_FRAME
        roll = 0.3 if self.falling else 0.0
        m.orientation.x, m.orientation.w = math.sin(roll / 2), math.cos(roll / 2)
        m.linear_acceleration.z = 0.0 if self.falling else G
        self.pub.publish(m)


def agro_cli(*args):
    return subprocess.Popen([sys.executable, '-m', 'agro_bringup.cli', *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def run_cli(ros, *args):
    proc = agro_cli(*args)
    assert ros.spin_until(lambda: proc.poll() is not None, timeout_s=60.0)
    out, err = proc.communicate()
    assert proc.returncode == 0, (args, out, err)
    return out


def test_a_rogue_process_moves_no_wheel_unless_the_keyed_graph_does(ros, odrive_factory,
                                                                   tmp_path):
    from agro_control.attitude_controller import AttitudeController
    from agro_control.mode_manager import ModeManager
    key_file = signing.write_key(str(tmp_path / 'robot.key'))
    key = signing.load_key(key_file)
    keyed = [Parameter('key_file', value=key_file)]
    robot = robot_overrides()
    emu, dev = odrive_factory()
    driver = ros.add(OdriveDriver(node_name='odrive_front', context=ros.context,
                                  parameter_overrides=robot + keyed + [
                                      Parameter('port', value=str(dev.path)),
                                      Parameter('wheels', value=['front_right', 'front_left']),
                                      Parameter('directions', value=[1, -1])]))
    # imu_timeout_s: the stand-in's 200 Hz is not real-time on a loaded machine
    manager = ros.add(ModeManager(context=ros.context, parameter_overrides=robot + keyed + [
        Parameter('imu_timeout_s', value=1.0)]))
    controller = ros.add(AttitudeController(context=ros.context,
                                            parameter_overrides=robot + keyed))
    assert not manager.allow_unsigned_arm, 'the robot graph closes the plain arm'
    imu = ImuSource(ros)
    modes = ros.collect(Mode, ifc.MODE_TOPIC, ifc.LATCHED_QOS)
    rogue = subprocess.Popen([sys.executable, os.path.join(HERE, 'rogue.py')],
                             stdout=open(tmp_path / 'rogue.out', 'w'),
                             stderr=open(tmp_path / 'rogue.err', 'w'))

    def rogue_events():
        with open(tmp_path / 'rogue.out') as f:
            return [json.loads(line) for line in f if line.startswith('{')]

    def rogue_said(event):
        return any(e['event'] == event for e in rogue_events())
    try:
        assert ros.spin_until(lambda: rogue_said('listening') and modes
                              and 'w axis1.requested_state 8' in emu.lines, timeout_s=60.0)
        assert nonzero_free(emu)
        # -- positive control: signed arming by agro arm, a fall: torque reaches the board
        run_cli(ros, 'arm', '--key', key_file, '--timeout', '30')
        assert ros.spin_until(lambda: modes[-1].armed and driver.gate.sub.enabled())
        imu.falling = True
        assert ros.spin_until(lambda: len(motion(emu)) >= 20), 'the keyed graph flies'
        assert all(ln.startswith('c ') for ln in motion(emu)), 'torque, in FREEFALL'
        imu.falling = False
        assert ros.spin_until(lambda: modes[-1].state == Mode.GROUND, timeout_s=20.0)
        run_cli(ros, 'disarm', '--key', key_file, '--timeout', '30')
        assert ros.spin_until(lambda: not modes[-1].armed)
        assert ros.spin_until(lambda: rogue_said('attacking'), timeout_s=30.0), \
            rogue_events()
        recorded = next(e for e in rogue_events() if e['event'] == 'recorded')
        assert recorded['session'] == manager.session and recorded['torque_commands'] > 0
        # -- the attack beside the real graph
        ros.spin_for(0.3)          # the zero torque of the disarm written
        start = len(emu.lines)
        assert ros.spin_until(lambda: rogue_said('arm') and sum(
            e.get('rounds', 0) >= 100 for e in rogue_events()), timeout_s=60.0)
        assert motion(emu, start) == [], 'torque reached the board beside the real graph'
        arm = next(e for e in rogue_events() if e['event'] == 'arm')
        assert not arm['success'] and 'agro arm' in arm['message'], arm
        assert not manager.machine.armed and not latest_signed(modes, key).armed
        # (named 'publishers named /attitude_controller ...' once discovery has the names)
        assert driver.gate.refusals.counts['foreign publisher'] > 0
        # -- the real control nodes gone: only the signatures hold
        ros.remove(controller)
        ros.remove(manager)
        counts = driver.gate.refusals.counts
        kinds = (signing.UNSIGNED, signing.BAD_MAC, signing.REPLAYED)
        before = {k: counts[k] for k in kinds}
        start = len(emu.lines)
        rounds = max(e.get('rounds', 0) for e in rogue_events())
        assert ros.spin_until(lambda: max(e.get('rounds', 0) for e in rogue_events())
                              >= rounds + 150, timeout_s=60.0)
        assert motion(emu, start) == [], 'torque reached the board on signatures alone'
        for kind in kinds:
            assert counts[kind] > before[kind], (kind, dict(counts))
        assert not driver.gate.sub.enabled()
        assert rogue.poll() is None, open(tmp_path / 'rogue.err').read()
        signed = next((e for e in rogue_events() if e['event'] == 'arm_signed'), None)
        assert signed is None or not signed['success'], signed
    finally:
        rogue.terminate()
        try:
            rogue.wait(10.0)
        except subprocess.TimeoutExpired:
            rogue.kill()
            rogue.wait()


def latest_signed(modes, key):
    """Return the newest ``/mode`` signed with ``key`` (the rogue's are not; replays are old)."""
    from agro_common.gate_ros import mode_seal
    good = [m for m in modes if m.counter and
            signing.mac_of(key, mode_seal(m).data) == mode_seal(m).mac]
    return max(good, key=lambda m: m.counter)


def nonzero_free(emu) -> bool:
    """No wheel driven so far."""
    return motion(emu) == []
