"""Mend the ROS 2 wheels' exported CMake targets inside a virtual environment.

The PyPI wheels were built on a manylinux image; their ``share/*/cmake/*Export.cmake``
files name that machine's Python and numpy include directories
(``/opt/python/cp311-cp311/...``). CMake refuses an imported target whose include path
does not exist, so building an interface package fails. This rewrites those paths to
this interpreter's include directory and the venv's numpy headers. It only touches files
inside the venv given as the argument, and running it twice changes nothing.
"""
import glob
import os
import re
import sys
import sysconfig


def main(venv: str) -> int:
    import numpy

    python_include = sysconfig.get_paths()['include']
    numpy_include = numpy.get_include()
    pattern = re.compile(
        r'/opt/python/cp311-cp311/(?:include/python3\.11|lib/python3\.11/site-packages/'
        r'numpy/(?:_core|core)/include)')

    def replace(match: 're.Match[str]') -> str:
        return numpy_include if 'numpy' in match.group(0) else python_include

    for path in (python_include, numpy_include):
        if not os.path.isdir(path):
            print(f'include directory {path} is missing: install the Python 3.11 headers '
                  '(Debian: python3.11-dev)', file=sys.stderr)
            return 1
    changed = 0
    for name in glob.glob(os.path.join(venv, 'share', '*', 'cmake', '*.cmake')):
        with open(name, encoding='utf-8') as f:
            text = f.read()
        new = pattern.sub(replace, text)
        if new != text:
            with open(name, 'w', encoding='utf-8') as f:
                f.write(new)
            changed += 1
    print(f'mended {changed} CMake files (python: {python_include}, numpy: {numpy_include})')
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1]))
