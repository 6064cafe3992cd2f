"""rc_bridge against an SBUS source on a pty and a fake arm service."""
from __future__ import annotations

from agro_common.interfaces import ARM_SERVICE, CMD_VEL_TOPIC, COMMAND_QOS
from geometry_msgs.msg import Twist
import pytest
from rclpy.parameter import Parameter
from std_srvs.srv import SetBool


from agro_drivers.sbus.node import RcBridge

LOW, HIGH = 172, 1811                            # FrSky -100 % / +100 %
ARM_CH = 4


class ArmService:
    """Plays the mode manager's /arm service."""

    def __init__(self, ros, accept=True):
        self.requests: list[bool] = []
        self.accept = accept
        self.srv = ros.probe.create_service(SetBool, ARM_SERVICE, self.handle)

    def handle(self, req, res):
        self.requests.append(req.data)
        res.success = self.accept
        res.message = 'ok' if self.accept else 'refused'
        return res


def bridge_with_arm_switch_off(ros, sbus_device):
    """Start an rc_bridge with the arm switch off: (src, arm, twists, node).

    The arm service answers, /cmd_vel is collected, the bridge reads the emulated receiver.
    """
    src, dev = sbus_device
    arm = ArmService(ros)
    src.channels[ARM_CH] = LOW
    twists = ros.collect(Twist, CMD_VEL_TOPIC, COMMAND_QOS)
    return src, arm, twists, make_bridge(ros, dev.path)


SILENCE_TIMEOUT_S = 1.0
"""The bridge's timeout_s in these tests. SBUS sends a frame every 7-20 ms and the default
is 0.1 s; a stall of this test process that long made a spurious outage (a disarm, and the
switch must go off and on again), which broke the arming sequences under load. Only
test_silent_receiver_times_out_then_recovers_from_unplug is about the silence, and it
waits for the event, whatever the timeout."""


def make_bridge(ros, port, **params):
    base = {'port': str(port), 'timeout_s': SILENCE_TIMEOUT_S, 'check_period_s': 0.01,
            'diagnostics_period_s': 0.1}
    base.update(params)
    return ros.add(RcBridge(context=ros.context, parameter_overrides=[
        Parameter(k, value=v) for k, v in base.items()]))


def test_sticks_to_twist_with_scales_and_deadband(ros, sbus_device):
    src, dev = sbus_device
    src.channels[ARM_CH] = LOW
    twists = ros.collect(Twist, CMD_VEL_TOPIC, COMMAND_QOS)
    node = make_bridge(ros, dev.path, scales=[3.0, -1.5, -2.0], deadband=0.05)
    src.channels[1] = HIGH                       # linear.x full forward
    src.channels[0] = 992 + 30                   # linear.y inside the 5 % deadband
    src.channels[3] = LOW                        # angular.z full left... stick left
    assert ros.spin_until(lambda: twists and twists[-1].linear.x == pytest.approx(3.0))
    t = twists[-1]
    assert t.linear.y == 0.0
    assert t.angular.z == pytest.approx(2.0)     # -2.0 * (-1): stick left turns left (+z)
    src.channels[1] = int(991.5 + 0.525 * 819.5)  # half stick after the deadband
    assert ros.spin_until(lambda: twists[-1].linear.x == pytest.approx(1.5, abs=0.01))
    assert ros.spin_until(lambda: node.parser.stats.frames > 5)


def test_arm_switch_edges_call_the_arm_service(ros, sbus_device):
    src, dev = sbus_device
    arm = ArmService(ros)
    src.channels[ARM_CH] = HIGH                  # on at start: must not arm
    node = make_bridge(ros, dev.path)
    assert ros.spin_until(lambda: node.logic.frames > 20)   # 0.2 s of frames, switch on
    ros.spin_for(0.1)                            # an arm request would be served by now
    assert arm.requests == []
    src.channels[ARM_CH] = LOW
    assert ros.spin_until(lambda: arm.requests == [False])   # on -> off: disarm
    src.channels[ARM_CH] = HIGH
    assert ros.spin_until(lambda: arm.requests == [False, True])
    src.channels[ARM_CH] = LOW
    assert ros.spin_until(lambda: arm.requests == [False, True, False])


@pytest.mark.parametrize('flag', [0x08, 0x04], ids=['failsafe', 'frame_lost'])
def test_failsafe_and_lost_frames_zero_twist_and_disarm(ros, sbus_device, flag, stalls):
    src, arm, twists, node = bridge_with_arm_switch_off(ros, sbus_device)
    t0 = stalls.now()

    def expect(ok, what):
        # a stall as long as the silence timeout is a (real) outage the test did not make
        stalls.expect(ok, t0, SILENCE_TIMEOUT_S, f'{what}; arm requests {arm.requests}, '
                      f'outages {node.logic.outages} ({node.logic.outage_reason})')
    assert ros.spin_until(lambda: node.logic.link_ok)   # it has seen the switch off
    src.channels[ARM_CH] = HIGH                  # armed with the sticks centred
    expect(ros.spin_until(lambda: arm.requests == [True]), 'armed')
    src.channels[1] = HIGH
    expect(ros.spin_until(lambda: twists[-1].linear.x > 1.0), 'driving')
    src.flags = flag                             # sticks still say "full forward"
    expect(ros.spin_until(lambda: arm.requests == [True, False]), 'disarmed')
    assert ros.spin_until(lambda: twists[-1].linear.x == 0.0)
    n = len(twists)
    ros.spin_for(0.1)
    assert all(t.linear.x == 0.0 for t in twists[n:])
    src.flags = 0                                # link back, switch still on: no re-arm
    assert ros.spin_until(lambda: twists[-1].linear.x > 1.0)
    ros.spin_for(0.1)
    expect(arm.requests == [True, False], 'not re-armed')
    src.channels[ARM_CH] = LOW                   # on -> off: a (harmless) disarm
    expect(ros.spin_until(lambda: arm.requests == [True, False, False]), 'switched off')
    src.channels[1] = 992                        # sticks centred, switch toggled: arms again
    src.channels[ARM_CH] = HIGH
    expect(ros.spin_until(lambda: arm.requests == [True, False, False, True]), 'armed again')


def test_silent_receiver_times_out_then_recovers_from_unplug(ros, sbus_device):
    src, arm, twists, node = bridge_with_arm_switch_off(ros, sbus_device)
    dev = sbus_device[1]
    assert ros.spin_until(lambda: node.logic.link_ok)   # it has seen the switch off
    src.channels[ARM_CH] = HIGH
    assert ros.spin_until(lambda: arm.requests == [True])
    src.channels[1] = HIGH
    src.send = False                             # receiver stops sending
    assert ros.spin_until(lambda: arm.requests == [True, False])
    assert twists[-1].linear.x == 0.0
    src.send = True
    assert ros.spin_until(lambda: twists[-1].linear.x > 1.0)
    dev.unplug()                                 # cable pulled
    assert ros.spin_until(lambda: not node.link.is_open)
    dev.replug()
    n = len(twists)
    assert ros.spin_until(lambda: len(twists) > n + 5 and twists[-1].linear.x > 1.0, 10.0)
    assert node.link.losses == 1


def test_garbage_on_the_line_is_survived(ros, sbus_device):
    src, dev = sbus_device
    twists = ros.collect(Twist, CMD_VEL_TOPIC, COMMAND_QOS)
    src.channels[ARM_CH] = LOW
    node = make_bridge(ros, dev.path)
    assert ros.spin_until(lambda: len(twists) > 3)
    for _ in range(10):
        dev.write(b'\x0f\x00\x01\x02 noise \xff' * 3)
    src.channels[1] = HIGH
    assert ros.spin_until(lambda: twists[-1].linear.x > 1.0)
    st = node.parser.stats
    assert st.resyncs >= 1 and st.bytes_discarded > 0


def test_disarm_retried_until_the_service_accepts(ros, sbus_device):
    src, dev = sbus_device
    arm = ArmService(ros, accept=False)
    src.channels[ARM_CH] = LOW
    node = make_bridge(ros, dev.path)
    assert ros.spin_until(lambda: node.logic.link_ok)   # it has seen the switch off
    src.channels[ARM_CH] = HIGH
    assert ros.spin_until(lambda: arm.requests == [True])
    ros.spin_for(0.1)
    assert arm.requests == [True]                # a refused arm is not retried
    src.flags = 0x08
    assert ros.spin_until(lambda: arm.requests.count(False) >= 3)   # refused disarm: retried
    arm.accept = True
    n = len(arm.requests)
    ros.spin_for(0.2)
    assert len(arm.requests) <= n + 1            # accepted: no more retries


def test_arming_needs_neutral_sticks(ros, sbus_device):
    src, arm, twists, node = bridge_with_arm_switch_off(ros, sbus_device)
    src.channels[1] = HIGH                       # full forward held while switching on
    assert ros.spin_until(lambda: twists and twists[-1].linear.x > 1.0)
    src.channels[ARM_CH] = HIGH
    assert ros.spin_until(lambda: node.logic.refused_arms == 1)
    src.channels[1] = 992                        # centring alone does not arm later
    assert ros.spin_until(lambda: twists[-1].linear.x == 0.0)
    ros.spin_for(0.1)
    assert arm.requests == []
    src.channels[ARM_CH] = LOW                   # off (a disarm), then on with neutral sticks
    assert ros.spin_until(lambda: arm.requests == [False])
    n = len(twists)
    src.channels[ARM_CH] = HIGH
    assert ros.spin_until(lambda: arm.requests == [False, True])
    assert twists[n:] and twists[-1].linear.x == 0.0   # the mode manager saw zero sticks


def test_stick_inside_the_deadband_counts_as_neutral(ros, sbus_device):
    src, dev = sbus_device
    arm = ArmService(ros)
    src.channels[ARM_CH] = LOW
    src.channels[1] = 992 + 30                   # 3.7 % of full stick, deadband 5 %
    node = make_bridge(ros, dev.path)
    assert ros.spin_until(lambda: node.logic.link_ok)   # it has seen the switch off
    src.channels[ARM_CH] = HIGH
    assert ros.spin_until(lambda: arm.requests == [True])


@pytest.mark.parametrize('name, value, match', [
    ('scales', [float('nan'), -1.0, -2.0], r'scales\[0\]'),
    ('scales', [2.0, 1e9, -2.0], r'scales\[1\] = 1000000000.0: must be in \[-10, 10\]'),
    ('scales', [2.0, 1.0], 'scales has 2 values: needs 3'),
    ('channels', [1, 0, 3, 16], r'channels\[3\] = 16'),
    ('channels', [1, 0, 3, 1], 'arm switch shares a channel'),
    ('deadband', 1.0, 'deadband'),
    ('port', '', 'port'),
    ('timeout_s', 0.001, 'timeout_s'),
    ('baud', 100000, 'unknown parameter baud'),
])
def test_bad_parameters_refused_with_one_line(refused, sbus_device, name, value, match):
    _, dev = sbus_device
    refused(RcBridge, {'port': str(dev.path), name: value}, match, 'rc_bridge')


def test_keyed_rc_switch_arms_the_robot_signed_where_plain_arm_is_closed(ros, sbus_device,
                                                                        tmp_path):
    """Issue 21: on the robot only the RC switch (signed by rc_bridge) or agro arm arm."""
    from agro_bringup.param_files import robot_overrides
    from agro_common import interfaces as ifc, signing
    from agro_control.mode_manager import ModeManager
    from agro_common.robot_model import STANDARD_GRAVITY_M_S2
    from agro_msgs.msg import Mode
    from sensor_msgs.msg import Imu
    key_file = signing.write_key(str(tmp_path / 'robot.key'))
    manager = ros.add(ModeManager(context=ros.context, parameter_overrides=robot_overrides() + [
        Parameter('key_file', value=key_file), Parameter('imu_timeout_s', value=1.0)]))
    assert not manager.allow_unsigned_arm
    imu_pub = ros.probe.create_publisher(Imu, ifc.IMU_TOPIC, ifc.SENSOR_QOS)

    def rest():
        m = Imu()
        m.header.stamp = ros.probe.get_clock().now().to_msg()
        m.orientation.w = 1.0
        m.linear_acceleration.z = STANDARD_GRAVITY_M_S2
        imu_pub.publish(m)
    ros.probe.create_timer(0.01, rest)
    modes = ros.collect(Mode, ifc.MODE_TOPIC, ifc.LATCHED_QOS)
    src, dev = sbus_device
    src.channels[ARM_CH] = LOW
    bridge = make_bridge(ros, dev.path, key_file=key_file)
    assert ros.spin_until(lambda: bridge.session == manager.session and
                          bridge.parser.stats.frames > 5)
    src.channels[ARM_CH] = HIGH
    assert ros.spin_until(lambda: modes and modes[-1].armed), 'the switch armed it, signed'
    src.channels[ARM_CH] = LOW
    assert ros.spin_until(lambda: not modes[-1].armed)
    assert bridge.arm_requests == [True, False]
