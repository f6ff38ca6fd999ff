"""A signal (a reference, a disturbance) checked over a run at load: finite, value and derivatives, and within its
bound (:func:`check_signal`, which :func:`hydrosim.core.scenario.from_dict` runs on every joint's signals);
:func:`signal_within` proves it without the grid for a constant or a sine (docs/envs.md, "Speed")."""

from __future__ import annotations

import math

import numpy as np

from hydrosim.core.signals import Constant, Signal, Sine, kept_per_signal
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
    ``|x| <= fl(|offset| + |a|)`` and finite ``a w``, ``a w w``."""
    if type(sig) is Constant:
        v = sig.value_
        return math.isfinite(v) and abs(v) <= bound
    if type(sig) is Sine:
        a, w, o = abs(sig.amplitude), abs(sig.omega), abs(sig.offset)
        return (all(math.isfinite(x) for x in (a, w, o, w * (2.0 * duration + 1.0) + abs(sig.phase) + 2.0, a * w * w))
                and o + a <= bound)
    return False


@kept_per_signal(maxsize=256)
def signal_fault(sig: Signal, duration: float, dt: float, bound: float) -> tuple[str, float, float] | None:
    """The first fault of :func:`check_signal`'s check, (what, value, t), or None."""
    n = int(round(duration / dt)) + 1
    t = (np.arange(n) if n <= 2_000_000 else np.unique(np.linspace(0, n - 1, 2_000_000).round())) * dt
    with np.errstate(all="ignore"):
        x, xd, xdd = (np.asarray(v, dtype=float) for v in sig.value(t))
    for what, v in (("value", x), ("first derivative", xd), ("second derivative", xdd)):
        if not np.all(np.isfinite(v)):
            k = int(np.argmax(~np.isfinite(v)))
            return what, v[k], float(t[k])
    if np.max(np.abs(x)) > bound:
        k = int(np.argmax(np.abs(x)))
        return "bound", x[k], float(t[k])
    return None
