"""What every ``agro`` command line shares: its one-line errors and its argument types.

Used by :mod:`agro_bringup.cli` and :mod:`agro_bringup.envelope.cli` alike (neither imports
the other's internals). No ROS imports, nothing of this package.
"""
from __future__ import annotations

import argparse
import math
import os
from typing import Optional

EXIT_USAGE = 2
EXIT_FAILED = 1

SEED_MAX = 2 ** 32 - 1
"""Largest IMU noise seed (numpy's legacy seeding range; a ROS int parameter holds it)."""


class CliError(Exception):
    """A one-line error for the user."""


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one :class:`CliError` line (exit 2)."""

    def error(self, message: str) -> None:  # one line, exit 2 (argparse's usage code)
        raise CliError(f'{self.prog}: {message} (see --help)')


def finite(text: str) -> float:
    """Argument type: a finite number (``nan`` and ``inf`` refused)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"'{text}' is not a finite number")
    return value


def seed(text: str) -> int:
    """Argument type: a noise seed in [0, SEED_MAX]."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not an integer") from None
    if not 0 <= value <= SEED_MAX:
        raise argparse.ArgumentTypeError(f"'{text}' is not in [0, {SEED_MAX}]")
    return value


def check_output_file(path: Optional[str], option: str, prog: str) -> None:
    """CliError (one line) unless a file can be written at ``path`` (None: nothing to check).

    Tries it: a file is created (and removed again if it was not there), so a folder that
    does not exist, is not writable or is not a real file system (``/proc``) is refused now,
    not after the sweep.
    """
    if path is None:
        return
    if os.path.isdir(path):
        raise CliError(f"{prog}: {option} '{path}' is a directory; give a file name")
    existed = os.path.exists(path)
    try:
        with open(path, 'ab'):
            pass
    except OSError as exc:
        raise CliError(f"{prog}: cannot write {option} '{path}': "
                       f'{exc.strerror or exc}') from None
    if not existed:
        try:
            os.remove(path)
        except OSError:
            pass


def check_output_dir(path: str, option: str, prog: str) -> None:
    """CliError (one line) unless ``path`` is (or can be made) a writable folder."""
    if os.path.exists(path) and not os.path.isdir(path):
        raise CliError(f"{prog}: {option} '{path}' exists and is not a folder")
    try:
        os.makedirs(path, exist_ok=True)
        probe = os.path.join(path, f'.probe-{os.getpid()}')
        with open(probe, 'w', encoding='utf-8'):
            pass
        os.remove(probe)
    except OSError as exc:
        raise CliError(f"{prog}: cannot use {option} '{path}': "
                       f'{exc.strerror or exc}') from None
