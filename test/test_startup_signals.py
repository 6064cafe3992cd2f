"""A signal at any moment of a node's start-up ends it without a traceback.

The node process is started the way the launch file starts it (its executable, the exact
``--ros-args`` of :func:`agro_bringup.graph.ros_arguments`), and SIGINT (what Ctrl-C under
``ros2 launch`` sends) reaches its process group after a delay from 0.05 s to 3 s: inside
the interpreter's start-up, the entry point, the imports of numpy, rclpy, numba and casadi,
the building of the node, the spin. The console entry point (``<package>.executables``)
hands the node to :func:`agro_common.startup.start`, which takes the signals over before
the node module is imported; from then on every signal is an orderly exit 0.

What runs before the entry point's first statement (the interpreter, site's ``.pth`` files
of the environment, setuptools' entry-point lookup in the generated script: about 0.1 to
0.3 s on a busy machine) is not AGRO's code: a signal there may still print Python's own
KeyboardInterrupt traceback. Such a traceback (no frame of an AGRO module past the entry
module's first import) is told apart and counted, and the test asserts that at least three
delays land after the take-over, so it cannot pass by landing every signal too early.
"""
from __future__ import annotations

import os
import re
import signal
import time

import pytest
from ament_index_python.packages import get_package_prefix

from agro_bringup import graph

DELAYS_S = (0.05, 0.1, 0.2, 0.35, 0.5, 0.8, 1.2, 2.0, 3.0)
FRAME = re.compile(r'File "([^"]+)", line \d+, in (\S+)')
AGRO_MODULE = re.compile(r'/(agro_\w+)/\1/')
ENTRY_MODULES = ('executables.py', 'startup.py', '__init__.py')
"""Module bodies an entry point runs before its handler is installed (their imports)."""


def _exe(spec) -> str:
    return os.path.join(get_package_prefix(spec.package), 'lib', spec.package, spec.executable)


def before_take_over(stderr: str) -> bool:
    """Whether a traceback in ``stderr`` comes from before the entry point's handler.

    True when no frame is in an AGRO module except the module bodies of the entry module and
    what it imports first (agro_common's package and its startup module).
    """
    for path, function in FRAME.findall(stderr):
        if AGRO_MODULE.search(path) and not (
                function == '<module>' and os.path.basename(path) in ENTRY_MODULES):
            return False
    return True


def test_the_classification_tells_a_late_traceback():
    # a KeyboardInterrupt from inside the node module's imports is AGRO's; one in site is not
    late = ('Traceback (most recent call last):\n'
            '  File "/x/install/agro_control/lib/agro_control/attitude_controller", line 33, '
            'in <module>\n'
            '  File "/x/build/agro_control/agro_control/attitude_controller.py", line 34, '
            'in <module>\nKeyboardInterrupt\n')
    early = ('Traceback (most recent call last):\n  File "<frozen site>", line 1, in main\n'
             '  File "/x/build/agro_common/agro_common/startup.py", line 12, in <module>\n'
             'KeyboardInterrupt\n')
    assert not before_take_over(late) and before_take_over(early)


def _run(spawn, spec, sig, delay_s: float, label: str) -> tuple[int, str]:
    proc = spawn([_exe(spec)] + graph.ros_arguments(spec), label)
    time.sleep(delay_s)
    proc.signal_group(sig)
    try:
        code = proc.wait(180.0)
    except Exception:   # noqa: BLE001 - the teardown kills it; report what it printed
        pytest.fail(f'{label}: still running 180 s after the signal\n{proc.output()}')
    return code, proc.stderr()


@pytest.mark.timeout(1800)
@pytest.mark.parametrize('node', ['attitude_controller', 'um7_driver'])
def test_a_sigint_during_start_up_leaves_no_traceback(spawn, node):
    spec = graph.ALL_NODES[node]
    taken_over, early = [], []
    for i, delay in enumerate(DELAYS_S):
        code, err = _run(spawn, spec, signal.SIGINT, delay, f'{node}_{i}')
        if 'Traceback' in err or 'KeyboardInterrupt' in err:
            assert before_take_over(err), \
                f'{node}: SIGINT {delay} s after start printed a traceback:\n{err}'
            early.append(delay)
            continue
        assert code in (0, -signal.SIGINT), f'{node}: SIGINT at {delay} s: exit {code}\n{err}'
        (taken_over if code == 0 else early).append(delay)
    assert len(taken_over) >= 3, \
        f'{node}: only the signals at {taken_over} s came after start-up took over ' \
        f'(before: {early} s): the check says nothing'


@pytest.mark.timeout(900)
@pytest.mark.parametrize('delay_s', [0.5, 2.0])
def test_a_sigterm_during_start_up_exits_0(spawn, delay_s):
    spec = graph.ALL_NODES['attitude_controller']
    code, err = _run(spawn, spec, signal.SIGTERM, delay_s, 'attitude_controller')
    assert 'Traceback' not in err, err
    assert code == 0, f'SIGTERM at {delay_s} s: exit {code}\n{err}'
