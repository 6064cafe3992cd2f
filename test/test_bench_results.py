"""A bench script's results file: what it printed, with its command, date, load and commit."""
import os
import re
import subprocess
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

SCRIPT = """
import sys
sys.path.insert(0, {bench!r})
from results import run_recorded

def main():
    print('figure 42')
    return int(sys.argv[1])

sys.exit(run_recorded('probe', main, skip_if=('--child',)))
"""


def _run(tmp_path, *args):
    script = tmp_path / 'probe.py'
    script.write_text(SCRIPT.format(bench=os.path.join(REPO, 'bench')))
    env = dict(os.environ, AGRO_RESULTS_DIR=str(tmp_path / 'out'))
    return subprocess.run([sys.executable, str(script), *args], env=env, capture_output=True,
                          text=True, timeout=60)


def test_a_run_writes_what_it_printed_with_command_date_load_and_commit(tmp_path):
    done = _run(tmp_path, '0', '--seed=3')
    assert done.returncode == 0 and 'figure 42' in done.stdout
    text = (tmp_path / 'out' / 'probe.md').read_text()
    assert re.search(r'- command: `python \S*probe\.py 0 --seed=3`', text)
    assert re.search(r'- date: \d{4}-\d\d-\d\d \d\d:\d\d UTC', text)
    assert re.search(r'- load average \(1, 5, 15 min\): [\d.]+ [\d.]+ [\d.]+ at the start', text)
    assert re.search(r'- commit: [0-9a-f]{7,}', text)
    assert '```text\nfigure 42\n```' in text


def test_a_failed_run_or_a_child_process_writes_no_file(tmp_path):
    assert _run(tmp_path, '1').returncode == 1
    assert _run(tmp_path, '0', '--child').returncode == 0
    assert not (tmp_path / 'out').exists()
