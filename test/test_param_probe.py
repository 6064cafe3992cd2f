"""The parameter probe of the process tests answers when a node comes back under its name.

test_rcl_params.py starts the nodes of a launch file again and again under the same names,
and the previous ones were SIGKILLed: they stay in DDS discovery for the lease, so the
probe's client sees a ready service before the new node serves, and its one request went
nowhere ("no answer" after 90 s, iteration 7 of 30 in a loop of that file). The probe now
asks again after ``RESEND_S``. Here a mode_manager process is killed and restarted under its
name several times, and the probe must read its parameters from each; with the re-send off
(``RESEND_S`` huge) it waits out its deadline instead.
"""
from __future__ import annotations

import os
import signal

from ament_index_python.packages import get_package_prefix
import pytest

from agro_bringup import graph

RESTARTS = 4


def _mode_manager(spawn, label, rate_hz):
    spec = graph.ALL_NODES['mode_manager']
    exe = os.path.join(get_package_prefix(spec.package), 'lib', spec.package, spec.executable)
    return spawn([exe] + graph.ros_arguments(spec) + ['-p', f'mode_rate_hz:={rate_hz}'], label)


@pytest.mark.timeout(600)   # RESTARTS node processes one after another: 20-60 s at load 10
def test_a_node_killed_and_restarted_under_its_name_is_read_each_time(param_probe, spawn):
    for k in range(RESTARTS):
        rate_hz = 10.0 + k          # each process says which one it is
        proc = _mode_manager(spawn, f'mode_manager_{k}', rate_hz)
        got = param_probe.get('/mode_manager', ['mode_rate_hz'], timeout_s=120.0,
                              alive=lambda p=proc: p.proc.poll() is None)
        assert got == {'mode_rate_hz': rate_hz}, proc.output()
        os.killpg(proc.proc.pid, signal.SIGKILL)     # gone without telling discovery
        proc.proc.wait()
