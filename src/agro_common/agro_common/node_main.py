"""The one ``main`` of every AGRO node: init, spin, one orderly shutdown, exit 0.

Signals: rclpy's own handlers are off; SIGINT and SIGTERM (Ctrl-C, ``ros2 launch`` stopping
its processes, systemd) set a flag that ends the spin, and further signals are only counted.
So nothing raises KeyboardInterrupt inside rclpy (where it surfaces as ``RuntimeError:
Unable to convert call argument ...`` from ``take_message``) or inside ``destroy_node``,
and a second signal cannot interrupt what ``destroy_node`` does last (the recorder closing
its bag, the ODrive driver commanding zero torque and IDLE).
"""
from __future__ import annotations

import sys
from typing import Any, Callable, Optional, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from agro_common.param_spec import ParamError
from agro_common.startup import OrderlyShutdown, startup_shutdown

POLL_S = 0.1
"""Longest executor wait between looks at the shutdown flag [s]."""


def is_shutdown_error(exc: BaseException, shutdown: OrderlyShutdown, context: Any) -> bool:
    """Whether an exception out of spin is only the context going down (a clean stop)."""
    return isinstance(exc, ExternalShutdownException) or shutdown.requested or \
        not context.ok()


def spin_until_shutdown(node: Node, shutdown: OrderlyShutdown, executor: Any = None) -> None:
    """Spin ``node`` until a shutdown is requested or its context goes down."""
    executor = executor or SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        while not shutdown.requested and node.context.ok():
            try:
                executor.spin_once(timeout_sec=POLL_S)
            except Exception as exc:  # noqa: BLE001 - a stop, or a real error re-raised
                if is_shutdown_error(exc, shutdown, node.context):
                    return
                raise
    finally:
        executor.remove_node(node)
        executor.shutdown(timeout_sec=0.0)


def run_node(factory: Callable[[], Node], args: Optional[list[str]] = None, *,
             errors: Sequence[type[BaseException]] = (),
             executor: Optional[Callable[[Any], Any]] = None) -> None:
    """Run a node: init rclpy, build the node, spin, destroy the node, shut rclpy down.

    Init rclpy (its signal handlers off, ours on), build the node, spin until SIGINT,
    SIGTERM or an external shutdown, then destroy the node (its destroy_node stops threads
    and closes files and devices) and shut rclpy down; exit 0.

    A :class:`ParamError` while building the node is one line on stderr and exit 2; an
    exception of a type in ``errors`` is one line and exit 1. ``executor(context)`` makes
    the executor (default: SingleThreadedExecutor).
    """
    shutdown = startup_shutdown() or OrderlyShutdown().install()
    if shutdown.requested:   # a signal during start-up (agro_common.startup): nothing to stop
        shutdown.ignore()
        sys.exit(0)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    code = 0
    try:
        node = factory()
        spin_until_shutdown(node, shutdown,
                            executor(node.context) if executor is not None else None)
    except ParamError as exc:   # a bad parameter: one line, exit 2, no traceback
        print(f'error: {exc}', file=sys.stderr, flush=True)
        code = 2
    except tuple(errors) as exc:
        print(f'error: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}',
              file=sys.stderr, flush=True)
        code = 1
    finally:
        if node is not None:
            node.destroy_node()   # further signals are only counted meanwhile
        rclpy.try_shutdown()
        shutdown.ignore()
        sys.exit(code)
