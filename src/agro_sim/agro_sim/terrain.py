"""The ground under the simulated robot (no ROS imports).

A flat floor at z = 0, optionally a raised floor (a ledge) of ``ledge_height_m`` for
x < ``ledge_edge_x_m``, and optional smooth bumps on the floor: half-period cosine humps
across the whole width, each ``(start_x_m, length_m, height_m)``.

The floor is ``rigid`` (the tyre's own radial compliance is the only give) or a compliant
landing ``pad``: a foam layer of ``thickness_m`` whose top is at z = 0, compressed under each
wheel in series with the tyre and under the chassis directly (:class:`PadParams`).
"""
from __future__ import annotations

import dataclasses
import functools
from typing import Optional

import numpy as np

from agro_control.number_fields import NumberFields

TERRAIN_KINDS = ('rigid', 'pad')
"""Floor types: ``rigid`` (today's hard floor) and ``pad`` (a foam landing pad on it)."""

PAD_STRAIN_CAP = 0.95
"""Beyond this compressive strain the foam law continues along its tangent (finite, steep)."""


@dataclasses.dataclass(frozen=True)
class PadParams(NumberFields):
    """A foam landing pad: thickness, its compressive loading curve and hysteresis.

    Nominal compressive stress of the foam (loading) at strain e = compression / thickness,
    a Avalle-type law (an elastic rise into a plateau, plus densification)::

        sigma(e) = s_p (1 - exp(-E e / s_p)) + s_d (e / (1 - e)) ** n

    Unloading follows ``unloading_ratio`` times the loading curve (the foam's hysteresis
    loss is 1 - unloading_ratio), blended smoothly over ``hysteresis_speed_m_s`` of
    compression rate, so the pad only ever takes energy out. The stress acts on the
    wheel's footprint in the foam, ``tyre_width_m`` times the chord of the rim at that
    depth (the full diameter once the wheel is a radius deep), and on the chassis underside.
    The numbers and their sources are in agro_bringup/config/sim.yaml (``pad.*``).
    """

    field_label = 'pad parameter'
    field_positive = True
    field_rule = 'a positive number'
    key_prefix = 'pad'  # from_mapping takes {'pad.name': value} or {'name': value}

    thickness_m: float
    modulus_pa: float
    plateau_stress_pa: float
    densification_stress_pa: float
    densification_exponent: float
    unloading_ratio: float
    hysteresis_speed_m_s: float
    tyre_width_m: float

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.unloading_ratio > 1.0:
            raise ValueError('pad parameter unloading_ratio must be in (0, 1]')

    @classmethod
    def from_config(cls) -> 'PadParams':
        """Return the ``pad.*`` defaults of the sim node's parameter table (sim_params)."""
        from agro_sim.sim_params import pad_defaults
        return cls.from_mapping(pad_defaults())

    def as_array(self) -> np.ndarray:
        """Return the numbers in field order (the compiled kernel's layout)."""
        return np.array([getattr(self, f.name) for f in dataclasses.fields(self)], dtype=float)

    def stress_pa(self, strain: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return the loading stress [Pa] and its slope d sigma / d strain.

        At compressive strains.
        """
        return foam_stress(np.asarray(strain, dtype=float), self.modulus_pa,
                           self.plateau_stress_pa, self.densification_stress_pa,
                           self.densification_exponent)


def foam_stress(e, modulus, plateau, dens, expo):
    """Return the loading stress and slope of the foam law (see :class:`PadParams`).

    Works on numpy arrays and on floats (the compiled kernel uses the same arithmetic).
    """
    e = np.maximum(e, 0.0)
    cap = PAD_STRAIN_CAP
    ec = np.minimum(e, cap)
    ex = np.exp(-modulus * ec / plateau)
    r = ec / (1.0 - ec)
    rn = r ** expo
    sig = plateau * (1.0 - ex) + dens * rn
    slope = modulus * ex + dens * expo * np.where(r > 0.0, rn / np.maximum(r, 1e-300), 0.0) \
        / (1.0 - ec) ** 2
    sig = sig + slope * (e - ec)
    return sig, slope


@dataclasses.dataclass(frozen=True)
class Terrain:
    """Floor, optional ledge and bumps. Heights in metres, world frame (z up)."""

    ledge_height_m: float = 0.0
    ledge_edge_x_m: float = 0.0
    bumps: tuple[tuple[float, float, float], ...] = ()
    kind: str = 'rigid'                 # one of TERRAIN_KINDS
    pad: Optional[PadParams] = None     # the pad's numbers (kind 'pad'; from sim.yaml if None)

    def __post_init__(self) -> None:
        if self.kind not in TERRAIN_KINDS:
            raise ValueError(f"terrain '{self.kind}' unknown (choose from "
                             f"{', '.join(TERRAIN_KINDS)})")
        if self.kind == 'pad' and self.pad is None:
            object.__setattr__(self, 'pad', PadParams.from_config())
        if self.ledge_height_m < 0:
            raise ValueError('ledge_height_m must not be negative')
        for start, length, height in self.bumps:
            if length <= 0 or height < 0:
                raise ValueError(f'bump {(start, length, height)}: length > 0, height >= 0')

    @property
    def is_pad(self) -> bool:
        """True when the floor is a foam landing pad."""
        return self.kind == 'pad'

    @property
    def pad_params(self) -> PadParams:
        """The pad's numbers (a pad terrain always has them: set in __post_init__)."""
        assert self.pad is not None, f"terrain '{self.kind}' has no pad"
        return self.pad

    @property
    def has_ledge(self) -> bool:
        """True when a raised floor ends at ledge_edge_x_m."""
        return self.ledge_height_m > 0.0

    @functools.cached_property
    def _bump_columns(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        b = np.asarray(self.bumps, dtype=float).reshape(-1, 3)
        return b[:, 0], b[:, 1], b[:, 2]

    def bump_height_m(self, x_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bump height above the floor and its slope dh/dx at x (any shape)."""
        if not self.bumps:
            return np.zeros_like(x_m), np.zeros_like(x_m)
        start, length, height = self._bump_columns
        phase = (np.asarray(x_m)[..., None] - start) / length          # (..., B)
        inside = (phase >= 0.0) & (phase <= 1.0)
        arg = 2.0 * np.pi * phase
        h = np.where(inside, 0.5 * height * (1.0 - np.cos(arg)), 0.0).sum(axis=-1)
        slope = np.where(inside, height * np.pi / length * np.sin(arg), 0.0).sum(axis=-1)
        return h, slope

    def height_m(self, x_m: np.ndarray) -> np.ndarray:
        """Ground height at x (the ledge top for x < edge, else floor plus bumps)."""
        h, _ = self.bump_height_m(x_m)
        if self.has_ledge:
            h = np.where(x_m < self.ledge_edge_x_m, self.ledge_height_m, h)
        return h
