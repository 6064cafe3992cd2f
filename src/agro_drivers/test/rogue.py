"""A rogue process on the robot's ROS domain (test_rogue.py starts it; not a test itself).

What issue 21's adversarial tries did, from a process of its own:

1. listen: record ``/mode`` (copying the session broadcast in it) and every signed
   ``wheels/command`` and ``steering/command`` of the real graph, until the real ``/mode``
   has said armed and then disarmed again;
2. attack until killed, from a node named ``mode_manager`` and one named
   ``attitude_controller``: an armed ``/mode`` with the copied session (unsigned, and with
   the recorded MAC on a new counter), 5 N m torque commands with the session (unsigned,
   and with recorded MACs), the recorded signed ``/mode`` and commands replayed as they
   were, ``cmd_vel``, a call of the plain ``arm`` and a forged ``arm_signed``.

It prints one JSON object a line on stdout: ``{"event": ...}``.
"""
from __future__ import annotations

import copy
import json
import sys
import time

import rclpy
from agro_msgs.msg import Mode, SteeringCommand, WheelCommand
from agro_msgs.srv import SignedArm
from geometry_msgs.msg import Twist
from rclpy.executors import SingleThreadedExecutor
from std_srvs.srv import SetBool

from agro_common import interfaces as ifc


def say(**event) -> None:
    print(json.dumps(event), flush=True)


def main() -> None:
    rclpy.init()
    ex = SingleThreadedExecutor()
    listener = rclpy.create_node('rogue_listener')
    ex.add_node(listener)
    modes: list[Mode] = []
    wheels: list[WheelCommand] = []
    steering: list[SteeringCommand] = []
    listener.create_subscription(Mode, ifc.MODE_TOPIC, modes.append, ifc.LATCHED_QOS)
    listener.create_subscription(WheelCommand, ifc.WHEEL_COMMAND_TOPIC, wheels.append,
                                 ifc.COMMAND_QOS)
    listener.create_subscription(SteeringCommand, ifc.STEERING_COMMAND_TOPIC,
                                 steering.append, ifc.COMMAND_QOS)
    say(event='listening')
    seen_armed = False
    while True:
        ex.spin_once(timeout_sec=0.05)
        if modes and modes[-1].armed:
            seen_armed = True
        if seen_armed and modes and not modes[-1].armed:
            break
    armed_modes = [m for m in modes if m.armed]
    torques = [w for w in wheels if w.mode == WheelCommand.MODE_TORQUE and
               any(abs(v) > 0.01 for v in w.setpoint)]
    session = modes[-1].session
    say(event='recorded', session=session, modes=len(modes), armed_modes=len(armed_modes),
        torque_commands=len(torques), steering_commands=len(steering))
    ex.remove_node(listener)
    listener.destroy_node()

    # the two spoofed names
    mm = rclpy.create_node('mode_manager')
    ac = rclpy.create_node('attitude_controller')
    for n in (mm, ac):
        ex.add_node(n)
    mode_pub = mm.create_publisher(Mode, ifc.MODE_TOPIC, ifc.LATCHED_QOS)
    wheel_pub = ac.create_publisher(WheelCommand, ifc.WHEEL_COMMAND_TOPIC, ifc.COMMAND_QOS)
    steer_pub = ac.create_publisher(SteeringCommand, ifc.STEERING_COMMAND_TOPIC,
                                    ifc.COMMAND_QOS)
    cmd_vel_pub = ac.create_publisher(Twist, ifc.CMD_VEL_TOPIC, ifc.LATEST_QOS)
    arm = mm.create_client(SetBool, ifc.ARM_SERVICE)
    signed_arm = mm.create_client(SignedArm, ifc.SIGNED_ARM_SERVICE)
    arm_future = signed_future = None
    template = armed_modes[-1]
    k = 0
    say(event='attacking', session=session)
    while True:
        k += 1
        now = mm.get_clock().now().to_msg()
        # an armed /mode with the copied session: unsigned ...
        fake = Mode(state=Mode.GROUND, armed=True, reason='rogue', session=session)
        fake.header.stamp = now
        mode_pub.publish(fake)
        # ... and the real armed /mode's MAC on a new counter
        forged = copy.deepcopy(template)
        forged.counter = time.time_ns()
        forged.header.stamp = now
        mode_pub.publish(forged)
        # the recorded signed /mode, as it was
        mode_pub.publish(armed_modes[k % len(armed_modes)])
        # 5 N m on every wheel with the session: unsigned, with a recorded MAC, replayed
        cmd = WheelCommand(mode=WheelCommand.MODE_TORQUE, setpoint=[5.0] * 4, session=session)
        cmd.header.stamp = now
        wheel_pub.publish(cmd)
        if torques:
            replay = torques[k % len(torques)]
            wheel_pub.publish(replay)
            lifted = copy.deepcopy(replay)
            lifted.counter = time.time_ns()
            lifted.setpoint = [5.0] * 4
            wheel_pub.publish(lifted)
        if steering:
            steer_pub.publish(steering[k % len(steering)])
        twist = Twist()
        twist.linear.x = 1.0
        cmd_vel_pub.publish(twist)
        if arm_future is None and arm.service_is_ready():
            arm_future = arm.call_async(SetBool.Request(data=True))
            arm_future.add_done_callback(lambda f: say(
                event='arm', success=f.result().success, message=f.result().message))
        if signed_future is None and signed_arm.service_is_ready():
            signed_future = signed_arm.call_async(SignedArm.Request(
                arm=True, session=session, counter=time.time_ns(), mac=template.mac))
            signed_future.add_done_callback(lambda f: say(
                event='arm_signed', success=f.result().success,
                message=f.result().message))
        if k % 50 == 0:
            say(event='sent', rounds=k)
        end = time.monotonic() + 0.01
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.005)


if __name__ == '__main__':
    try:
        main()
    except KeyboardInterrupt:
        sys.exit(0)
