"""Parameter specifications.

Name, type, default, range, unit and description in one place (no ROS imports).

Each node keeps one table ``{name: Param(...)}`` in the package that owns it. The table is
what the node declares (:func:`agro_common.ros_params.declare_params`), what checks every
value at start (a one-line :class:`ParamError` naming the parameter), and what the tables of
docs/PARAMETERS.md are made from (:func:`markdown_table`). YAML files only override.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping, Optional, Sequence

TYPES = ('bool', 'int', 'float', 'str', 'bool[]', 'int[]', 'float[]', 'str[]')


class ParamError(ValueError):
    """A parameter value that is not allowed; the message is one line naming it."""


def _infer_type(default: Any) -> str:
    if isinstance(default, bool):
        return 'bool'
    if isinstance(default, int):
        return 'int'
    if isinstance(default, float):
        return 'float'
    if isinstance(default, str):
        return 'str'
    if isinstance(default, (list, tuple)) and default:
        return _infer_type(default[0]) + '[]'
    raise TypeError(f'cannot infer a parameter type from {default!r}; give type=')


@dataclasses.dataclass(frozen=True)
class Param:
    """One parameter.

    :param default: the value when nothing overrides it; ``None`` makes the parameter
        required (it must come from a parameter file, e.g. the robot's), and then ``type``
        must be given.
    :param description: one line, for ``ros2 param describe`` and docs/PARAMETERS.md.
    :param unit: the unit ('' for none); also in the parameter's name by convention.
    :param low, high: inclusive range of a number, or of each element of a number array.
    :param choices: the allowed values of a string (or of each element of a string array).
    :param length: exact length of an array; ``min_length`` a lower bound.
    :param nonempty: strings (or string elements) may not be empty.
    :param type: one of :data:`TYPES`; inferred from ``default`` when not given.
    :param read_only: declared read-only (read once at start).
    """

    default: Any
    description: str
    unit: str = ''
    low: Optional[float] = None
    high: Optional[float] = None
    choices: Optional[tuple[str, ...]] = None
    length: Optional[int] = None
    min_length: Optional[int] = None
    nonempty: bool = False
    type: Optional[str] = None
    read_only: bool = True

    def __post_init__(self) -> None:
        t = self.type or _infer_type(self.default)
        if t not in TYPES:
            raise TypeError(f'unknown parameter type {t!r}')
        object.__setattr__(self, 'type', t)
        if t in ('float', 'float[]') and self.default is not None:
            d = self.default
            object.__setattr__(self, 'default', [float(x) for x in d] if t == 'float[]'
                               else float(d))
        if self.default is not None:
            self.check('<default>', self.default)

    @property
    def type_name(self) -> str:
        """The parameter's type, one of :data:`TYPES` (given, or inferred from the default)."""
        assert self.type is not None   # __post_init__ sets it
        return self.type

    @property
    def is_array(self) -> bool:
        """Whether the parameter is an array."""
        return self.type_name.endswith('[]')

    @property
    def element_type(self) -> str:
        """The scalar type (of the elements, for an array)."""
        return self.type_name[:-2] if self.is_array else self.type_name

    def range_text(self) -> str:
        """Return the allowed values, for messages and the docs ('' when anything goes)."""
        parts = []
        if self.low is not None or self.high is not None:
            lo = '-inf' if self.low is None else f'{self.low:g}'
            hi = 'inf' if self.high is None else f'{self.high:g}'
            parts.append(f'[{lo}, {hi}]' + (f' {self.unit}' if self.unit else ''))
        if self.choices:
            parts.append(' or '.join(self.choices))
        if self.length is not None:
            parts.append(f'{self.length} values')
        elif self.min_length is not None:
            parts.append(f'at least {self.min_length} values')
        if self.nonempty:
            parts.append('not empty')
        return ', '.join(parts)

    def _check_scalar(self, name: str, value: Any) -> Any:
        et = self.element_type
        if et == 'bool':
            if not isinstance(value, bool):
                raise ParamError(f'parameter {name} = {value!r}: must be true or false')
            return value
        if et == 'str':
            if not isinstance(value, str):
                raise ParamError(f'parameter {name} = {value!r}: must be a string')
            if self.nonempty and not value:
                raise ParamError(f'parameter {name}: an empty string is not allowed')
            if self.choices and value not in self.choices:
                raise ParamError(f'parameter {name} = {value!r}: must be one of '
                                 f'{", ".join(self.choices)}')
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParamError(f'parameter {name} = {value!r}: must be a number')
        if et == 'int' and not isinstance(value, int):
            raise ParamError(f'parameter {name} = {value!r}: must be an integer')
        if not math.isfinite(value):
            raise ParamError(f'parameter {name} = {value!r}: must be a finite number')
        if (self.low is not None and value < self.low) or \
                (self.high is not None and value > self.high):
            raise ParamError(f'parameter {name} = {value!r}: must be in {self.range_text()}')
        return float(value) if et == 'float' else value

    def check(self, name: str, value: Any) -> Any:
        """Return the value, normalised, or :class:`ParamError`.

        Ints of a float parameter become floats, arrays lists. The error names ``name``
        and what is allowed.
        """
        if value is None:
            raise ParamError(f'parameter {name} is not set ({self.description}); '
                             'give it in a parameter file or with -p')
        if not self.is_array:
            return self._check_scalar(name, value)
        if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) and \
                not hasattr(value, '__len__'):
            raise ParamError(f'parameter {name} = {value!r}: must be a list')
        values = list(value)
        if self.length is not None and len(values) != self.length:
            raise ParamError(f'parameter {name} has {len(values)} values: needs {self.length}')
        if self.min_length is not None and len(values) < self.min_length:
            raise ParamError(f'parameter {name} has {len(values)} values: needs at least '
                             f'{self.min_length}')
        return [self._check_scalar(f'{name}[{i}]', v) for i, v in enumerate(values)]


def validate(specs: Mapping[str, Param], values: Mapping[str, Any],
             prefix: str = '') -> dict[str, Any]:
    """Every value checked against its spec; unknown names refused (one-line errors)."""
    unknown = sorted(set(values) - set(specs))
    if unknown:
        raise ParamError(f'unknown parameter {prefix}{unknown[0]}'
                         + (f' (and {len(unknown) - 1} more)' if len(unknown) > 1 else ''))
    out = {}
    for name, spec in specs.items():
        out[name] = spec.check(prefix + name, values.get(name, spec.default))
    return out


def defaults(specs: Mapping[str, Param]) -> dict[str, Any]:
    """Return the defaults of a table (required parameters left out)."""
    return {n: s.default for n, s in specs.items() if s.default is not None}


def _fmt(value: Any) -> str:
    if value is None:
        return '(required)'
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return f'{value:g}'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(_fmt(v) for v in value) + ']'
    return str(value) if value != '' else "''"


def markdown_table(specs: Mapping[str, Param], prefix: str = '') -> str:
    """Return the markdown table of one node: parameter, type, default, range, meaning."""
    lines = ['| parameter | type | default | range | meaning |', '|---|---|---|---|---|']
    for name, s in specs.items():
        lines.append(f'| `{prefix}{name}` | {s.type} | {_fmt(s.default)} | '
                     f'{s.range_text() or "any"} | {s.description} |')
    return '\n'.join(lines)
