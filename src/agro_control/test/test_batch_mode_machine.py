"""The batched mode machine makes the one-robot machine's transitions.

The envelope's closed loop relies on it being the same detector, delays and all.
"""
import dataclasses

import numpy as np
import pytest

from agro_control.batch_mode_machine import BatchModeMachine
from agro_control.mode_machine import ModeConfig, ModeMachine
from agro_common.robot_model import STANDARD_GRAVITY_M_S2 as G


def _streams(rng, n, samples, dt):
    """Make specific force and rate streams that wander through rest, free fall, impacts.

    Also soft contact and settling, with noise around every threshold.
    """
    levels = np.array([G, 0.3, 40.0, 14.0, G, 2.0, 1.0])   # |f| of each kind of segment
    f = np.zeros((samples, n, 3))
    w = np.zeros((samples, n, 3))
    for i in range(n):
        k = 0
        while k < samples:
            length = min(int(rng.integers(1, int(1.0 / dt))), samples - k)
            kind = int(rng.integers(len(levels)))
            mag = levels[kind] * (1.0 + rng.normal(0.0, rng.choice([0.005, 0.4]), size=length))
            direction = rng.normal(size=(length, 3))
            direction /= np.linalg.norm(direction, axis=1, keepdims=True)
            f[k:k + length, i] = mag[:, None] * direction[:len(mag)]
            w[k:k + length, i] = rng.normal(0.0, rng.choice([0.02, 0.5, 3.0]),
                                            size=(len(mag), 3))
            k += length
    return f, w


@pytest.mark.parametrize('still_time_s', [0.0, 0.1])
def test_batch_machine_matches_one_machine_per_robot(mode_defaults, still_time_s):
    # 0.1 s: falls from a still hold take the short debounce (issue 13.5)
    cfg = dataclasses.replace(ModeConfig.from_mapping(mode_defaults),
                              freefall_still_time_s=still_time_s)
    rng = np.random.default_rng(12)
    n, samples, dt = 40, 2000, 0.005
    f, w = _streams(rng, n, samples, dt)
    batch = BatchModeMachine(cfg, n, armed=True)
    batch.armed[:5] = False                       # unarmed robots detect nothing
    ones = [ModeMachine(cfg, armed=bool(batch.armed[i])) for i in range(n)]
    seen = set()
    still_falls = 0
    for k in range(samples):
        t = k * dt + rng.uniform(0.0, 1e-4)       # sample times with jitter
        active = rng.uniform(size=n) > 0.05      # some robots skip some samples
        changed, previous = batch.update(t, f[k], w[k], active)
        for i in range(n):
            tr = ones[i].update(t, f[k, i], w[k, i]) if active[i] else None
            assert changed[i] == (tr is not None), (k, i)
            if tr is not None:
                assert previous[i] == int(tr.previous)
                seen.add((int(tr.previous), int(tr.state)))
                still_falls += 'still hold' in tr.reason
            assert batch.state[i] == int(ones[i].state), (k, i)
    assert seen == {(0, 1), (1, 2), (2, 0)}, 'the streams exercise every transition'
    assert (still_falls > 0) == (still_time_s > 0), still_falls
