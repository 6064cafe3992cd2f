"""``agro arm`` / ``agro disarm``: a signed arm request to a keyed robot's mode manager.

Reads the session from a ``mode`` signed with the robot key (one that does not verify is
ignored: anybody on the domain can publish ``mode``), then calls ``arm_signed``
(agro_msgs/SignedArm) with a request signed with the same key (agro_common.signing).
"""
from __future__ import annotations

import time
from typing import Optional

from agro_common import signing


class ArmError(Exception):
    """A one-line reason the request was not made or was refused."""


def request_arm(key: bytes, arm: bool, *, namespace: str = '', timeout_s: float = 10.0,
                context: Optional[object] = None) -> str:
    """Arm (or disarm) the robot under ``namespace``; return the mode manager's answer.

    Raises :class:`ArmError` when no signed ``mode`` or no ``arm_signed`` service is found
    within ``timeout_s`` of wall time, or when the request is refused.
    """
    import rclpy
    from agro_msgs.msg import Mode
    from agro_msgs.srv import SignedArm
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from agro_common import interfaces as ifc
    from agro_common.gate_ros import mac_field, mode_seal

    own = context is None
    ctx = Context() if own else context
    if own:
        rclpy.init(context=ctx)
    node = rclpy.create_node('agro_arm', namespace=namespace.strip('/') and
                             '/' + namespace.strip('/') or '', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    verifier = signing.Verifier(key)
    sessions: list[int] = []
    refused: list[str] = []

    def on_mode(msg: Mode) -> None:
        seal = mode_seal(msg)
        kind, _ = verifier.check(signing.MODE, msg.session, seal.counter, seal.data, seal.mac)
        (refused.append(kind) if kind else sessions.append(int(msg.session)))

    word = 'arm' if arm else 'disarm'
    try:
        node.create_subscription(Mode, ifc.MODE_TOPIC, on_mode, ifc.LATCHED_QOS)
        client = node.create_client(SignedArm, ifc.SIGNED_ARM_SERVICE)
        deadline = time.monotonic() + timeout_s
        while not (sessions and client.service_is_ready()):
            if time.monotonic() > deadline:
                topic = node.resolve_topic_name(ifc.MODE_TOPIC)
                if not sessions:
                    extra = f' ({len(refused)} heard that do not verify: {refused[-1]}; ' \
                        'another key?)' if refused else ''
                    raise ArmError(f'no {topic} signed with this key within {timeout_s:g} s'
                                   f'{extra}: is the robot graph running on this '
                                   'ROS_DOMAIN_ID?')
                raise ArmError(f'no {node.resolve_service_name(ifc.SIGNED_ARM_SERVICE)} '
                               f'service within {timeout_s:g} s')
            executor.spin_once(timeout_sec=0.05)
        signer = signing.Signer(key)
        counter, mac = signing.sign_arm(signer, sessions[-1], arm)
        future = client.call_async(SignedArm.Request(arm=arm, session=sessions[-1],
                                                     counter=counter, mac=mac_field(mac)))
        while not future.done():
            if time.monotonic() > deadline:
                raise ArmError(f'no answer to the signed {word} within {timeout_s:g} s')
            executor.spin_once(timeout_sec=0.05)
        result = future.result()
        if result is None or not result.success:
            raise ArmError(f'{word} refused: {result.message if result else "no answer"}')
        return result.message
    finally:
        executor.shutdown()
        node.destroy_node()
        if own:
            ctx.try_shutdown()
