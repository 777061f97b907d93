"""``numerics``: the elementwise angle wrap (floats and arrays alike) and the compiled kernels' ``jit``."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from arcos.units import wrap_angle
from numerics.angles import wrap_angles
from numerics.jit import jit


def test_wrap_angles_range_and_ends() -> None:
    a = np.array([math.pi, -math.pi, 3 * math.pi, -3 * math.pi, 0.0, -0.0, 2.5, -2.5, 7.0, -7.0])
    w = wrap_angles(a)
    assert np.all(w > -math.pi) and np.all(w <= math.pi)
    assert w[0] == w[1] == w[2] == w[3] == math.pi  # (-π, π]: -π and the odd multiples go to π
    assert w[4] == 0.0 and w[5] == 0.0
    np.testing.assert_allclose(w[6:], [2.5, -2.5, 7.0 - 2 * math.pi, -7.0 + 2 * math.pi], atol=1e-15)


def test_wrap_angles_float_and_array_give_the_same_bits() -> None:
    a = np.random.default_rng(3).uniform(-20.0, 20.0, 20000)
    arr = wrap_angles(a)
    assert all(wrap_angles(float(x)) == y for x, y in zip(a, arr, strict=True))
    assert isinstance(wrap_angles(1.0), float)


def test_wrap_angles_rounds_where_the_protocols_wrap_is_exact() -> None:
    # the two wraps differ in the last bit for in-range angles: arcos.units.wrap_angle is exact
    a = 1e-20
    assert wrap_angle(a) == a and wrap_angles(a) == 0.0
    xs = np.random.default_rng(4).uniform(-math.pi, math.pi, 2000)
    assert all(abs(wrap_angle(float(x)) - wrap_angles(float(x))) <= 4.5e-16 for x in xs)
    assert any(wrap_angle(float(x)) != wrap_angles(float(x)) for x in xs)


def test_jit_compiles_and_caches() -> None:
    def twice(x: float) -> float:
        return 2.0 * x

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # tests/ is writable: the disk cache works, no warning
        f = jit(twice)
    assert f(1.5) == 3.0
    assert f.py_func is twice  # a numba dispatcher over the function


@pytest.mark.parametrize("bad", [np.inf, -np.inf])
def test_wrap_angles_of_infinity_is_nan(bad: float) -> None:
    assert math.isnan(wrap_angles(bad))
