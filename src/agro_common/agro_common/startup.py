"""Start-up of every AGRO node executable: the signal handling first, the heavy imports after.

The console entry points (``um7_driver``, ``attitude_controller``, ...) are functions of
each package's light ``executables`` module, which calls :func:`start` with the node's
``module:main``. :func:`start` takes over SIGINT and SIGTERM before it imports the node
module (numpy, rclpy, numba, casadi: seconds on a busy machine), so a Ctrl-C or a
``ros2 launch`` stop at any moment from there on only sets a flag: the import finishes, the
process exits 0 without building the node and without a traceback. Once the node runs,
:func:`agro_common.node_main.run_node` keeps the same handler (one orderly shutdown).
Standard library only: nothing here may be slow to import.
"""
from __future__ import annotations

import importlib
import signal
import sys
from typing import Any, Optional

SHUTDOWN_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class OrderlyShutdown:
    """SIGINT/SIGTERM handler that requests one orderly shutdown and never raises."""

    def __init__(self) -> None:
        self.requested = False
        self.signals = 0
        """Signals received so far (the second and later ones change nothing)."""
        self._previous: dict[int, Any] = {}

    def install(self) -> 'OrderlyShutdown':
        """Take over SIGINT and SIGTERM (main thread only); :meth:`restore` gives them back."""
        for sig in SHUTDOWN_SIGNALS:
            self._previous[sig] = signal.signal(sig, self._on_signal)
        return self

    def restore(self) -> None:
        """Return the handlers from before :meth:`install`."""
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()

    def ignore(self) -> None:
        """Ignore SIGINT and SIGTERM from now on.

        The orderly shutdown is done, and a late signal during interpreter exit (where
        Python's handlers are gone) must not turn exit 0 into death by signal.
        """
        for sig in SHUTDOWN_SIGNALS:
            signal.signal(sig, signal.SIG_IGN)

    def _on_signal(self, signum: int, frame: Any) -> None:
        self.signals += 1
        self.requested = True

    def __enter__(self) -> 'OrderlyShutdown':
        return self.install()

    def __exit__(self, *exc: Any) -> None:
        if self.requested:
            self.ignore()
        else:
            self.restore()


_STARTUP: list[OrderlyShutdown] = []


def startup_shutdown() -> Optional[OrderlyShutdown]:
    """Return the handler :func:`start` installed in this process (None if not started so)."""
    return _STARTUP[0] if _STARTUP else None


def start(target: str) -> None:
    """Run ``target`` (``'package.module:function'``) with the signals taken over first.

    A SIGINT or SIGTERM while the module imports ends the process with exit 0 once the import
    is done, before the node is built.
    """
    shutdown = OrderlyShutdown().install()
    _STARTUP[:] = [shutdown]
    module, _, function = target.partition(':')
    try:
        main = getattr(importlib.import_module(module), function)
    except KeyboardInterrupt:   # raised by code that installs its own SIGINT handler
        shutdown.requested = True
    if shutdown.requested:
        shutdown.ignore()
        sys.exit(0)
    main()
