"""mypy (pinned) is clean on agro_common and the ROS-free cores of agro_control and agro_sim.

mypy.ini names the files and the strictness (check_untyped_defs, no implicit Optional,
strict equality, unused ignores reported). The cores listed there are the ones the
ros-free-cores contract of .importlinter lists, so a new core is type-checked as well.
"""
import configparser
import importlib.util
import os
import subprocess
import sys

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CONFIG = os.path.join(REPO, 'mypy.ini')


def mypy(*args: str, cwd: str = REPO) -> subprocess.CompletedProcess:
    if importlib.util.find_spec('mypy') is None:
        pytest.skip('mypy is not installed in this Python (requirements.lock pins it: run '
                    './agro setup)')
    return subprocess.run([sys.executable, '-m', 'mypy', '--config-file', CONFIG, *args],
                          cwd=cwd, capture_output=True, text=True, timeout=900)


def _listed(value: str) -> list[str]:
    return [v.strip().rstrip(',') for v in value.splitlines() if v.strip()]


def test_the_cores_type_check():
    r = mypy()
    assert r.returncode == 0, f'mypy --config-file mypy.ini:\n{r.stdout}{r.stderr}'


def test_mypy_checks_the_cores_of_the_import_contract():
    ini = configparser.ConfigParser()
    ini.read(CONFIG)
    files = set(_listed(ini['mypy']['files']))
    contracts = configparser.ConfigParser()
    contracts.read(os.path.join(REPO, '.importlinter'))
    cores = _listed(contracts['importlinter:contract:ros-free-cores']['source_modules'])
    want = {'src/agro_common/agro_common'} | {
        f"src/{m.split('.')[0]}/{m.replace('.', '/')}.py" for m in cores
        if m.split('.')[0] in ('agro_control', 'agro_sim')}
    assert files == want, f'mypy.ini files: missing {sorted(want - files)}, ' \
        f'not a core {sorted(files - want)}'


def test_the_settings_catch_an_error_in_an_untyped_function(tmp_path):
    # check_untyped_defs: a body without annotations is checked too (the default skips it),
    # and an implicit Optional is refused
    bad = tmp_path / 'bad.py'
    bad.write_text('def f():\n    return 1 + "a"\n\n\ndef g(x: int = None) -> int:\n'
                   '    return 0\n')
    r = mypy('--cache-dir', str(tmp_path / 'cache'), str(bad), cwd=str(tmp_path))
    assert r.returncode == 1, r.stdout + r.stderr
    assert 'Unsupported operand types' in r.stdout and 'implicit Optional' in r.stdout, \
        r.stdout
