"""One home for the small frozen dataclasses of plain numbers.

Gains, thresholds, pad and contact constants: each field is checked at construction, and
the class is built from a flat mapping of parameter values. No ROS imports.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from typing import Any, ClassVar, Mapping, Optional


class NumberFields:
    """Mixin for a dataclass whose fields are all numbers.

    A subclass sets ``field_label`` (the noun of the error, e.g. ``'attitude gain'``),
    ``field_positive`` (True: every field must be > 0; False: >= 0), ``field_rule`` (how
    the error states that rule) and, for keys that may carry a prefix, ``key_prefix``
    (``'pad'``: :meth:`from_mapping` takes ``'pad.name'`` or ``'name'``). A subclass with
    checks of its own calls ``super().__post_init__()`` first.
    """

    field_label: ClassVar[str] = 'parameter'
    field_positive: ClassVar[bool] = False
    field_rule: ClassVar[str] = 'finite and >= 0'
    key_prefix: ClassVar[Optional[str]] = None

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            v = getattr(self, f.name)
            ok = isinstance(v, numbers.Real) and math.isfinite(v) and \
                (float(v) > 0 if self.field_positive else float(v) >= 0)
            if not ok:
                raise ValueError(f'{self.field_label} {f.name} must be {self.field_rule}, '
                                 f'got {v!r}')

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> Any:
        """Build from a mapping holding (at least) every field name.

        Each key may carry the ``key_prefix`` and a dot; other keys are ignored. A missing
        field raises ValueError naming it.
        """
        names = [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]
        lead = f'{cls.key_prefix}.' if cls.key_prefix else None
        flat = {k[len(lead):] if lead and k.startswith(lead) else k: v
                for k, v in values.items()}
        missing = [n for n in names if n not in flat]
        if missing:
            raise ValueError(f'{cls.field_label} values missing: {missing}')
        return cls(**{n: float(flat[n]) for n in names})
