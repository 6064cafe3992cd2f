"""The ground under the simulated robot (no ROS imports).

A flat floor at z = 0, optionally a raised floor (a ledge) of ``ledge_height_m`` for
x < ``ledge_edge_x_m``, and optional smooth bumps on the floor: half-period cosine humps
across the whole width, each ``(start_x_m, length_m, height_m)``.
"""
from __future__ import annotations

import dataclasses
import functools
from typing import Sequence

import numpy as np


@dataclasses.dataclass(frozen=True)
class Terrain:
    """Floor, optional ledge and bumps. Heights in metres, world frame (z up)."""

    ledge_height_m: float = 0.0
    ledge_edge_x_m: float = 0.0
    bumps: tuple[tuple[float, float, float], ...] = ()

    def __post_init__(self) -> None:
        if self.ledge_height_m < 0:
            raise ValueError('ledge_height_m must not be negative')
        for start, length, height in self.bumps:
            if length <= 0 or height < 0:
                raise ValueError(f'bump {(start, length, height)}: length > 0, height >= 0')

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


def terrain_from_values(ledge_height_m: float, ledge_edge_x_m: float,
                        bumps_flat: Sequence[float]) -> Terrain:
    """Terrain from ROS-parameter-shaped values: bumps as a flat list of triples."""
    if len(bumps_flat) % 3:
        raise ValueError('bumps must be a flat list of (start_x_m, length_m, height_m) triples')
    triples = tuple(tuple(float(v) for v in bumps_flat[i:i + 3])
                    for i in range(0, len(bumps_flat), 3))
    return Terrain(ledge_height_m=float(ledge_height_m), ledge_edge_x_m=float(ledge_edge_x_m),
                   bumps=triples)  # type: ignore[arg-type]
