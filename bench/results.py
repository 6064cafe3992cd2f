"""Results files: each benchmark or study writes what it measured to ``docs/results/<name>.md``.

A figure in the documentation is a link to the file its script wrote, never a number copied
into prose. Each file records what makes a figure comparable: the UTC date, the load average
when the run started and ended (the machine may be shared), the exact command and the commit.

    from results import run_recorded           # bench/ is on the path of bench scripts
    if __name__ == '__main__':
        sys.exit(run_recorded('bench_sim', main))

``run_recorded`` tees what ``main`` prints into the file (as a text block) when ``main``
returns 0 or None; a run that fails or is interrupted leaves the last file as it was.
``AGRO_RESULTS_DIR`` in the environment writes elsewhere (tests, trial runs).
"""
from __future__ import annotations

import datetime
import io
import os
import shlex
import subprocess
import sys
from typing import Callable, Optional, Sequence

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def results_dir() -> str:
    """Return the folder results files go to (``docs/results``, or ``AGRO_RESULTS_DIR``)."""
    return os.environ.get('AGRO_RESULTS_DIR') or os.path.join(REPO, 'docs', 'results')


def commit() -> str:
    """Return the short commit, with ``+changes`` when tracked code differs from it.

    Markdown files do not count: a run may go on while the documentation is edited.
    """
    def git(*args: str) -> str:
        return subprocess.run(['git', '-C', REPO, *args], capture_output=True, text=True,
                              timeout=10).stdout.strip()
    try:
        head = git('rev-parse', '--short', 'HEAD') or 'unknown'
        dirty = git('status', '--porcelain', '--untracked-files=no', '--', '.', ':(exclude)*.md')
    except (OSError, subprocess.SubprocessError):
        return 'unknown'
    return head + ('+changes' if dirty else '')


def command_line(argv: Optional[Sequence[str]] = None) -> str:
    """Return the command as typed from the repository root: ``python <script> <args>``."""
    argv = list(sys.argv if argv is None else argv)
    script = os.path.relpath(os.path.abspath(argv[0]), REPO) if argv else '?'
    return shlex.join(['python', script, *argv[1:]])


def _load() -> str:
    one, five, fifteen = os.getloadavg()
    return f'{one:.2f} {five:.2f} {fifteen:.2f}'


def write_results(name: str, command: str, body_markdown: str,
                  load_at_start: Optional[str] = None) -> str:
    """Write ``<results dir>/<name>.md`` and return its path.

    The header holds the date (UTC), the load average (1, 5, 15 min; at the start of the
    run when given, and now), the number of cores, the commit and ``command``.
    """
    now = datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')
    load_now = _load()
    load = f'{load_at_start} at the start, {load_now} at the end' if load_at_start \
        else load_now
    text = (f'# {name}\n\n'
            f'Written by the script that measured it; do not edit by hand, run the command '
            f'again.\n\n'
            f'- command: `{command}`\n'
            f'- date: {now}\n'
            f'- load average (1, 5, 15 min): {load}, on {os.cpu_count()} cores\n'
            f'- commit: {commit()}\n\n'
            f'{body_markdown.rstrip()}\n')
    folder = results_dir()
    os.makedirs(folder, exist_ok=True)
    path = os.path.join(folder, f'{name}.md')
    with open(path, 'w', encoding='utf-8') as f:
        f.write(text)
    return path


class _Tee(io.TextIOBase):
    """Write to a stream and keep a copy."""

    def __init__(self, stream):
        self.stream = stream
        self.copy = io.StringIO()

    def write(self, s: str) -> int:
        self.copy.write(s)
        return self.stream.write(s)

    def flush(self) -> None:
        self.stream.flush()

    def isatty(self) -> bool:
        return self.stream.isatty()

    def fileno(self) -> int:
        return self.stream.fileno()


def run_recorded(name: str, main: Callable[[], Optional[int]],
                 skip_if: Sequence[str] = ()) -> Optional[int]:
    """Run ``main()``, print as usual, and write what it printed to the results file.

    ``skip_if``: command-line flags of the script's own child processes (``--child``):
    a run with one of them only runs ``main``.
    """
    if any(arg.split('=')[0] in skip_if for arg in sys.argv[1:]):
        return main()
    command = command_line()
    load_at_start = _load()
    tee = _Tee(sys.stdout)
    sys.stdout = tee
    try:
        rc = main()
    finally:
        sys.stdout = tee.stream
    if rc in (0, None):
        body = '```text\n' + tee.copy.getvalue().rstrip() + '\n```'
        path = write_results(name, command, body, load_at_start)
        print(f'results: {os.path.relpath(path)}', file=sys.stderr)
    return rc
