"""The console entry points of the agro_control nodes (setup.cfg), light to import.

Each hands its node's ``module:main`` to :func:`agro_common.startup.start`, which takes
over SIGINT and SIGTERM before importing it: a signal during the node's imports is a clean
exit, not a KeyboardInterrupt traceback.
"""
from agro_common.startup import start


def mode_manager() -> None:
    """``ros2 run agro_control mode_manager``."""
    start('agro_control.mode_manager:main')


def attitude_controller() -> None:
    """``ros2 run agro_control attitude_controller``."""
    start('agro_control.attitude_controller:main')
