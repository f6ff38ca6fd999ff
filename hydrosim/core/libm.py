"""The C library's sin, cos, exp and powers over arrays: the same bits on every CPU.

numpy evaluates ``np.sin``, ``np.cos``, ``np.exp`` and ``np.power`` of float64 arrays with code it picks for the
CPU it runs on: its own AVX-512 routines where the CPU has AVX-512, the C library's functions elsewhere. The
two differ in the last bits, and a run feeds them back into itself: the same scenario gave other trace bits
on a machine with AVX-512 than on one without (docs/design.md, "The same bits on every machine"). What a run
is computed from (the signals' reference rows, the Monte Carlo draws of a log-uniform) is evaluated here
instead, element by element by the C library's ``sin``, ``cos``, ``exp`` and ``pow`` (the functions Python's
:mod:`math` calls, and numpy's own on a CPU without AVX-512), in a loop compiled by numba. numba calls them one
by one: it vectorises them only with Intel's SVML, which it does not use here (``numba.config.USING_SVML``
False: the package is not installed); where it would, the plain loop runs instead. Without numba the plain
loop runs: the same calls, so the same bits, slower.

Each function takes a float or an array of floats (any shape) and returns a float or a new float64 array of
that shape; ``power(x, p)`` takes the exponent as a float (``x ** 2`` is not routed here: numpy squares by a
multiplication, the same on every CPU).

Inside :func:`checking` (a context, per thread) the functions are numpy's: for what only checks values and
feeds no run (the scenario's signal check at load: finite, within a bound; :mod:`hydrosim.core.signal_check`),
so that loading a scenario compiles nothing and imports no compiler. Its bits may differ between machines in
the last place, which can change a check's outcome only for a value within an ulp of its bound.
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import math

import numpy as np

from controllers.jit import JIT


def _sin_into(x, out):
    for i in range(x.size):
        out[i] = math.sin(x[i])


def _cos_into(x, out):
    for i in range(x.size):
        out[i] = math.cos(x[i])


def _exp_into(x, out):
    for i in range(x.size):
        out[i] = math.exp(x[i])


def _pow_into(x, p, out):
    for i in range(x.size):
        out[i] = math.pow(x[i], p)


_CHECKING = contextvars.ContextVar("hydrosim_libm_checking", default=False)
_NUMPY = {"sin": np.sin, "cos": np.cos, "exp": np.exp, "pow": np.power}


@contextlib.contextmanager
def checking():
    """Inside, the functions are numpy's (see the module docstring): for a check of values, never for a run."""
    token = _CHECKING.set(True)
    try:
        yield
    finally:
        _CHECKING.reset(token)


_PLAIN = {"sin": _sin_into, "cos": _cos_into, "exp": _exp_into, "pow": _pow_into}


@functools.cache
def _loops() -> dict:
    """The loops, compiled on first use (importing this module does not import the compiler), or the plain ones
    (no numba, or a numba that would vectorise them with SVML)."""
    if not JIT:
        return _PLAIN
    import numba

    from controllers.jit import njit

    if numba.config.USING_SVML:  # pragma: no cover - SVML is not installed here
        return _PLAIN
    return {name: njit(fn, module=__name__) for name, fn in _PLAIN.items()}


def _apply(name: str, x, *args):
    if _CHECKING.get():
        return _NUMPY[name](x, *args)
    if np.ndim(x) == 0:
        return float(getattr(math, name)(float(x), *args))
    a = np.ascontiguousarray(x, dtype=np.float64)
    out = np.empty(a.shape)
    _loops()[name](a.reshape(-1), *args, out.reshape(-1))
    return out


def sin(x):
    """sin(x), x in rad, element by element by the C library."""
    return _apply("sin", x)


def cos(x):
    """cos(x), x in rad, element by element by the C library."""
    return _apply("cos", x)


def exp(x):
    """exp(x), element by element by the C library."""
    return _apply("exp", x)


def power(x, p: float):
    """x ** p (``pow``), element by element by the C library; ``p`` a float."""
    return _apply("pow", x, float(p))
