"""Sensor faults: they transform the measurement y at each sample of the joint, in the file's order, after the
joint's ``[sensor]`` (docs/faults: :mod:`hydrosim.core.faults`). One declaration per kind
(:class:`~hydrosim.core.components.fault_kinds.FaultKind`, stage ``measurement``) with its compiled function
``per_sample(on, y, spec, state, ring, draws) -> y``: ``on`` whether the window is open at this sample, ``spec``
and ``state`` the fault's rows (FAULT_SPEC, FAULT_STATE), ``ring`` the run's history buffer, ``draws`` the
fault's seeded draws (one per sample).
"""

from __future__ import annotations

from controllers.jit import jitable
from hydrosim.core.components.fault_kinds import (
    F_RING,
    F_RSIZE,
    F_VALUE,
    FS_COUNT,
    FS_DRAW,
    FS_HAS,
    FS_STAGE,
    FS_WRITE,
    FaultKind,
    register,
)


@jitable
def noise(on, y, spec, state, ring, draws):
    """y + the next seeded normal draw (sd = value)."""
    if on:
        d = int(state[FS_DRAW])
        y = y + draws[d]
        state[FS_DRAW] = d + 1
    return y


@jitable
def quantization(on, y, spec, state, ring, draws):
    """y rounded to the step ``value``."""
    if on:
        q = spec[F_VALUE]
        y = q * round(y / q)
    return y


@jitable
def bias(on, y, spec, state, ring, draws):
    """y + value."""
    if on:
        y = y + spec[F_VALUE]
    return y


@jitable
def stuck(on, y, spec, state, ring, draws):
    """y held at its value at the first active sample."""
    if not on:
        state[FS_HAS] = 0.0
        return y
    if state[FS_HAS] == 0.0:
        state[FS_STAGE] = y
        state[FS_HAS] = 1.0
    return state[FS_STAGE]


@jitable
def dropout(on, y, spec, state, ring, draws):
    """With probability ``value`` per sample (seeded), the previous output of this stage."""
    if on:
        d = int(state[FS_DRAW])
        drop = draws[d] < spec[F_VALUE]
        state[FS_DRAW] = d + 1
        if drop and state[FS_HAS] != 0.0:
            y = state[FS_STAGE]
    state[FS_STAGE] = y
    state[FS_HAS] = 1.0
    return y


@jitable
def delay(on, y, spec, state, ring, draws):
    """y[k] = input[k - n] (n = value): a ring of the last n + 1 inputs, kept while inactive too."""
    base = int(spec[F_RING])
    size = int(spec[F_RSIZE])
    w = int(state[FS_WRITE])
    ring[base + w] = y
    w = (w + 1) % size
    state[FS_WRITE] = w
    count = state[FS_COUNT] + 1.0
    if count > size:
        count = float(size)
    state[FS_COUNT] = count
    if on:
        y = ring[base] if count < size else ring[base + w]
    return y


POSITIVE = {"exclusive_minimum": 0.0}

NOISE = register(FaultKind(
    "sensor_noise", 0, "sensor", "measurement", "y", POSITIVE, per_sample=noise,
    draws=lambda rng, value, n: rng.normal(0.0, value, n), example={"value": 1e-3},
    doc="value = sd, rad, > 0; seeded"))
QUANTIZATION = register(FaultKind(
    "sensor_quantization", 1, "sensor", "measurement", "y", POSITIVE, per_sample=quantization,
    example={"value": 2e-3}, doc="value = step, rad, > 0"))
BIAS = register(FaultKind(
    "sensor_bias", 2, "sensor", "measurement", "y", {}, per_sample=bias, example={"value": 0.01}, doc="value, rad"))
STUCK = register(FaultKind(
    "sensor_stuck", 3, "sensor", "measurement", "y", None, per_sample=stuck, log_value=lambda spec: 1.0,
    doc="no value: y holds its value at the first active sample"))
DROPOUT = register(FaultKind(
    "sensor_dropout", 4, "sensor", "measurement", "y", {"minimum": 0.0, "maximum": 1.0}, per_sample=dropout,
    draws=lambda rng, value, n: rng.random(n), example={"value": 0.3},
    doc="value = probability per sample in [0, 1]; seeded"))
DELAY = register(FaultKind(
    "sensor_delay", 5, "sensor", "measurement", "y", {"minimum": 1, "integer": True}, per_sample=delay,
    ring=lambda value: int(value) + 1, example={"value": 3}, doc="value = n samples, integer >= 1"))
