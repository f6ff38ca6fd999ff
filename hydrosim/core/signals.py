"""Time signals for references and disturbances, with analytic first and second derivatives.

Every signal is an immutable object with ``value(t) -> (x, x', x'')`` that accepts a float or a numpy
array of times (s). The unit of x is the unit of what it drives: rad for a reference (then x' in rad/s,
x'' in rad/s^2), N m for a disturbance torque. Angular frequencies are ``omega`` in rad/s.

Kinds (scenario ``kind`` and their keys):

- ``constant``: ``value``. x = value.
- ``step``: ``amplitude``, ``time`` (s, default 0), ``offset`` (default 0).
  x = offset + amplitude * [t >= time]; x' = x'' = 0 (the impulse at the jump is not represented).
- ``sine``: ``amplitude``, ``omega`` (rad/s), ``phase`` (rad, default 0), ``offset`` (default 0).
  x = offset + amplitude * sin(omega t + phase).
- ``cosine``: as ``sine`` with cos.
- ``chirp``: ``amplitude``, ``omega0``, ``omega1`` (rad/s), ``duration`` (s), ``time`` (start, s, default 0),
  ``offset``. Linear sweep: phase(tau) = omega0 tau + (omega1 - omega0) tau^2 / (2 duration) for
  0 <= tau = t - time <= duration, then constant frequency omega1; x = offset before the start.
- ``ramp``: ``slope`` (unit/s), ``time`` (start, s, default 0), ``duration`` (s, default: forever),
  ``offset``. x = offset + slope * clip(t - time, 0, duration).
- ``smooth_step``: ``amplitude``, ``time`` (start, s, default 0), ``duration`` (s, > 0), ``offset``.
  Quintic blend x = offset + amplitude * (10 r^3 - 15 r^4 + 6 r^5), r = clip((t - time)/duration, 0, 1):
  continuous velocity and acceleration.
- ``sum``: ``terms``, an array of signal tables; x is the sum of the terms.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from hydrosim.core import libm
from hydrosim.core.validate import check_keys, join, number, string
from hydrosim.errors import InputError


class Signal:
    """Base of the signal kinds: ``value(t)`` returns (x, x', x'') at time(s) t in s."""

    kind = ""

    def value(self, t):  # pragma: no cover - interface
        raise NotImplementedError

    def step_info(self) -> tuple[float, float, float] | None:
        """(t_start, x_from, x_to) if this signal is a step-like change (step, smooth_step), else None."""
        return None


def kept_per_signal(maxsize: int) -> Callable:
    """Decorator: ``fn(signal, *args)`` kept for equal calls (an LRU cache of ``maxsize``): the signal kinds are
    frozen dataclasses, so equal signals give equal values; a signal that cannot be hashed (a user's kind
    without ``frozen``) is evaluated each time. For what is computed from a signal over a whole run (its rows,
    the scenario's check of it): an environment's episodes and a sweep's cases repeat most signals."""
    def decorate(fn: Callable) -> Callable:
        cached = functools.lru_cache(maxsize=maxsize)(fn)

        @functools.wraps(fn)
        def call(signal, *args):
            try:
                hash(signal)
            except TypeError:
                return fn(signal, *args)
            return cached(signal, *args)

        return call

    return decorate


def _broadcast(t, *arrays):
    """The signal's (x, xd, xdd) at ``t``: floats for a scalar ``t``, else new float arrays of t's shape (an
    input of that shape copied, a scalar repeated; the same values as broadcasting each)."""
    if np.ndim(t) == 0:
        return tuple(float(np.broadcast_to(np.asarray(a, dtype=float), ())) if np.ndim(a) else float(a)
                     for a in arrays)
    shape = np.shape(t)
    return tuple(np.array(a, dtype=float, order="C") if np.shape(a) == shape else
                 np.broadcast_to(np.asarray(a, dtype=float), shape).copy() for a in arrays)


@dataclass(frozen=True)
class Constant(Signal):
    value_: float
    kind = "constant"

    def value(self, t):
        return _broadcast(t, self.value_, 0.0, 0.0)


@dataclass(frozen=True)
class Step(Signal):
    amplitude: float
    time: float = 0.0
    offset: float = 0.0
    kind = "step"

    def value(self, t):
        x = self.offset + self.amplitude * (np.asarray(t) >= self.time)
        return _broadcast(t, x, 0.0, 0.0)

    def step_info(self):
        return (self.time, self.offset, self.offset + self.amplitude)


@dataclass(frozen=True)
class Sine(Signal):
    amplitude: float
    omega: float
    phase: float = 0.0
    offset: float = 0.0
    cosine: bool = False

    @property
    def kind(self):
        return "cosine" if self.cosine else "sine"

    def value(self, t):
        arg = self.omega * np.asarray(t, dtype=float) + self.phase + (math.pi / 2 if self.cosine else 0.0)
        a, w = self.amplitude, self.omega
        sin = libm.sin(arg)  # once for x and x'' (the same values, so the same bits as computing it twice)
        return _broadcast(t, self.offset + a * sin, a * w * libm.cos(arg), -a * w * w * sin)


@dataclass(frozen=True)
class Chirp(Signal):
    amplitude: float
    omega0: float
    omega1: float
    duration: float
    time: float = 0.0
    offset: float = 0.0
    kind = "chirp"

    def value(self, t):
        tau = np.asarray(t, dtype=float) - self.time
        rate = (self.omega1 - self.omega0) / self.duration
        in_sweep = tau <= self.duration
        tc = np.clip(tau, 0.0, self.duration)
        phase = self.omega0 * tc + 0.5 * rate * tc * tc + np.where(in_sweep, 0.0, self.omega1 * (tau - self.duration))
        dphase = np.where(in_sweep, self.omega0 + rate * tc, self.omega1)
        ddphase = np.where(in_sweep, rate, 0.0)
        active = tau >= 0.0
        a = self.amplitude
        sin, cos = libm.sin(phase), libm.cos(phase)  # each once (the same values as computing them twice)
        x = self.offset + np.where(active, a * sin, 0.0)
        xd = np.where(active, a * cos * dphase, 0.0)
        xdd = np.where(active, -a * sin * dphase**2 + a * cos * ddphase, 0.0)
        return _broadcast(t, x, xd, xdd)


@dataclass(frozen=True)
class Ramp(Signal):
    slope: float
    time: float = 0.0
    duration: float = math.inf
    offset: float = 0.0
    kind = "ramp"

    def value(self, t):
        tau = np.asarray(t, dtype=float) - self.time
        moving = (tau >= 0.0) & (tau < self.duration)
        x = self.offset + self.slope * np.clip(tau, 0.0, self.duration)
        return _broadcast(t, x, np.where(moving, self.slope, 0.0), 0.0)


@dataclass(frozen=True)
class SmoothStep(Signal):
    amplitude: float
    duration: float
    time: float = 0.0
    offset: float = 0.0
    kind = "smooth_step"

    def value(self, t):
        d = self.duration
        r = np.clip((np.asarray(t, dtype=float) - self.time) / d, 0.0, 1.0)
        a = self.amplitude
        # each power once (the same operations as writing them out each time); r**2 is numpy's r * r
        r2, r3, r4, r5 = r**2, libm.power(r, 3.0), libm.power(r, 4.0), libm.power(r, 5.0)
        x = self.offset + a * (10 * r3 - 15 * r4 + 6 * r5)
        xd = a * (30 * r2 - 60 * r3 + 30 * r4) / d
        xdd = a * (60 * r - 180 * r2 + 120 * r3) / (d * d)
        return _broadcast(t, x, xd, xdd)

    def step_info(self):
        return (self.time, self.offset, self.offset + self.amplitude)


@dataclass(frozen=True)
class Sum(Signal):
    terms: tuple[Signal, ...]
    kind = "sum"

    def value(self, t):
        x = xd = xdd = np.zeros(np.shape(t))
        for term in self.terms:
            a, b, c = term.value(t)
            x, xd, xdd = x + a, xd + b, xdd + c
        return _broadcast(t, x, xd, xdd)

    def step_info(self):
        infos = [term.step_info() for term in self.terms]
        steps = [i for i in infos if i is not None]
        others = [term for term, i in zip(self.terms, infos, strict=True) if i is None]
        if len(steps) == 1 and all(isinstance(o, Constant) for o in others):
            t0, x0, x1 = steps[0]
            c = sum(o.value_ for o in others)
            return (t0, x0 + c, x1 + c)
        return None


ZERO = Constant(0.0)

_KEYS = {
    "constant": ("kind", "value"),
    "step": ("kind", "amplitude", "time", "offset"),
    "sine": ("kind", "amplitude", "omega", "phase", "offset"),
    "cosine": ("kind", "amplitude", "omega", "phase", "offset"),
    "chirp": ("kind", "amplitude", "omega0", "omega1", "duration", "time", "offset"),
    "ramp": ("kind", "slope", "time", "duration", "offset"),
    "smooth_step": ("kind", "amplitude", "time", "duration", "offset"),
    "sum": ("kind", "terms"),
}

KINDS = tuple(_KEYS)


#: how deep ``sum`` signals may nest
MAX_NESTING = 8
#: how many terms (the signals that are not sums, at every nesting level) one signal may have: each is
#: evaluated on every physics step of the run
MAX_TERMS = 256


def _leaves(spec: Any, depth: int = 0) -> int:
    """The terms (non-sum signal tables) of a signal table, counted before anything is built (to the nesting
    bound: deeper ones are refused anyway)."""
    if (depth <= MAX_NESTING and isinstance(spec, Mapping) and spec.get("kind") == "sum"
            and isinstance(spec.get("terms"), list)):
        return sum(_leaves(t, depth + 1) for t in spec["terms"])
    return 1


def parse_signal(spec: Any, path: str, source: str, _depth: int = 0) -> Signal:
    """Build a signal from its scenario table at key path ``path`` of file ``source``."""
    if not isinstance(spec, Mapping):
        raise InputError(source, path, "expected a signal table with a 'kind'")
    kind = string(spec, "kind", path, source, choices=KINDS)
    check_keys(spec, _KEYS[kind], path, source)

    def num(key, default=None, **bounds):
        if default is None:
            return number(spec, key, path, source, **bounds)
        return number(spec, key, path, source, default, **bounds)

    if kind == "constant":
        return Constant(num("value"))
    if kind == "step":
        return Step(num("amplitude"), num("time", 0.0, minimum=0.0), num("offset", 0.0))
    if kind in ("sine", "cosine"):
        return Sine(num("amplitude"), num("omega", minimum=0.0), num("phase", 0.0), num("offset", 0.0),
                    cosine=(kind == "cosine"))
    if kind == "chirp":
        return Chirp(num("amplitude"), num("omega0", minimum=0.0), num("omega1", minimum=0.0),
                     num("duration", exclusive_minimum=0.0), num("time", 0.0, minimum=0.0), num("offset", 0.0))
    if kind == "ramp":
        return Ramp(num("slope"), num("time", 0.0, minimum=0.0), num("duration", math.inf, exclusive_minimum=0.0),
                    num("offset", 0.0))
    if kind == "smooth_step":
        return SmoothStep(num("amplitude"), num("duration", exclusive_minimum=0.0), num("time", 0.0, minimum=0.0),
                          num("offset", 0.0))
    terms = spec.get("terms")
    if not isinstance(terms, list) or not terms:
        raise InputError(source, join(path, "terms"), "expected a non-empty array of signal tables")
    if _depth >= MAX_NESTING:
        raise InputError(source, join(path, "terms"), f"expected sum signals nested at most {MAX_NESTING} deep")
    if _depth == 0 and (n := _leaves(spec)) > MAX_TERMS:
        raise InputError(source, join(path, "terms"), f"expected at most {MAX_TERMS} terms in one signal (each is "
                                                      f"evaluated at every physics step), got {n}")
    return Sum(tuple(parse_signal(term, f"{join(path, 'terms')}[{i}]", source, _depth + 1)
                     for i, term in enumerate(terms)))


def signal_to_dict(sig: Signal) -> dict:
    """The scenario table of a signal (inverse of :func:`parse_signal`)."""
    if isinstance(sig, Constant):
        return {"kind": "constant", "value": sig.value_}
    if isinstance(sig, Sum):
        return {"kind": "sum", "terms": [signal_to_dict(term) for term in sig.terms]}
    out = {"kind": sig.kind}
    for key in _KEYS[sig.kind][1:]:
        value = getattr(sig, key)
        if value != math.inf:
            out[key] = value
    return out
