"""Every package's package.xml names what its code imports.

So `rosdep install` on the robot brings everything the nodes need (ROS packages by name,
Python libraries by their rosdep keys).
"""
import ast
import pathlib
import sys
import xml.etree.ElementTree as ET

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
SRC = ROOT / 'src'

ROSDEP_KEYS = {
    'numpy': 'python3-numpy', 'serial': 'python3-serial', 'yaml': 'python3-yaml',
    'matplotlib': 'python3-matplotlib', 'mcap': 'python3-mcap', 'mcap_ros2': 'python3-mcap',
    'scipy': 'python3-scipy', 'numba': 'python3-numba', 'casadi': 'python3-casadi',
    'osqp': 'python3-osqp', 'dask': 'python3-dask', 'distributed': 'python3-distributed',
    'PIL': 'python3-pil', 'mpl_toolkits': 'python3-matplotlib', 'imageio': 'python3-imageio',
    'lz4': 'python3-lz4', 'rosbags': 'python3-rosbags',
    'zstandard': 'python3-zstandard', 'backports': 'python3-zstandard',
    'compression': 'python3-zstandard',   # compression.zstd: Python 3.14's own, else a pip one
}
"""Python import name -> rosdep key (a key rosdep does not resolve on the robot's distro
is installed with pip there: docs/ROBOT.md says which)."""

LAUNCH_ONLY = {'launch', 'launch_ros'}
"""Imported by the launch files only; listed as exec_depend of agro_bringup."""


def _optional(tree: ast.AST) -> set[int]:
    """Ids of import nodes inside ``try: ... except ImportError``: optional features."""
    out: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Try) and any(
                isinstance(h.type, ast.Name) and h.type.id in ('ImportError',
                                                               'ModuleNotFoundError')
                for h in node.handlers):
            for sub in node.body:
                out.update(id(n) for n in ast.walk(sub))
    return out


def _imports(path: pathlib.Path) -> set[str]:
    names: set[str] = set()
    tree = ast.parse(path.read_text(), str(path))
    optional = _optional(tree)
    for node in ast.walk(tree):
        if id(node) in optional:
            continue
        if isinstance(node, ast.Import):
            names.update(a.name.split('.')[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split('.')[0])
    return names


def _ament_python_packages() -> list[pathlib.Path]:
    return sorted(p.parent for p in SRC.glob('*/setup.py'))


@pytest.mark.parametrize('pkg', _ament_python_packages(), ids=lambda p: p.name)
def test_package_xml_declares_every_import(pkg):
    xml = ET.parse(pkg / 'package.xml').getroot()
    declared = {e.text.strip() for e in xml if e.tag in ('depend', 'exec_depend')}
    files = [*(pkg / pkg.name).rglob('*.py'), *(pkg / 'launch').glob('*.py')]
    needed: dict[str, str] = {}
    for f in files:
        for name in _imports(f):
            if name in sys.stdlib_module_names or name in ('__future__', pkg.name):
                continue
            needed.setdefault(ROSDEP_KEYS.get(name, name), str(f.relative_to(ROOT)))
    missing = {k: v for k, v in needed.items() if k not in declared}
    assert not missing, f'{pkg.name}/package.xml lacks exec_depend for ' + ', '.join(
        f'{k} (imported in {v})' for k, v in sorted(missing.items()))


AGRO_DEPENDS_ALLOWED = {
    'agro_common': {'agro_msgs'},
    'agro_drivers': {'agro_common', 'agro_msgs'},
}
"""The AGRO packages a package may depend on at run time, where that is a promise: the
contracts package sits at the bottom, and a drivers-only install brings no control code
(and so no numba or casadi)."""

NO_HEAVY = ('agro_common', 'agro_drivers')
"""Packages whose install must not pull the compiled numerics (numba, casadi)."""


LAUNCHES = {'agro_bringup': {'agro_control', 'agro_drivers', 'agro_sim', 'agro_bringup'}}
"""Packages whose executables a package's launch files start (a dependency without an import)."""


def _run_depends(pkg: pathlib.Path) -> set[str]:
    xml = ET.parse(pkg / 'package.xml').getroot()
    return {e.text.strip() for e in xml if e.tag in ('depend', 'exec_depend', 'build_depend')}


@pytest.mark.parametrize('name', sorted(AGRO_DEPENDS_ALLOWED))
def test_the_lower_packages_depend_on_what_they_may(name):
    depends = _run_depends(SRC / name)
    agro = {d for d in depends if d.startswith('agro_')}
    extra = agro - AGRO_DEPENDS_ALLOWED[name]
    assert not extra, f'{name}/package.xml depends on {sorted(extra)}; it may depend on ' \
        f'{sorted(AGRO_DEPENDS_ALLOWED[name])} only'
    if name in NO_HEAVY:
        heavy = depends & {'python3-numba', 'python3-casadi'}
        assert not heavy, f'{name}/package.xml pulls {sorted(heavy)}'


@pytest.mark.parametrize('pkg', _ament_python_packages(), ids=lambda p: p.name)
def test_every_agro_dependency_is_imported(pkg):
    # a stale AGRO dependency (the drivers on agro_control) drags that package's own
    # dependencies onto every install
    files = [*(pkg / pkg.name).rglob('*.py'), *(pkg / 'launch').glob('*.py')]
    imported = set().union(*(_imports(f) for f in files)) | LAUNCHES.get(pkg.name, set())
    declared = {d for d in _run_depends(pkg) if d.startswith('agro_')}
    unused = sorted(declared - imported)
    assert not unused, f'{pkg.name}/package.xml depends on {unused}, which its code never ' \
        'imports'
