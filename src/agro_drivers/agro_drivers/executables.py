"""The console entry points of the agro_drivers nodes (setup.cfg), light to import.

Each hands its node's ``module:main`` to :func:`agro_common.startup.start`, which takes
over SIGINT and SIGTERM before importing it: a signal during the node's imports is a clean
exit, not a KeyboardInterrupt traceback.
"""
from agro_common.startup import start


def um7_driver() -> None:
    """``ros2 run agro_drivers um7_driver``."""
    start('agro_drivers.um7.node:main')


def odrive_driver() -> None:
    """``ros2 run agro_drivers odrive_driver``."""
    start('agro_drivers.odrive.node:main')


def servo_driver() -> None:
    """``ros2 run agro_drivers servo_driver``."""
    start('agro_drivers.maestro.node:main')


def rc_bridge() -> None:
    """``ros2 run agro_drivers rc_bridge``."""
    start('agro_drivers.sbus.node:main')
