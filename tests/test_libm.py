"""hydrosim.core.libm: the C library's functions over arrays, element by element (the same bits as Python's
math module gives value by value, whatever SIMD numpy would pick on this CPU); and the ROS2 integrators' small
solve (hydrosim.core.hydraulics.lumped.solve) against LAPACK's."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hydrosim.core import libm
from hydrosim.core.hydraulics.lumped import solve

_RNG = np.random.default_rng(11)
_X = np.concatenate([_RNG.uniform(-40.0, 40.0, 997), [0.0, -0.0, 1e-300, math.pi, 710.0, -745.0, math.inf,
                                                       -math.inf, math.nan]])


@pytest.mark.parametrize("name, fn, ref", [("sin", libm.sin, math.sin), ("cos", libm.cos, math.cos),
                                           ("exp", libm.exp, None)])
def test_each_function_is_the_c_librarys_value_by_value(name, fn, ref):
    if ref is None:  # math.exp raises OverflowError where the C function gives inf
        def ref(v):
            try:
                return math.exp(v)
            except OverflowError:
                return math.inf
    expect = np.array([ref(v) if not (name != "exp" and math.isinf(v)) else math.nan for v in _X.tolist()])
    with np.errstate(invalid="ignore"):
        got = fn(_X)
    assert got.dtype == np.float64 and got.shape == _X.shape
    np.testing.assert_array_equal(got, expect)  # nan where nan, else the same bits


def test_power_is_pow_value_by_value_and_shapes_and_scalars_pass_through():
    r = np.clip(_RNG.uniform(-0.2, 1.2, (7, 11)), 0.0, 1.0)[:, ::2]  # 2-D and not contiguous
    for p in (3.0, 4.0, 5.0, 0.25):
        got = libm.power(r, p)
        assert got.shape == r.shape and got.flags.c_contiguous
        np.testing.assert_array_equal(got, np.array([[math.pow(v, p) for v in row] for row in r.tolist()]))
    assert libm.power(0.5, 3) == math.pow(0.5, 3.0) and type(libm.sin(np.float64(0.3))) is float
    assert libm.sin(0.3) == math.sin(0.3) and libm.cos(np.array(0.3)) == math.cos(0.3)
    assert libm.exp(np.zeros(0)).shape == (0,)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 6])
def test_the_small_solve_agrees_with_lapack_and_refuses_a_singular_matrix(n):
    for _ in range(20):
        m = _RNG.normal(size=(n, n)) + np.eye(n) * _RNG.uniform(0.0, 3.0)
        b = _RNG.normal(size=n)
        x = solve(m, b)
        np.testing.assert_allclose(m @ x, b, rtol=0, atol=1e-10 * (1.0 + np.abs(b).max()) * np.linalg.cond(m))
        np.testing.assert_allclose(x, np.linalg.solve(m, b), rtol=1e-9 * np.linalg.cond(m), atol=1e-13)
    singular = np.ones((n, n)) if n > 1 else np.zeros((1, 1))
    with pytest.raises(np.linalg.LinAlgError):
        solve(singular, np.ones(n))


def test_the_small_solve_pivots_where_the_diagonal_is_zero():
    m = np.array([[0.0, 2.0, 1.0], [1.0, 0.0, 0.0], [3.0, 1.0, 0.0]])
    b = np.array([5.0, 1.0, 5.0])
    np.testing.assert_allclose(solve(m, b), [1.0, 2.0, 1.0], rtol=0, atol=1e-15)


def test_inside_checking_the_functions_are_numpys_and_only_in_that_thread():
    import threading

    x = _RNG.uniform(0.0, 1.0, 64)
    seen = {}
    with libm.checking():
        np.testing.assert_array_equal(libm.power(x, 3.0), np.power(x, 3.0))
        np.testing.assert_array_equal(libm.exp(x), np.exp(x))
        worker = threading.Thread(target=lambda: seen.update(p=libm.power(x, 3.0)))
        worker.start()
        worker.join()
    np.testing.assert_array_equal(seen["p"], [math.pow(v, 3.0) for v in x.tolist()])  # another thread: the C library
    np.testing.assert_array_equal(libm.power(x, 3.0), [math.pow(v, 3.0) for v in x.tolist()])  # and after the block
