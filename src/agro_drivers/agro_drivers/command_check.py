"""What the actuator drivers check in every command before acting on it (no ROS imports).

rclpy publishes a ``float64[4]`` field given 0, 3 or 5 values unless
``ROS_PYTHON_CHECK_FIELDS=1``: the serialiser copies 4 values anyway, so a subscriber
receives 4, the missing ones read from whatever memory followed the Python array (measured:
pointers and small integers, which as doubles are subnormal numbers, or 0), and a fifth is
dropped. A command is therefore refused as a whole (never acted on, no element of it used)
when it has the wrong length (possible in-process), a NaN or infinity, or a subnormal value
(the trace of uninitialised memory; no real setpoint is below 2.2e-308). A 5-value message
arrives as its first 4 values and cannot be told from a good one: publishers must run with
``ROS_PYTHON_CHECK_FIELDS=1``. Every refusal is counted by kind; the first of each kind is
logged, and the counts go on ``/diagnostics``.
"""
from __future__ import annotations

import collections
import math
import sys
from typing import Any, Optional, Sequence

from agro_common import signing

# refusal kinds (the keys of the counts on /diagnostics)
NO_MODE = 'no /mode'
MODE_STALE = '/mode stale'
TWO_SESSIONS = 'two /mode sessions'
FOREIGN = 'foreign publisher'
FAULT = 'mode FAULT'
DISARMED = 'disarmed'
WRONG_SESSION = 'wrong session'
BAD_LENGTH = 'wrong length'
NON_FINITE = 'non-finite'
UNINITIALISED = 'uninitialised'
BAD_MODE = 'unknown mode'
UNSIGNED = signing.UNSIGNED
BAD_MAC = signing.BAD_MAC
REPLAYED = signing.REPLAYED
SIGNATURE_KINDS = frozenset((UNSIGNED, BAD_MAC, REPLAYED))
"""Refusals of a keyed driver: a command or ``/mode`` unsigned, mis-signed or replayed."""

WARN_KINDS = frozenset((NO_MODE, MODE_STALE, TWO_SESSIONS, FOREIGN, WRONG_SESSION,
                        BAD_LENGTH, NON_FINITE, UNINITIALISED, BAD_MODE)) | SIGNATURE_KINDS
"""Refusals that point at something wrong in the graph (WARN); disarmed and FAULT are the
gate doing its job (OK: the mode manager reports FAULT itself)."""

_GATE_KINDS = (('no /mode', NO_MODE), ('/mode stale', MODE_STALE),
               ('two /mode sessions', TWO_SESSIONS), ('foreign publisher', FOREIGN),
               ('mode FAULT', FAULT), ('disarmed', DISARMED))


def gate_kind(why_disabled: str) -> str:
    """Return the refusal kind of an :class:`agro_common.actuator_gate.ActuatorGate` reason."""
    for prefix, kind in _GATE_KINDS:
        if why_disabled.startswith(prefix):
            return kind
    return why_disabled


def check_values(values: Sequence[Any], names: Sequence[str]) -> tuple[Optional[list[float]],
                                                                         str, str]:
    """Check ``values``: one finite, non-subnormal number per name.

    ``(floats, '', '')`` when ``values`` has one finite, non-subnormal number per name,
    else ``(None, kind, reason)`` with kind :data:`BAD_LENGTH`, :data:`NON_FINITE` or
    :data:`UNINITIALISED`.
    """
    n = len(values)
    if n != len(names):
        return None, BAD_LENGTH, f'{n} values instead of {len(names)}'
    out = [float(v) for v in values]
    for name, v in zip(names, out):
        if not math.isfinite(v):
            return None, NON_FINITE, f'{name} = {v}'
        if v != 0.0 and abs(v) < sys.float_info.min:
            return None, UNINITIALISED, f'{name} = {v!r} (subnormal: a message of the wrong ' \
                'length, published without ROS_PYTHON_CHECK_FIELDS=1?)'
    return out, '', ''


class Refusals:
    """Counts of refused commands by kind."""

    def __init__(self) -> None:
        self.counts: collections.Counter[str] = collections.Counter()
        self.last = ''
        """The last refusal, kind and detail ('' before any)."""
        self._warned_at_report = 0

    def refuse(self, kind: str, detail: str = '') -> bool:
        """Count one refusal; True when it is the first of its kind (log it then)."""
        first = kind not in self.counts
        self.counts[kind] += 1
        self.last = f'{kind}: {detail}' if detail else kind
        return first

    @property
    def warnings(self) -> int:
        """Refusals of the :data:`WARN_KINDS` so far."""
        return sum(c for k, c in self.counts.items() if k in WARN_KINDS)

    def new_warnings(self) -> int:
        """Refusals of the WARN kinds since the last call (for a periodic report)."""
        total = self.warnings
        new, self._warned_at_report = total - self._warned_at_report, total
        return new
