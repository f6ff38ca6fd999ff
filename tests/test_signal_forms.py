"""The sine's and the smooth step's values computed once per term (issue 23): the same bits as the forms written
out term by term (sin twice, each power where it appears), for arrays and scalars; the terms by the C library
value by value (math.sin, math.pow: hydrosim.core.libm, the same bits on every CPU)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hydrosim.core.signals import Sine, SmoothStep

T = np.linspace(-0.5, 6.0, 6501)


def _each(fn, x, *args):
    """``fn`` (a function of :mod:`math`) value by value over x (an array, or a 0-d one)."""
    x = np.asarray(x, dtype=float)
    return np.array([fn(v, *args) for v in x.ravel().tolist()]).reshape(x.shape)


def sine_written_out(s: Sine, t):
    arg = s.omega * np.asarray(t, dtype=float) + s.phase + (math.pi / 2 if s.cosine else 0.0)
    a, w = s.amplitude, s.omega
    return (s.offset + a * _each(math.sin, arg), a * w * _each(math.cos, arg),
            -a * w * w * _each(math.sin, arg))


def smooth_step_written_out(s: SmoothStep, t):
    d = s.duration
    r = np.clip((np.asarray(t, dtype=float) - s.time) / d, 0.0, 1.0)
    a = s.amplitude

    def p(n):
        return _each(math.pow, r, float(n))

    return (s.offset + a * (10 * p(3) - 15 * p(4) + 6 * p(5)), a * (30 * r**2 - 60 * p(3) + 30 * p(4)) / d,
            a * (60 * r - 180 * r**2 + 120 * p(3)) / (d * d))


@pytest.mark.parametrize("sig, ref", [
    (Sine(0.3, 2.0, 0.1, 0.05), sine_written_out),
    (Sine(1.7, 31.0, -0.4, 0.0, cosine=True), sine_written_out),
    (SmoothStep(0.3, 2.0, 0.5, 0.1), smooth_step_written_out),
    (SmoothStep(-1.1, 0.37, 1.25, 2.0), smooth_step_written_out),
])
def test_values_are_bit_equal_to_the_written_out_forms(sig, ref):
    for got, want in zip(sig.value(T), ref(sig, T), strict=True):
        assert np.asarray(got).shape == T.shape
        assert np.array_equal(got, want)
    for t in (0.0, 0.5, 0.73, 1.9999, 2.5, 5.0):
        for got, want in zip(sig.value(t), ref(sig, t), strict=True):
            assert float(got) == float(want)


def test_the_smooth_step_is_still_the_quintic():
    """An independent check of the values (not only of the bits): x, x', x'' of the quintic at its midpoint."""
    s = SmoothStep(2.0, 4.0, 1.0, 0.5)
    x, xd, xdd = (float(v) for v in s.value(3.0))
    assert x == pytest.approx(0.5 + 2.0 * 0.5) and xd == pytest.approx(2.0 * 30 / 16 / 4.0)
    assert xdd == pytest.approx(0.0)
