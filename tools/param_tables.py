#!/usr/bin/env python3
"""The README's parameter tables, rendered from the parameter specs.

The specs are the nodes' ``PARAMS`` tables and ``robot_model.ROBOT_PARAMS``, so the
README cannot drift from the code.

Each table in README.md follows a marker line ``<!-- param-table: KEY -->`` (KEY: ``robot``,
a node name, or ``launch.sim`` / ``launch.robot`` for the launch arguments); ``--write``
replaces the table after each marker, ``--check`` exits 1 when one differs
(``test/test_param_tables.py`` does the same check).

    eval "$(./agro env)" && . install/local_setup.bash   # from the repository root
    python tools/param_tables.py             # print every table, with its marker
    python tools/param_tables.py --check README.md
    python tools/param_tables.py --write README.md
"""
from __future__ import annotations

import argparse
import dataclasses
import importlib
import re
import sys
from typing import Mapping

MARKER = re.compile(r'^<!-- param-table: ([\w.-]+) -->$')


def specs() -> dict[str, tuple[str, Mapping, str]]:
    """Map KEY -> (heading, spec table, name prefix), robot first, then the graph's nodes.

    The nodes in graph order (nodes whose module has no ``PARAMS`` table of ``Param``
    are left out).
    """
    from agro_bringup.graph_table import ALL_NODES
    from agro_common.param_spec import Param
    from agro_common.robot_model import ROBOT_PARAMS, ROBOT_PREFIX

    from agro_bringup.param_files import robot_values

    # the robot's numbers are required parameters: the "default" column shows robot.yaml's
    values = robot_values()
    robot = {n: dataclasses.replace(s, default=values[n]) for n, s in ROBOT_PARAMS.items()}
    out = {'robot': ('robot (`robot.yaml`, every node that models the robot; the values are '
                     "robot.yaml's)", robot, ROBOT_PREFIX)}
    seen = set()
    for name, spec in ALL_NODES.items():
        module = importlib.import_module(spec.factory.partition(':')[0])
        table = getattr(module, 'PARAMS', None)
        if not isinstance(table, dict) or not table or \
                not all(isinstance(p, Param) for p in table.values()) or id(table) in seen:
            continue
        seen.add(id(table))
        files = ', '.join(f'`{f}`' for f in spec.config if f != 'robot.yaml')
        out[name] = (f'{name} ({files})', table, '')
    return out


def launch_table(graph: str) -> str:
    """Return the launch arguments of ``launch/<graph>.launch.py`` (agro_bringup.graph's table)."""
    from agro_bringup.graph import LAUNCH_ARGUMENTS
    lines = ['| argument | default | sets | meaning |', '|---|---|---|---|']
    for a in LAUNCH_ARGUMENTS[graph]:
        sets = f'`{a.node}` `{a.parameter}`' if a.node else "every node's namespace"
        default = a.default or "''"
        lines.append(f'| `{a.name}` | {default} | {sets} | {a.description} |')
    return '\n'.join(lines)


def keys() -> list[str]:
    """Every KEY a marker may name: the spec tables, and ``launch.<graph>``."""
    from agro_bringup.graph import LAUNCH_ARGUMENTS
    return list(specs()) + [f'launch.{g}' for g in LAUNCH_ARGUMENTS]


def render(key: str) -> str:
    """Return the markdown table of one KEY."""
    from agro_common.param_spec import markdown_table
    if key.startswith('launch.'):
        return launch_table(key[len('launch.'):])
    _, table, prefix = specs()[key]
    return markdown_table(table, prefix)


def readme_tables(text: str) -> list[tuple[str, int, int]]:
    """(KEY, first line index, end line index) of each marked table in a README."""
    lines = text.split('\n')
    found = []
    for i, line in enumerate(lines):
        m = MARKER.match(line.strip())
        if not m:
            continue
        start = i + 1
        end = start
        while end < len(lines) and lines[end].startswith('|'):
            end += 1
        found.append((m.group(1), start, end))
    return found


def update(text: str) -> str:
    """Return the README with every marked table re-rendered."""
    lines = text.split('\n')
    for key, start, end in reversed(readme_tables(text)):
        lines[start:end] = render(key).split('\n')
    return '\n'.join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--check', metavar='README', help='exit 1 if a marked table differs')
    p.add_argument('--write', metavar='README', help='re-render the marked tables in place')
    args = p.parse_args(argv)
    path = args.check or args.write
    if path is None:
        for key, (heading, _, _) in specs().items():
            print(f'### {heading}\n<!-- param-table: {key} -->\n{render(key)}\n')
        for key in keys():
            if key.startswith('launch.'):
                print(f"### {key[len('launch.'):]}.launch.py arguments\n"
                      f'<!-- param-table: {key} -->\n{render(key)}\n')
        return 0
    try:
        with open(path, encoding='utf-8') as f:
            text = f.read()
    except OSError as exc:
        print(f'param_tables: {exc}', file=sys.stderr)
        return 2
    unknown = sorted({k for k, _, _ in readme_tables(text)} - set(keys()))
    if unknown:
        print(f'param_tables: {path}: no parameter table {unknown[0]}', file=sys.stderr)
        return 1
    new = update(text)
    if args.write:
        with open(path, 'w', encoding='utf-8') as f:
            f.write(new)
        return 0
    if new != text:
        print(f'param_tables: {path}: a parameter table differs from the specs; run '
              f'python tools/param_tables.py --write {path}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
