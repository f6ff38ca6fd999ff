"""Actuator and plant faults switched at their window edges, between rows (stage ``edge``).

Each kind's ``switch(joint_faults, active)`` is called, at an edge where a fault of the kind turns on or off,
with the joint's :class:`hydrosim.core.faults.JointFaults` and the joint's faults active from then on; it sets
the joint's state from scratch (the nominal values times every active fault of the kind), so switching is
idempotent. Kinds that share one switch (the valve's hydraulic parameters) are switched once per edge.
"""

from __future__ import annotations

import dataclasses
import math

from hydrosim.core.components.fault_kinds import FaultContext, FaultKind, register

#: the body a payload is added to (at its centre of mass)
PAYLOAD_BODY = "link3"


def has_nominal_plant(controller_cls: type) -> bool:
    """True for a law whose parameters include the nominal J and B (a nominal_mismatch fault applies)."""
    layout = getattr(controller_cls, "params_layout", None)
    return layout is not None and "J" in layout and "B" in layout


def _valve_only(kind: str):
    def requires(ctx: FaultContext) -> str | None:
        if ctx.actuator_kind != "servo_valve":
            return f"a {kind} fault needs a servo_valve actuator on joint '{ctx.joint}' (it has '{ctx.actuator_kind}')"
        return None
    return requires


def _payload_requires(ctx: FaultContext) -> str | None:
    if ctx.plant != "arm" or ctx.joint != "elbow":
        return "a payload fault needs the arm plant and joint elbow"
    return None


def _nominal_requires(ctx: FaultContext) -> str | None:
    if not has_nominal_plant(ctx.controller_cls):
        name = getattr(ctx.controller_cls, "name", ctx.controller_cls.__name__)
        return (f"a nominal_mismatch fault needs a law with a nominal J and B (smc, pdsmc, smcspo, pdsmcspo, spo); "
                f"joint '{ctx.joint}' has {name}")
    return None


def _supply_check(value: float, ctx: FaultContext) -> str | None:
    h = ctx.hydraulics
    if h is not None and not (value * h.supply_pressure > h.tank_pressure):
        least = h.tank_pressure / h.supply_pressure
        return (f"expected a fraction that keeps the supply pressure above the tank pressure (> {least:.4g}), "
                f"got {value}")
    return None


# -- switches --------------------------------------------------------------------------------------------
def valve_hydraulics(jf, active) -> None:
    """The valve's parameters: supply pressure, leakage and bleed, friction, times the active faults' values."""
    h = jf.actuator.params["hydraulics"]
    changes: dict[str, float] = {}
    for f in active:
        if f.kind == "supply_drop":
            changes["supply_pressure"] = changes.get("supply_pressure", h.supply_pressure) * f.value
        elif f.kind == "leakage":
            for key in ("internal_leakage", "bleed"):
                changes[key] = changes.get(key, getattr(h, key)) * f.value
        elif f.kind == "friction":
            for key in ("coulomb_friction", "breakaway_friction", "viscous_friction"):
                changes[key] = changes.get(key, getattr(h, key)) * f.value
    jf.actuator.set_hydraulics(dataclasses.replace(h, **changes) if changes else h)


def friction(jf, active) -> None:
    """A valve joint: the cylinder's friction (:func:`valve_hydraulics`); others: MuJoCo's joint frictionloss."""
    if jf.valve:
        valve_hydraulics(jf, active)
    else:
        jf.model.dof_frictionloss[jf.dof] = jf.frictionloss0 + sum(f.value for f in active if f.kind == "friction")


def spool_saturation(jf, active) -> None:
    if jf.state is not None:
        caps = [f.value for f in active if f.kind == "spool_saturation"]
        jf.set_state("cap", jf.actuator.spool_cap(min(caps) if caps else None))


def valve_stick(jf, active) -> None:
    if jf.state is not None:
        stick = any(f.kind == "valve_stick" for f in active)
        if stick and jf.get_state("stuck") == 0.0:
            jf.set_state("stuck_x", jf.actuator.stick_spool())
            jf.set_state("stuck", 1.0)
        elif not stick:
            jf.set_state("stuck", 0.0)


def payload(jf, active) -> None:
    import mujoco

    jf.model.body_mass[jf.payload_body] = jf.mass0 + sum(f.value for f in active if f.kind == "payload")
    mujoco.mj_setConst(jf.model, mujoco.MjData(jf.model))


def nominal_mismatch(jf, active) -> None:
    if jf.law_params is not None:
        jfac = math.prod(f.J_factor for f in active if f.kind == "nominal_mismatch")
        bfac = math.prod(f.B_factor for f in active if f.kind == "nominal_mismatch")
        ij, ib, j0, b0 = jf.nominal
        jf.law_params[ij] = j0 * jfac
        jf.law_params[ib] = b0 * bfac


FRACTION = {"exclusive_minimum": 0.0, "maximum": 1.0}

SPOOL_SATURATION = register(FaultKind(
    "spool_saturation", 7, "actuator", "edge", "spool_cmd", FRACTION, requires=_valve_only("spool_saturation"),
    switch=spool_saturation, example={"value": 0.05}, doc="value in (0, 1]: |x_cmd| <= value * spool range"))
SUPPLY_DROP = register(FaultKind(
    "supply_drop", 8, "actuator", "edge", "p1", FRACTION, requires=_valve_only("supply_drop"),
    check=_supply_check, switch=valve_hydraulics, example={"value": 0.5},
    doc="value in (0, 1]: supply pressure times value"))
LEAKAGE = register(FaultKind(
    "leakage", 9, "actuator", "edge", "p1", {"minimum": 1.0}, requires=_valve_only("leakage"),
    switch=valve_hydraulics, example={"value": 3.0}, doc="value >= 1: internal leakage and bleed times value"))
VALVE_STICK = register(FaultKind(
    "valve_stick", 10, "actuator", "edge", "spool", None, requires=_valve_only("valve_stick"),
    log_value=lambda spec: 1.0, switch=valve_stick, doc="no value: the spool holds its position over the window"))
PAYLOAD = register(FaultKind(
    "payload", 11, "plant", "edge", "q", {"exclusive_minimum": 0.0}, requires=_payload_requires, switch=payload,
    example={"value": 20.0}, doc="value kg > 0: a point mass at link three's centre of mass (arm, joint elbow only)"))
FRICTION = register(FaultKind(
    "friction", 12, "plant", "edge", "q",
    lambda ctx: {"minimum": 1.0 if ctx.actuator_kind == "servo_valve" else 0.0}, switch=friction,
    example={"value": 0.2},
    doc="servo_valve joints: value >= 1 multiplies the cylinder's friction; others: value >= 0 N m frictionloss"))
NOMINAL_MISMATCH = register(FaultKind(
    "nominal_mismatch", 13, "plant", "edge", "u", None, keys={"J_factor": 1.0, "B_factor": 1.0},
    requires=_nominal_requires, log_value=lambda spec: spec.J_factor, switch=nominal_mismatch,
    example={"J_factor": 1.5, "B_factor": 0.8},
    doc="J_factor, B_factor > 0: the controller's nominal J and B multiplied"))
