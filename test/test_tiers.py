"""The quick tier (``./agro test --quick``) selects no test that runs nodes, processes or graphs.

Collected the way ``./agro test --quick`` collects (its ``-m`` expression, in a pytest
process of its own), the selection is non-empty, carries none of the tier marks, and holds
none of the tests known to start node processes or whole graphs. The marks themselves are
checked while every test runs (the repository's conftest.py: a test that initialises an
rclpy Context, starts a node process or builds a GraphRunner without the mark fails).
"""
from __future__ import annotations

import os
import re
import subprocess
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _quick_expr() -> str:
    """Return the -m expression the agro script's run_tests passes for --quick."""
    with open(os.path.join(REPO, 'agro'), encoding='utf-8') as f:
        m = re.search(r'args=\(-m "([^"]+)"', f.read())
    assert m, 'no -m expression for --quick in ./agro'
    return m.group(1)


def _collect(*args: str) -> list[str]:
    r = subprocess.run([sys.executable, '-m', 'pytest', '-c', os.path.join(REPO, 'pytest.ini'),
                        '--collect-only', '-q', '-p', 'no:randomly', *args],
                       cwd=REPO, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    return [ln for ln in r.stdout.splitlines() if '::' in ln]


def test_quick_tier_selects_no_node_process_or_graph_test():
    quick = _quick_expr()
    for mark in ('node', 'process', 'graph', 'slow'):
        assert f'not {mark}' in quick, quick
    selected = set(_collect('-m', quick))
    marked = set(_collect('-m', 'node or process or graph or slow'))
    everything = set(_collect())
    assert len(selected) > 200, len(selected)
    assert selected.isdisjoint(marked)
    assert selected | marked == everything
    files = {t.split('::')[0] for t in selected}
    # node processes, whole graphs, in-process nodes: never in the quick tier
    for path in ('test/test_rcl_params.py', 'test/test_throws.py', 'test/test_shutdown.py',
                 'test/test_launch_graph.py', 'src/agro_drivers/test/test_driver_processes.py',
                 'src/agro_sim/test/test_sim_node.py', 'src/agro_control/test/test_nodes.py'):
        assert path not in files, path
    assert not any('test_process_logs_name_once' in t for t in selected)
    assert not any(t.startswith('src/agro_drivers/test/test_odrive_node.py::test_watchdog')
                   for t in selected)
    # and the core tests are in it
    for path in ('src/agro_control/test/test_mode_machine.py',
                 'src/agro_drivers/test/test_um7_codec.py', 'src/agro_sim/test/test_dynamics.py'):
        assert path in files, path
