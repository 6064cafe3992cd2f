"""vulture (pinned) finds no dead code in the packages under src/.

What the code, its tests, the benches and the tools use counts as used; what only rclpy,
setuptools or numba use is named in vulture_whitelist.py. Tests themselves are not
checked (pytest collects their functions by name).
"""
import glob
import os

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MIN_CONFIDENCE = 60
"""vulture's lowest confidence: unused functions, classes, attributes, properties."""


def dead_code(*extra: str) -> list[str]:
    vulture = pytest.importorskip('vulture')
    v = vulture.Vulture(verbose=False)
    here = os.getcwd()
    os.chdir(REPO)
    try:
        paths = [*sorted(glob.glob('src/*/agro_*')), *sorted(glob.glob('src/*/launch')),
                 *sorted(glob.glob('src/*/test')), 'test', 'bench', 'tools',
                 'vulture_whitelist.py', *extra]
        v.scavenge(paths, exclude=['*/build/*', '*/install/*'])
        items = v.get_unused_code(min_confidence=MIN_CONFIDENCE)
    finally:
        os.chdir(here)
    out = []
    for item in items:
        path = os.path.abspath(os.path.join(REPO, str(item.filename)))
        rel = os.path.relpath(path, REPO)
        if (rel.startswith('src/') and '/test/' not in rel) or path in extra:
            out.append(f'{rel}:{item.first_lineno}: {item.message} ({item.confidence}%)')
    return out


def test_src_has_no_dead_code():
    found = dead_code()
    assert not found, 'vulture found unused code (delete it, or name what uses it in ' \
        'vulture_whitelist.py):\n' + '\n'.join(found)


def test_the_check_finds_dead_code(tmp_path):
    # an unused function is reported (a module scanned with src/, outside the tree)
    probe = tmp_path / 'probe.py'
    probe.write_text('def never_called_anywhere_xyz():\n    return 1\n')
    found = dead_code(str(probe))
    assert any('never_called_anywhere_xyz' in line for line in found), found
