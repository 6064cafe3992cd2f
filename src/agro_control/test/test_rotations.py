"""agro_common.rotations, the one quaternion module.

The scalar (x, y, z, w) tuple functions agree with the array ones, and the only order
conversion is explicit in its name.
"""
from __future__ import annotations

import math
import random

import numpy as np
import pytest

from agro_common import rotations as rot


def _random_rpy(rng):
    return (rng.uniform(-3.1, 3.1), rng.uniform(-1.5, 1.5), rng.uniform(-3.1, 3.1))


def test_scalar_functions_match_the_array_functions():
    rng = random.Random(11)
    for _ in range(200):
        a_rpy, b_rpy = _random_rpy(rng), _random_rpy(rng)
        a, b = rot.quat_xyzw_from_rpy(*a_rpy), rot.quat_xyzw_from_rpy(*b_rpy)
        assert a == pytest.approx(tuple(rot.quat_from_euler(*a_rpy)), abs=1e-12)
        assert rot.quat_xyzw_multiply(a, b) == pytest.approx(
            tuple(rot.quat_multiply(np.array(a), np.array(b))), abs=1e-12)
        assert rot.quat_xyzw_conjugate(a) == pytest.approx(tuple(rot.quat_conjugate(a)))
        v = (rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-2, 2))
        assert rot.quat_xyzw_rotate(a, v) == pytest.approx(tuple(rot.rotate(a, v)), abs=1e-12)
        assert rot.rpy_from_quat_xyzw(a) == pytest.approx(a_rpy, abs=1e-9)
        assert rot.rpy_from_quat_xyzw(a) == pytest.approx(tuple(rot.euler_from_quat(a)),
                                                          abs=1e-12)


def test_order_conversions_and_normalize():
    q_wxyz = (0.5, 0.1, -0.2, 0.3)
    q = rot.quat_xyzw_from_wxyz(q_wxyz)
    assert q == (0.1, -0.2, 0.3, 0.5)
    assert rot.quat_wxyz_from_xyzw(q) == q_wxyz
    n = rot.quat_xyzw_normalize((0.0, 0.0, 0.0, -2.0))
    assert n == (0.0, 0.0, 0.0, 1.0)                 # unit, w >= 0: the same rotation
    assert math.isclose(sum(c * c for c in rot.quat_xyzw_normalize(q)), 1.0)
    for bad in ((0.0, 0.0, 0.0, 0.0), (math.nan, 0.0, 0.0, 1.0), (math.inf, 0.0, 0.0, 1.0)):
        with pytest.raises(ValueError):
            rot.quat_xyzw_normalize(bad)
