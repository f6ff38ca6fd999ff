"""Time-domain measures of a run's signals: a time window, the total variation per second, the switching rate
and the time a signal settles into a band.
"""

from __future__ import annotations

import math

import numpy as np


def window(t: np.ndarray, t0: float, t1: float | None = None) -> np.ndarray:
    return (t >= t0 - 1e-12) & (t <= (np.inf if t1 is None else t1 + 1e-12))


def total_variation_per_s(t: np.ndarray, u: np.ndarray) -> float:
    """Sum of |u[k+1] - u[k]| over the samples, per second of the span (N m/s)."""
    return float(np.sum(np.abs(np.diff(u))) / (t[-1] - t[0]))


def switch_rate(t: np.ndarray, x: np.ndarray) -> float:
    """Sign changes of x per second (zeros skipped)."""
    s = np.sign(x[x != 0])
    return float(np.count_nonzero(s[1:] != s[:-1]) / (t[-1] - t[0]))


def settle_time(t: np.ndarray, x: np.ndarray, band: float) -> float:
    """The first time after which |x| <= band to the end (nan if it never gets there)."""
    outside = np.nonzero(np.abs(x) > band)[0]
    if len(outside) == 0:
        return float(t[0])
    if outside[-1] == len(x) - 1:
        return math.nan
    return float(t[outside[-1] + 1])
