#!/usr/bin/env python3
"""The parameter tables of docs/PARAMETERS.md, rendered from the parameter specs.

The specs are the nodes' ``PARAMS`` tables and ``robot_model.ROBOT_PARAMS``, so the
documentation cannot drift from the code.

Each table in docs/PARAMETERS.md follows a marker line ``<!-- param-table: KEY -->`` (KEY:
``robot``, a node name, ``sim.overrides`` for the scenario overrides, or ``launch.sim`` /
``launch.robot`` for the launch arguments).
``--write`` replaces the table after each marker and appends, with a heading, the table of
every KEY the file has no marker for yet (a new node); ``--check`` exits 1 when a table
differs or is missing (``test/test_param_tables.py`` does the same check). Both default to
docs/PARAMETERS.md; a file with no marker at all is refused (the README has no tables).

    eval "$(./agro env)" && . install/local_setup.bash   # from the repository root
    python tools/param_tables.py             # print every table, with its marker
    python tools/param_tables.py --check docs/PARAMETERS.md
    python tools/param_tables.py --write docs/PARAMETERS.md   # after adding a parameter
"""
from __future__ import annotations

import argparse
import dataclasses
import importlib
import os
import re
import sys
from typing import Mapping

MARKER = re.compile(r'^<!-- param-table: ([\w.-]+) -->$')
DEFAULT = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'docs',
                       'PARAMETERS.md')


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


OVERRIDES_KEY = 'sim.overrides'


def keys() -> list[str]:
    """Every KEY a marker may name: the spec tables, the overrides, ``launch.<graph>``."""
    from agro_bringup.graph import LAUNCH_ARGUMENTS
    return list(specs()) + [OVERRIDES_KEY] + [f'launch.{g}' for g in LAUNCH_ARGUMENTS]


def render(key: str) -> str:
    """Return the markdown table of one KEY."""
    from agro_common.param_spec import markdown_table
    if key.startswith('launch.'):
        return launch_table(key[len('launch.'):])
    if key == OVERRIDES_KEY:
        from agro_sim.sim_node import override_markdown_table
        return override_markdown_table()
    _, table, prefix = specs()[key]
    return markdown_table(table, prefix)


def marked_tables(text: str) -> list[tuple[str, int, int]]:
    """(KEY, first line index, end line index) of each marked table in a file."""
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


def heading(key: str) -> str:
    """Return the heading of KEY's section (for a table the file does not have yet)."""
    if key.startswith('launch.'):
        return f"`{key[len('launch.'):]}.launch.py` arguments"
    if key == OVERRIDES_KEY:
        return 'scenario overrides (`sim` parameters and `agro throw` options)'
    return specs()[key][0]


def missing(text: str) -> list[str]:
    """Every KEY of the specs the text has no marked table for, in the specs' order."""
    have = {k for k, _, _ in marked_tables(text)}
    return [k for k in keys() if k not in have]


def update(text: str, append_missing: bool = False) -> str:
    """Return the text with every marked table re-rendered (and the missing ones appended)."""
    lines = text.split('\n')
    for key, start, end in reversed(marked_tables(text)):
        lines[start:end] = render(key).split('\n')
    new = '\n'.join(lines)
    if append_missing:
        for key in missing(text):
            new = new.rstrip('\n') + (f'\n\n### {heading(key)}\n<!-- param-table: {key} -->\n'
                                      f'{render(key)}\n')
    return new


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--check', metavar='FILE', nargs='?', const=DEFAULT,
                   help='exit 1 if a table differs or is missing (default docs/PARAMETERS.md)')
    p.add_argument('--write', metavar='FILE', nargs='?', const=DEFAULT,
                   help='re-render the tables in place, append missing ones '
                        '(default docs/PARAMETERS.md)')
    args = p.parse_args(argv)
    path = args.check or args.write
    if path is None:
        for key, (title, _, _) in specs().items():
            print(f'### {title}\n<!-- param-table: {key} -->\n{render(key)}\n')
        for key in keys():
            if key not in specs():
                print(f'### {heading(key)}\n<!-- param-table: {key} -->\n{render(key)}\n')
        return 0
    try:
        with open(path, encoding='utf-8') as f:
            text = f.read()
    except OSError as exc:
        print(f'param_tables: {exc}', file=sys.stderr)
        return 2
    if not marked_tables(text):
        print(f'param_tables: {path} has no param-table marker; the tables live in '
              f'docs/PARAMETERS.md: python tools/param_tables.py --write docs/PARAMETERS.md',
              file=sys.stderr)
        return 1
    unknown = sorted({k for k, _, _ in marked_tables(text)} - set(keys()))
    if unknown:
        print(f'param_tables: {path}: no parameter table {unknown[0]}', file=sys.stderr)
        return 1
    new = update(text, append_missing=True)
    if args.write:
        with open(path, 'w', encoding='utf-8') as f:
            f.write(new)
        return 0
    if new != text:
        print(f'param_tables: {path}: a parameter table differs from the specs or is missing; '
              f'run python tools/param_tables.py --write {path}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
