"""Fault injection: sensor, actuator and plant faults a scenario switches on per joint in time windows.

Scenario syntax (an array of tables per joint; all SI)::

    [[joints.elbow.faults]]
    kind = "sensor_bias"
    start = 2.0          # s, >= 0 (default 0)
    end = 4.0            # s, > start (optional: active to the end of the run)
    value = 0.01         # the kind's value (see below)

A fault is active at the samples t with start <= t < end. Kinds and their keys:

- sensor (they transform the measurement y, in the order the file lists them, after ``[sensor]``):
  ``sensor_noise`` (``value`` = sd, rad, > 0; seeded), ``sensor_quantization`` (``value`` = step, rad, > 0),
  ``sensor_bias`` (``value``, rad), ``sensor_stuck`` (no value: y holds its value at the first active
  sample), ``sensor_dropout`` (``value`` = probability per sample in [0, 1]; seeded; a dropped sample
  repeats the previous output of this stage), ``sensor_delay`` (``value`` = n samples, integer >= 1:
  y[k] = input[k - n]; before n samples of history, the oldest one).
- actuator: ``torque_limit`` (``value`` N m > 0: the command is clipped before the actuator; any actuator),
  ``spool_saturation`` (``value`` in (0, 1]: |x_cmd| <= value * spool range), ``supply_drop`` (``value`` in
  (0, 1]: supply pressure times value), ``leakage`` (``value`` >= 1: internal leakage and bleed times
  value), ``valve_stick`` (no value: the spool holds its position over the window); these four:
  ``servo_valve`` joints only.
- plant: ``payload`` (``value`` kg > 0: a point mass added at link three's centre of mass, so
  ``body_mass`` rises and ``body_ipos``/``body_inertia`` stay, then ``mj_setConst``; arm, joint elbow
  only), ``friction`` (servo_valve joints: ``value`` >= 1 multiplies the cylinder's Coulomb, breakaway and
  viscous friction; other joints: ``value`` >= 0 N m of joint frictionloss added), ``nominal_mismatch``
  (``J_factor``, ``B_factor`` > 0, default 1: the controller's nominal J and B multiplied; laws with a
  nominal J, B only: SMC, PDSMC, SMCSPO, PDSMCSPO, SPO).

Every random draw comes from ``numpy.random.default_rng([seed, joint_index, 1000 + fault_index])``.

Logging: per joint and fault a trace column ``<joint>/fault_<index>_<kind>``: the fault's value while it is
active (``value``; ``J_factor`` for nominal_mismatch; 1 for sensor_stuck and valve_stick), 0 when it is
not; and ``<joint>/faults_active``, the number of active faults. Runs with faults use the plain (Python)
sample path.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import InputError
from .validate import check_choice, check_keys, number, string

SENSOR_KINDS = ("sensor_noise", "sensor_quantization", "sensor_bias", "sensor_stuck", "sensor_dropout",
                "sensor_delay")
ACTUATOR_KINDS = ("torque_limit", "spool_saturation", "supply_drop", "leakage", "valve_stick")
PLANT_KINDS = ("payload", "friction", "nominal_mismatch")
KINDS = SENSOR_KINDS + ACTUATOR_KINDS + PLANT_KINDS
VALVE_ONLY = ("spool_saturation", "supply_drop", "leakage", "valve_stick")
NO_VALUE = ("sensor_stuck", "valve_stick", "nominal_mismatch")
#: the fast-path law ids whose parameter array starts with the nominal J, B (controllers.kernels)
_JB_KERNELS = (2, 3, 4)
PAYLOAD_BODY = "link3"


@dataclass(frozen=True)
class FaultSpec:
    """One fault of a joint (immutable). ``end`` is math.inf for 'to the end of the run'."""

    kind: str
    start: float = 0.0
    end: float = math.inf
    value: float = 0.0
    J_factor: float = 1.0
    B_factor: float = 1.0

    def active(self, t: float) -> bool:
        return self.start <= t < self.end

    @property
    def log_value(self) -> float:
        if self.kind in ("sensor_stuck", "valve_stick"):
            return 1.0
        if self.kind == "nominal_mismatch":
            return self.J_factor
        return self.value

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"kind": self.kind, "start": self.start}
        if math.isfinite(self.end):
            out["end"] = self.end
        if self.kind == "nominal_mismatch":
            out.update(J_factor=self.J_factor, B_factor=self.B_factor)
        elif self.kind not in NO_VALUE:
            out["value"] = int(self.value) if self.kind == "sensor_delay" else self.value
        return out


def parse_faults(value: Any, path: str, source: str, *, joint: str, actuator_kind: str, controller_cls: type,
                 plant: str, hydraulics=None) -> tuple[FaultSpec, ...]:
    """Validate ``joints.<joint>.faults`` (an array of tables) into FaultSpecs; ``path`` is that key path.

    ``hydraulics``: the joint's ValveCylinderParams (servo_valve joints), to check a supply drop against
    the tank pressure."""
    if not isinstance(value, list):
        raise InputError(source, path, "expected an array of tables ([[joints.<joint>.faults]])")
    out = []
    for i, t in enumerate(value):
        p = f"{path}[{i}]"
        if not isinstance(t, dict):
            raise InputError(source, p, "expected a table")
        kind = string(t, "kind", p, source)
        check_choice(kind, KINDS, f"{p}.kind", source, "fault kind")
        keys = ["kind", "start", "end"]
        if kind == "nominal_mismatch":
            keys += ["J_factor", "B_factor"]
        elif kind not in NO_VALUE:
            keys.append("value")
        check_keys(t, keys, p, source)
        start = number(t, "start", p, source, 0.0, minimum=0.0)
        end = number(t, "end", p, source, math.inf, exclusive_minimum=start) if "end" in t else math.inf
        if kind in VALVE_ONLY and actuator_kind != "servo_valve":
            raise InputError(source, f"{p}.kind", f"a {kind} fault needs a servo_valve actuator on joint "
                                                  f"'{joint}' (it has '{actuator_kind}')")
        if kind == "payload" and (plant != "arm" or joint != "elbow"):
            raise InputError(source, f"{p}.kind", "a payload fault needs the arm plant and joint elbow")
        if kind == "nominal_mismatch" and getattr(controller_cls, "kernel", -1) not in _JB_KERNELS:
            raise InputError(source, f"{p}.kind", f"a nominal_mismatch fault needs a law with a nominal J and B "
                                                  f"(smc, pdsmc, smcspo, pdsmcspo, spo); joint '{joint}' has "
                                                  f"{getattr(controller_cls, 'name', controller_cls.__name__)}")
        spec = FaultSpec(kind, start, end)
        if kind == "nominal_mismatch":
            spec = dataclasses.replace(spec, J_factor=number(t, "J_factor", p, source, 1.0, exclusive_minimum=0.0),
                                       B_factor=number(t, "B_factor", p, source, 1.0, exclusive_minimum=0.0))
        elif kind not in NO_VALUE:
            spec = dataclasses.replace(spec, value=_value(t, kind, p, source, actuator_kind))
            if kind == "supply_drop" and hydraulics is not None and not (
                    spec.value * hydraulics.supply_pressure > hydraulics.tank_pressure):
                least = hydraulics.tank_pressure / hydraulics.supply_pressure
                raise InputError(source, f"{p}.value", f"expected a fraction that keeps the supply pressure above "
                                                       f"the tank pressure (> {least:.4g}), got {spec.value}")
        out.append(spec)
    return tuple(out)


def _value(t, kind: str, p: str, source: str, actuator_kind: str) -> float:
    if kind == "sensor_bias":
        return number(t, "value", p, source)
    if kind == "sensor_dropout":
        return number(t, "value", p, source, minimum=0.0, maximum=1.0)
    if kind == "sensor_delay":
        return float(number(t, "value", p, source, minimum=1, integer=True))
    if kind in ("spool_saturation", "supply_drop"):
        return number(t, "value", p, source, exclusive_minimum=0.0, maximum=1.0)
    if kind == "leakage":
        return number(t, "value", p, source, minimum=1.0)
    if kind == "friction":
        return number(t, "value", p, source, minimum=1.0 if actuator_kind == "servo_valve" else 0.0)
    return number(t, "value", p, source, exclusive_minimum=0.0)  # noise sd, quantization step, torque, payload


def column_names(faults: tuple[FaultSpec, ...]) -> tuple[str, ...]:
    """The trace signals of a joint's faults (empty without faults)."""
    if not faults:
        return ()
    return tuple(f"fault_{i}_{f.kind}" for i, f in enumerate(faults)) + ("faults_active",)


class JointFaults:
    """The runtime of one joint's faults in one run (see the module docstring).

    The simulation calls :meth:`reset` before the run's reset, :meth:`edges` before each row's physics
    step (actuator and plant faults are switched on/off there), :meth:`measure` on the measurement at each
    of the joint's samples, :meth:`command` on the controller's torque, and :meth:`values` for the row.
    """

    def __init__(self, faults: tuple[FaultSpec, ...], *, seed: int, joint_index: int, model, actuator,
                 controller, dof: int):
        self.faults = faults
        self.seed, self.joint_index = seed, joint_index
        self.model, self.actuator, self.controller, self.dof = model, actuator, controller, dof
        self.valve = getattr(actuator, "kind", "") == "servo_valve"
        self._torque_limits = [f for f in faults if f.kind == "torque_limit"]
        if any(f.kind == "nominal_mismatch" for f in faults):
            if not (hasattr(controller, "_p") and getattr(type(controller), "kernel", -1) in _JB_KERNELS):
                raise ValueError("a nominal_mismatch fault needs a kernel controller with a nominal J and B")
            self._jb = (float(controller._p[0]), float(controller._p[1]))
        self._body = -1
        if any(f.kind == "payload" for f in faults):
            import mujoco

            self._body = int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, PAYLOAD_BODY))
            self._mass0 = float(model.body_mass[self._body])
        self._frictionloss0 = float(model.dof_frictionloss[dof])
        self.reset()

    def reset(self) -> None:
        """Revert every fault and restart the random streams and the sensor stages' memory."""
        self._rngs = [np.random.default_rng([self.seed, self.joint_index, 1000 + i]) for i in range(len(self.faults))]
        self._stage = [None] * len(self.faults)  # per sensor fault: held value / previous output / history
        for i, f in enumerate(self.faults):
            if f.kind == "sensor_delay":
                self._stage[i] = deque(maxlen=int(f.value) + 1)
        self._on = tuple(False for _ in self.faults)
        self._apply(self._on, force=True)

    # -- per row -----------------------------------------------------------------------------------
    def edges(self, t: float) -> None:
        on = tuple(f.active(t) for f in self.faults)
        if on != self._on:
            self._apply(on)

    def _apply(self, on: tuple[bool, ...], force: bool = False) -> None:
        was, self._on = self._on, on
        changed = [i for i in range(len(on)) if force or on[i] != was[i]]
        kinds = {self.faults[i].kind for i in changed}
        active = [f for f, a in zip(self.faults, on, strict=True) if a]
        if self.valve and kinds & {"supply_drop", "leakage", "friction"}:
            h = self.actuator.params["hydraulics"]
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
            self.actuator.set_hydraulics(dataclasses.replace(h, **changes) if changes else h)
        if self.valve and "spool_saturation" in kinds:
            caps = [f.value for f in active if f.kind == "spool_saturation"]
            self.actuator.limit_spool(min(caps) if caps else None)
        if self.valve and "valve_stick" in kinds:
            stick = any(f.kind == "valve_stick" for f in active)
            if stick != (self.actuator._stuck is not None):
                self.actuator.stick_spool(stick)
        if not self.valve and "friction" in kinds:
            self.model.dof_frictionloss[self.dof] = self._frictionloss0 + sum(
                f.value for f in active if f.kind == "friction")
        if "payload" in kinds:
            import mujoco

            self.model.body_mass[self._body] = self._mass0 + sum(f.value for f in active if f.kind == "payload")
            mujoco.mj_setConst(self.model, mujoco.MjData(self.model))
        if "nominal_mismatch" in kinds:
            jf = math.prod(f.J_factor for f in active if f.kind == "nominal_mismatch")
            bf = math.prod(f.B_factor for f in active if f.kind == "nominal_mismatch")
            self.controller._p[0] = self._jb[0] * jf
            self.controller._p[1] = self._jb[1] * bf

    def measure(self, t: float, y: float) -> float:
        """The measurement after the sensor faults (in order)."""
        for i, f in enumerate(self.faults):
            kind = f.kind
            if kind not in SENSOR_KINDS:
                continue
            on = f.active(t)
            if kind == "sensor_delay":
                hist = self._stage[i]
                hist.append(y)
                if on:
                    y = hist[0]
                continue
            if not on:
                if kind in ("sensor_stuck", "sensor_dropout"):
                    self._stage[i] = None if kind == "sensor_stuck" else y
                continue
            if kind == "sensor_bias":
                y = y + f.value
            elif kind == "sensor_noise":
                y = y + float(self._rngs[i].normal(0.0, f.value))
            elif kind == "sensor_quantization":
                y = f.value * round(y / f.value)
            elif kind == "sensor_stuck":
                if self._stage[i] is None:
                    self._stage[i] = y
                y = self._stage[i]
            elif kind == "sensor_dropout":
                drop = float(self._rngs[i].random()) < f.value
                if drop and self._stage[i] is not None:
                    y = self._stage[i]
                self._stage[i] = y
        return y

    def command(self, u: float) -> float:
        """The torque command after an active torque limit."""
        for f in self._torque_limits:
            if self._on[self.faults.index(f)]:
                u = max(-f.value, min(f.value, u))
        return u

    def values(self, t: float) -> tuple[float, ...]:
        vals = tuple(f.log_value if f.active(t) else 0.0 for f in self.faults)
        return vals + (float(sum(1 for f in self.faults if f.active(t))),)
