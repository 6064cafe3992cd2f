"""The mode state machine's sample update for many robots at once (no ROS imports).

The transitions :class:`agro_control.mode_machine.ModeMachine.update` makes, over a leading
axis of N robots, as arrays. The envelope tools step thousands of throws through it; a test
holds it to one ModeMachine per robot on random streams (same states on every sample).

Only the sample-driven transitions are here (GROUND -> FREEFALL -> LANDING -> GROUND, each
with its debounce); arming is an array the caller may set, FAULT a state ``update`` leaves
alone (as the one-robot machine does).
"""
from __future__ import annotations

import dataclasses
from typing import Any, Optional, Sequence, Union

import numpy as np

from agro_control.mode_machine import _TIME_EPS_S, ModeConfig, ModeState
from agro_common.robot_model import STANDARD_GRAVITY_M_S2

GROUND, FREEFALL, LANDING, FAULT = (int(s) for s in (ModeState.GROUND, ModeState.FREEFALL,
                                                     ModeState.LANDING, ModeState.FAULT))


class _PerRobot:
    """ModeConfig's fields as (N,) arrays (attribute access, as the ModeConfig)."""

    def __init__(self, fields: dict[str, np.ndarray]) -> None:
        self.__dict__.update(fields)

    def __getattr__(self, name: str) -> Any:   # the fields set above (for the type check)
        raise AttributeError(name)


class BatchModeMachine:
    """N mode machines stepped together.

    :param config: one configuration for all, or one per robot (the Monte Carlo's drawn
        detection delays): each robot then makes the transitions its own ModeMachine would.
    :attr state: (N,) int, the :class:`ModeState` values.
    :attr armed: (N,) bool.
    """

    def __init__(self, config: Union[ModeConfig, Sequence[ModeConfig]], n: int,
                 armed: bool = False) -> None:
        self.config: Union[ModeConfig, _PerRobot]
        if isinstance(config, ModeConfig):
            self.config = config
        else:
            configs = list(config)
            if len(configs) != n:
                raise ValueError(f'{len(configs)} mode configurations for {n} robots')
            # each field an (N,) array: the same arithmetic, element by element
            self.config = _PerRobot({f.name: np.array([getattr(c, f.name) for c in configs],
                                                      dtype=float)
                                     for f in dataclasses.fields(ModeConfig)})
        self.state = np.full(n, GROUND, dtype=np.int64)
        self.armed = np.full(n, bool(armed))
        # start of the current run of each debounce condition [s] (NaN: not holding)
        self._below = np.full(n, np.nan)
        self._contact = np.full(n, np.nan)
        self._settled = np.full(n, np.nan)
        self._still = np.full(n, np.nan)
        self._still_before = np.zeros(n, dtype=bool)   # still long enough up to the last sample
        self._from_still = np.zeros(n, dtype=bool)     # the run below the threshold began still

    @staticmethod
    def _hold(since: np.ndarray, holds: np.ndarray, time_s: float, rows: np.ndarray,
              needed_s) -> np.ndarray:
        """Update the runs of ``rows`` (mask) with ``holds``; True where held long enough."""
        since[rows & ~holds] = np.nan
        start = rows & holds & np.isnan(since)
        since[start] = time_s
        held = time_s - since
        with np.errstate(invalid='ignore'):
            return rows & holds & (held >= 0.0) & (held >= needed_s - _TIME_EPS_S)

    def update(self, time_s: float, specific_force_m_s2: np.ndarray,
               angular_velocity_rad_s: np.ndarray, active: Optional[np.ndarray] = None,
               ) -> tuple[np.ndarray, np.ndarray]:
        """One IMU sample per robot.

        Time [s] (shared), specific force (N, 3) [m/s^2] and body rate (N, 3) [rad/s];
        robots outside ``active`` (N,) bool are not updated. Returns (changed (N,)
        bool, previous state (N,)): the robots that made a transition on this sample
        and the state they left.
        """
        c = self.config
        fv = np.asarray(specific_force_m_s2, dtype=float)
        wv = np.asarray(angular_velocity_rad_s, dtype=float)
        # the same arithmetic, in the same order, as the one-robot machine
        f = np.sqrt(fv[:, 0] * fv[:, 0] + fv[:, 1] * fv[:, 1] + fv[:, 2] * fv[:, 2])
        rate = np.sqrt(wv[:, 0] * wv[:, 0] + wv[:, 1] * wv[:, 1] + wv[:, 2] * wv[:, 2])
        act = np.ones(len(f), dtype=bool) if active is None else np.asarray(active, bool)
        previous = self.state.copy()
        ground = act & (previous == GROUND)
        freefall = act & (previous == FREEFALL)
        landing = act & (previous == LANDING)
        starts = ground & np.isnan(self._below)
        below = f < c.freefall_threshold_m_s2
        run_starts = starts & below
        self._from_still[run_starts] = self._still_before[run_starts]
        needed = np.where(self._from_still, c.freefall_still_debounce_s, c.freefall_debounce_s)
        to_ff = self._hold(self._below, below, time_s, ground, needed) & self.armed
        still = (rate < c.freefall_still_rate_rad_s) & \
            (np.abs(f - STANDARD_GRAVITY_M_S2) < c.freefall_still_accel_tolerance_m_s2)
        still_long = self._hold(self._still, still, time_s, ground, c.freefall_still_time_s)
        keeps = np.broadcast_to(np.asarray(c.freefall_still_time_s) > 0.0, ground.shape)
        self._still_before[ground] = (still_long & keeps)[ground]
        impact = freefall & (f > c.impact_threshold_m_s2)
        contact = self._hold(self._contact, f > c.contact_threshold_m_s2, time_s,
                             freefall & ~impact, c.contact_debounce_s)
        calm = (rate < c.settle_rate_rad_s) & \
            (np.abs(f - STANDARD_GRAVITY_M_S2) < c.settle_accel_tolerance_m_s2)
        settled = self._hold(self._settled, calm, time_s, landing, c.settle_time_s)
        self.state[to_ff] = FREEFALL
        self.state[impact | contact] = LANDING
        self.state[settled] = GROUND
        changed = to_ff | impact | contact | settled
        for since in (self._below, self._contact, self._settled, self._still):
            since[changed] = np.nan
        self._still_before[changed] = False
        self._from_still[changed] = False
        return changed, previous
