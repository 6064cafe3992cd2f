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

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _quick_expr() -> str:
    """Return the -m expression the agro script's run_tests passes for --quick."""
    with open(os.path.join(REPO, 'agro'), encoding='utf-8') as f:
        m = re.search(r'args=\(-m "([^"]+)"', f.read())
    assert m, 'no -m expression for --quick in ./agro'
    return m.group(1)


DUMP_PLUGIN = """
import os


def pytest_collection_finish(session):
    with open(os.environ['AGRO_TIERS_OUT'], 'w') as f:
        for item in session.items:
            marks = sorted({m.name for m in item.iter_markers()}
                           & {'node', 'process', 'graph', 'slow'})
            f.write(item.nodeid + ' ' + ','.join(marks) + '\\n')
"""


def _collect(tmp_path, *args: str) -> dict[str, set[str]]:
    """Return {nodeid: tier marks} of what pytest collects with ``args``."""
    tmp_path.mkdir(exist_ok=True)
    (tmp_path / 'tiers_dump.py').write_text(DUMP_PLUGIN)
    env = dict(os.environ, AGRO_TIERS_OUT=str(tmp_path / 'tiers.txt'),
               PYTHONPATH=f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    r = subprocess.run([sys.executable, '-m', 'pytest', '-c', os.path.join(REPO, 'pytest.ini'),
                        '--collect-only', '-q', '-p', 'tiers_dump', *args],
                       cwd=REPO, capture_output=True, text=True, timeout=600, env=env)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    out = {}
    for line in (tmp_path / 'tiers.txt').read_text().splitlines():
        nodeid, _, marks = line.rpartition(' ')
        out[nodeid] = set(marks.split(',')) - {''}
    return out


# collects the whole suite twice in a pytest process of its own: about 40 s each on the
# loaded 2-core machine, more than the 120 s limit allows for both
@pytest.mark.timeout(400)
def test_quick_tier_selects_no_node_process_or_graph_test(tmp_path):
    quick = _quick_expr()
    for mark in ('node', 'process', 'graph', 'slow'):
        assert f'not {mark}' in quick, quick
    everything = _collect(tmp_path)
    selected = set(_collect(tmp_path / 'quick', '-m', quick))
    assert len(selected) > 200, len(selected)
    assert all(not everything[t] for t in selected)
    assert {t for t, marks in everything.items() if not marks} == selected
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
