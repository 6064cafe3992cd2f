"""Spinning an rclpy executor for a while or until a condition holds.

The one wait loop of the in-process tests, the graph runner's users and the benches
(wall-clock deadlines; no ROS imports, the executor is passed in).
"""
from __future__ import annotations

import time
from typing import Any, Callable, Optional


def spin_until(executor: Any, cond: Callable[[], Any], timeout_s: float, *,
               step: Optional[Callable[[], None]] = None, period_s: float = 0.01) -> bool:
    """Spin ``executor`` until ``cond()`` is true or ``timeout_s`` of wall time passed.

    ``step()``, when given, runs before each spin; each spin waits at most ``period_s``.
    Returns whether ``cond()`` holds at the end.
    """
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() >= deadline:
            return bool(cond())
        if step is not None:
            step()
        executor.spin_once(timeout_sec=period_s)
    return True


def spin_for(executor: Any, seconds: float, period_s: float = 0.01) -> None:
    """Spin ``executor`` for ``seconds`` of wall time."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=period_s)
