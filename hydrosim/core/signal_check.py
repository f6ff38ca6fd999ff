"""A signal (a reference, a disturbance) checked over a run at load: finite, value and derivatives, and within its
bound (:func:`check_signal`, which :func:`hydrosim.core.scenario.from_dict` runs on every joint's signals);
:func:`signal_within` proves it without the grid for a constant, a sine or a smooth step (docs/envs.md, "Speed")."""

from __future__ import annotations

import math

import numpy as np

from hydrosim.core import libm
from hydrosim.core.signals import Constant, Signal, Sine, SmoothStep, kept_per_signal
from hydrosim.errors import InputError


def check_signal(sig: Signal, path: str, source: str, duration: float, dt: float, bound: float, unit: str) -> None:
    """A signal must stay finite (value and derivatives) and within ``bound`` over the run: checked on the
    physics-step grid, where the run evaluates it (on 2e6 evenly spaced steps of it, ends included, for
    longer runs). A signal equal to one checked before on the same grid is not evaluated again (signals are
    frozen values: an environment's episodes replace a few of a scenario's values and keep the others), nor one
    that :func:`signal_within` shows cannot fault on any grid (a constant, a sine: an episode's drawn reference)."""
    if signal_within(sig, duration, bound):
        return
    fault = signal_fault(sig, duration, dt, bound)
    if fault is None:
        return
    what, v, t = fault
    if what == "bound":
        raise InputError(source, path, f"expected values within +-{bound:g} {unit}, got {v:g} at t = {t:g} s")
    raise InputError(source, path, f"expected a finite signal, but its {what} is {v} at t = {t:g} s")


def signal_within(sig: Signal, duration: float, bound: float) -> bool:
    """True when the signal provably stays finite (value and derivatives) and within ``bound`` at every time in
    [0, duration] as :meth:`Signal.value` computes it, so that the grid check finds no fault (False: not shown,
    the grid decides). A constant: its value. A sine ``offset + a sin(w t + phase)``, its derivatives
    ``a w cos``, ``-a w w sin``: with every parameter finite and ``|w| (2 duration + 1) + |phase| + 2`` finite
    (the grid's last time is about the duration), |sin|, |cos| <= 1 and rounding being monotone give
    ``|x| <= fl(|offset| + |a|)`` and finite ``a w``, ``a w w``. A smooth step (an episode's drawn step): with
    ``time``, ``duration`` d > 0, ``offset`` and a finite, r = clip((t - time) / d, 0, 1) is in [0, 1], so the
    blend 10 r^3 - 15 r^4 + 6 r^5 is in [0, 1] (within 50 ulp as evaluated), |30 r^2 - 60 r^3 + 30 r^4| <= 30 and
    |60 r - 180 r^2 + 120 r^3| <= 360: ``|x| <= (|offset| + |a|) (1 + 1e-9)``, and ``x'``, ``x''`` are finite when
    ``30 |a| / d`` and ``360 |a| / (d d)`` are."""
    if type(sig) is Constant:
        v = sig.value_
        return math.isfinite(v) and abs(v) <= bound
    if type(sig) is Sine:
        a, w, o = abs(sig.amplitude), abs(sig.omega), abs(sig.offset)
        return (all(math.isfinite(x) for x in (a, w, o, w * (2.0 * duration + 1.0) + abs(sig.phase) + 2.0, a * w * w))
                and o + a <= bound)
    if type(sig) is SmoothStep:
        a, d, o = abs(sig.amplitude), sig.duration, abs(sig.offset)
        return (all(math.isfinite(x) for x in (a, d, o, sig.time)) and d * d > 0.0  # d * d not underflowing to 0
                and all(math.isfinite(x) for x in (30.0 * a / d, 360.0 * a / (d * d)))
                and (o + a) * (1.0 + 1e-9) <= bound)
    return False


@kept_per_signal(maxsize=256)
def signal_fault(sig: Signal, duration: float, dt: float, bound: float) -> tuple[str, float, float] | None:
    """The first fault of :func:`check_signal`'s check, (what, value, t), or None."""
    n = int(round(duration / dt)) + 1
    t = (np.arange(n) if n <= 2_000_000 else np.unique(np.linspace(0, n - 1, 2_000_000).round())) * dt
    with np.errstate(all="ignore"), libm.checking():  # numpy's own functions: a check needs no compiler
        x, xd, xdd = (np.asarray(v, dtype=float) for v in sig.value(t))
    for what, v in (("value", x), ("first derivative", xd), ("second derivative", xdd)):
        if not np.all(np.isfinite(v)):
            k = int(np.argmax(~np.isfinite(v)))
            return what, v[k], float(t[k])
    if np.max(np.abs(x)) > bound:
        k = int(np.argmax(np.abs(x)))
        return "bound", x[k], float(t[k])
    return None
