"""The console entry points of the agro_sim nodes (setup.cfg), light to import.

Each hands its node's ``module:main`` to :func:`agro_common.startup.start`, which takes
over SIGINT and SIGTERM before importing it: a signal during the node's imports is a clean
exit, not a KeyboardInterrupt traceback.
"""
from agro_common.startup import start


def sim() -> None:
    """``ros2 run agro_sim sim``."""
    start('agro_sim.sim_node:main')
