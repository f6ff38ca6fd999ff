"""Command faults: they act on the joint's command u at each of its samples, before the actuator (compiled,
stage ``command``: ``per_sample(on, u, spec, state) -> u``)."""

from __future__ import annotations

from controllers.jit import jitable
from hydrosim.core.components.fault_kinds import F_VALUE, FaultKind, register


@jitable
def torque_limit(on, u, spec, state):
    """u clipped to +-value while active."""
    if on:
        lim = spec[F_VALUE]
        u = -lim if u < -lim else (lim if u > lim else u)
    return u


TORQUE_LIMIT = register(FaultKind(
    "torque_limit", 6, "actuator", "command", "applied", {"exclusive_minimum": 0.0}, per_sample=torque_limit,
    example={"value": 0.5}, doc="value N m > 0: the command is clipped before the actuator; any actuator"))
