"""agro_drivers imports on a drivers-only install: no numba, no casadi, no other AGRO package.

A fresh interpreter gets a meta-path finder that refuses numba, casadi, agro_control,
agro_sim and agro_bringup (as if they were not installed, whatever this venv holds), then
imports every module of agro_drivers. package.xml promises the same: agro_common and
agro_msgs are its only AGRO dependencies (test/test_package_xml.py).
"""
import os
import subprocess
import sys
import textwrap

ABSENT = ('numba', 'casadi', 'agro_control', 'agro_sim', 'agro_bringup')

CHECK = textwrap.dedent("""\
    import importlib, importlib.abc, pkgutil, sys

    ABSENT = {absent!r}

    class Absent(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split('.')[0] in ABSENT:
                raise ImportError(f'No module named {{name!r}} (blocked: a drivers-only install)')
            return None

    sys.meta_path.insert(0, Absent())
    import agro_drivers
    names = sorted(m.name for m in pkgutil.walk_packages(agro_drivers.__path__, 'agro_drivers.'))
    for name in names:
        importlib.import_module(name)
    loaded = sorted(m for m in sys.modules if m.split('.')[0] in ABSENT)
    assert not loaded, loaded
    print(len(names), 'modules:', ' '.join(names))
    """)


def test_every_driver_module_imports_without_numba_casadi_or_control():
    r = subprocess.run([sys.executable, '-c', CHECK.format(absent=ABSENT)],
                       capture_output=True, text=True, timeout=300, env=dict(os.environ))
    assert r.returncode == 0, f'agro_drivers needs a blocked package:\n{r.stderr}'
    for device in ('um7', 'odrive', 'maestro', 'sbus'):
        assert f'agro_drivers.{device}.node' in r.stdout, r.stdout


def test_the_blocker_blocks():
    # the same finder makes an import of agro_control fail (so the check above can fail)
    probe = CHECK.format(absent=ABSENT).replace('import agro_drivers\n',
                                                'import agro_control\nimport agro_drivers\n')
    r = subprocess.run([sys.executable, '-c', probe], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode != 0 and 'blocked: a drivers-only install' in r.stderr, r.stderr
