"""um7_driver and rc_bridge as their own processes.

With the argument lists a user or launch passes: a log line names the node once, and a
bad parameter is one line and exit code 2.
"""
from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import time

import pytest

MODULES = {'um7_driver': 'agro_drivers.um7.node', 'rc_bridge': 'agro_drivers.sbus.node'}


def _run(module, *ros_args):
    return subprocess.Popen([sys.executable, '-m', module, '--ros-args', *ros_args],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            env=dict(os.environ))


def _read_until(proc, needle, timeout_s=20.0):
    """Output until a line containing ``needle`` (or the process ends, or the deadline)."""
    out = b''
    deadline = time.monotonic() + timeout_s
    while needle.encode() not in out and time.monotonic() < deadline:
        ready, _, _ = select.select([proc.stdout], [], [], 0.1)
        if ready:
            chunk = os.read(proc.stdout.fileno(), 4096)
            if not chunk:
                break
            out += chunk
    return out.decode(errors='replace')


@pytest.mark.parametrize('node', sorted(MODULES))
def test_log_lines_name_the_node_once(node, tmp_path):
    proc = _run(MODULES[node], '-p', f'port:={tmp_path / "missing"}')
    try:
        out = _read_until(proc, 'cannot open')
    finally:
        proc.send_signal(signal.SIGINT)
        rest = proc.communicate(timeout=20)[0].decode(errors='replace')
    out += rest
    assert f'[{node}]: cannot open {tmp_path / "missing"}' in out, out
    assert f'[{node}]: {node}:' not in out, out
    assert proc.returncode == 0, out


@pytest.mark.parametrize('node, args, message', [
    ('um7_driver', ['-p', 'rate:=100.0'], 'error: um7_driver: unknown parameter rate'),
    ('um7_driver', ['-p', 'world_frame:=ned'],
     "error: um7_driver: parameter world_frame = 'ned': must be one of enu, nwu"),
    ('rc_bridge', ['-p', 'scales:=[2.0,1000000000.0,-2.0]'],
     'error: rc_bridge: parameter scales[1] = 1000000000.0: must be in [-10, 10]'),
    ('rc_bridge', ['-p', 'channels:=[1,0,3,16]'], 'error: rc_bridge: parameter channels[3] = 16'),
])
def test_bad_parameter_is_one_line_and_exit_2(node, args, message, tmp_path):
    proc = _run(MODULES[node], '-p', f'port:={tmp_path / "missing"}', *args)
    out = proc.communicate(timeout=30)[0].decode(errors='replace')
    assert proc.returncode == 2, out
    lines = [ln for ln in out.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith(message), out
