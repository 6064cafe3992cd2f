"""Shared fixtures for the agro_control tests.

Parameters from the project's files and a private ROS context for node tests.
"""
from __future__ import annotations

from typing import Callable, Iterator

import pytest

from agro_bringup.param_files import node_values, robot_params
from agro_common import spinning
from agro_common.robot_model import RobotParams


@pytest.fixture(scope='session')
def params() -> RobotParams:
    """Return the robot parameters of agro_bringup/config/robot.yaml."""
    return robot_params()


@pytest.fixture(scope='session')
def mode_defaults() -> dict:
    """mode_manager's parameters from agro_bringup/config/mode_manager.yaml."""
    return node_values('mode_manager')


@pytest.fixture(scope='session')
def control_defaults() -> dict:
    """attitude_controller's parameters from agro_bringup/config/control.yaml."""
    return node_values('attitude_controller')


class RosHarness:
    """A private context with one executor; nodes added here are destroyed afterwards."""

    def __init__(self) -> None:
        import rclpy
        import rclpy.context
        import rclpy.executors

        self.rclpy = rclpy
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.nodes: list = []

    def add(self, node):
        """Add a node to the executor (and to the teardown list)."""
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def probe(self, name: str = 'probe'):
        """Return a plain node on the private context."""
        return self.add(self.rclpy.create_node(name, context=self.context))

    def spin_until(self, condition: Callable[[], bool], timeout_s: float = 10.0,
                   step: Callable[[], None] | None = None) -> bool:
        """Spin until ``condition()`` or the deadline; ``step()`` runs before each spin."""
        return spinning.spin_until(self.executor, condition, timeout_s, step=step,
                                   period_s=0.02)

    def spin_for(self, duration_s: float) -> None:
        """Spin for a fixed wall time."""
        spinning.spin_for(self.executor, duration_s)

    def close(self) -> None:
        for node in self.nodes:
            self.executor.remove_node(node)
            node.destroy_node()
        self.executor.shutdown()
        self.rclpy.shutdown(context=self.context)


@pytest.fixture
def ros() -> Iterator[RosHarness]:
    """Return a private rclpy context, executor and teardown for one node test."""
    harness = RosHarness()
    try:
        yield harness
    finally:
        harness.close()
