"""The layers of .importlinter hold, checked by import-linter (pinned in requirements.lock).

The contracts: the ROS-free cores reach no rclpy and no ROS message package, agro_common
imports no other AGRO package, agro_drivers no agro_control/agro_sim/agro_bringup,
agro_control no agro_sim/agro_bringup/agro_drivers, agro_sim no agro_bringup/agro_drivers,
and no import cycle inside any package. grimp's graph has every import statement, the ones
inside functions too, so a cycle cannot hide behind a late import.
"""
import configparser
import os
import subprocess
import sys
import textwrap

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CONFIG = os.path.join(REPO, '.importlinter')
PACKAGES = ('agro_common', 'agro_control', 'agro_drivers', 'agro_sim', 'agro_bringup')


def lint_imports(config: str, cwd: str = REPO, pythonpath: str = ''
                 ) -> subprocess.CompletedProcess:
    exe = os.path.join(os.path.dirname(sys.executable), 'lint-imports')
    if not os.path.exists(exe):
        pytest.skip('lint-imports is not installed in this Python (requirements.lock pins '
                    'import-linter: run ./agro setup)')
    env = dict(os.environ)
    if pythonpath:
        env['PYTHONPATH'] = pythonpath + os.pathsep + env.get('PYTHONPATH', '')
    return subprocess.run([exe, '--config', config, '--no-cache'], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)


def _contract(name: str) -> configparser.SectionProxy:
    parser = configparser.ConfigParser()
    parser.read(CONFIG)
    return parser[f'importlinter:contract:{name}']


def _lines(value: str) -> list[str]:
    return [v.split('#')[0].strip() for v in value.splitlines()
            if v.split('#')[0].strip()]


def test_the_layers_hold():
    r = lint_imports(CONFIG)
    assert r.returncode == 0, f'lint-imports --config .importlinter:\n{r.stdout}{r.stderr}'
    assert 'broken' in r.stdout and ' 0 broken' in r.stdout, r.stdout


def test_every_ros_free_module_is_in_the_cores_contract():
    # A module of plain Python that is not listed could start importing rclpy unnoticed:
    # every module that reaches no ROS package today must be in the contract's list.
    grimp = pytest.importorskip('grimp')
    contract = _contract('ros-free-cores')
    listed = set(_lines(contract['source_modules']))
    ros = _lines(contract['forbidden_modules'])
    graph = grimp.build_graph(*PACKAGES, include_external_packages=True)
    ros = [m for m in ros if m in graph.modules]
    assert 'rclpy' in ros
    modules = sorted(m for m in graph.modules
                     if m.split('.')[0] in PACKAGES and not graph.find_children(m))
    unlisted = [m for m in modules if m not in listed
                and not any(graph.chain_exists(m, r) for r in ros)]
    assert not unlisted, (
        'these modules import no ROS: add them to the ros-free-cores contract in '
        '.importlinter so they stay that way: ' + ', '.join(unlisted))
    missing = sorted(listed - set(modules))
    assert not missing, f'.importlinter lists modules that do not exist: {missing}'


def test_the_contracts_catch_a_late_cycle_and_a_late_rclpy(tmp_path):
    # The same contract types on a two-module package whose cycle and whose rclpy import
    # are both inside functions: import-linter must report both (else the check above
    # would be vacuous).
    pkg = tmp_path / 'agro_probe'
    pkg.mkdir()
    (pkg / '__init__.py').write_text('')
    (pkg / 'a.py').write_text('def f():\n    from agro_probe import b\n    return b\n')
    (pkg / 'b.py').write_text('def g():\n    from agro_probe import a\n    import rclpy\n'
                              '    return a, rclpy\n')
    config = tmp_path / 'probe.ini'
    config.write_text(textwrap.dedent("""\
        [importlinter]
        root_package = agro_probe
        include_external_packages = True

        [importlinter:contract:core]
        name = probe core
        type = forbidden
        as_packages = False
        source_modules = agro_probe.b
        forbidden_modules = rclpy

        [importlinter:contract:cycles]
        name = probe cycles
        type = acyclic_siblings
        ancestors = agro_probe
        """))
    r = lint_imports(str(config), cwd=str(tmp_path), pythonpath=str(tmp_path))
    assert r.returncode == 1, r.stdout + r.stderr
    assert 'probe core BROKEN' in r.stdout and 'probe cycles BROKEN' in r.stdout, r.stdout
