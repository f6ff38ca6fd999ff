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
from dataclasses import dataclass
from typing import Any

import numpy as np

from hydrosim.core.validate import check_choice, check_keys, number, string
from hydrosim.errors import InputError

SENSOR_KINDS = ("sensor_noise", "sensor_quantization", "sensor_bias", "sensor_stuck", "sensor_dropout",
                "sensor_delay")
ACTUATOR_KINDS = ("torque_limit", "spool_saturation", "supply_drop", "leakage", "valve_stick")
PLANT_KINDS = ("payload", "friction", "nominal_mismatch")
KINDS = SENSOR_KINDS + ACTUATOR_KINDS + PLANT_KINDS
VALVE_ONLY = ("spool_saturation", "supply_drop", "leakage", "valve_stick")
NO_VALUE = ("sensor_stuck", "valve_stick", "nominal_mismatch")
PAYLOAD_BODY = "link3"


def has_nominal_plant(controller_cls: type) -> bool:
    """True for a law whose parameters include the nominal J and B (a nominal_mismatch fault applies)."""
    layout = getattr(controller_cls, "params_layout", None)
    return layout is not None and "J" in layout and "B" in layout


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
        if kind == "nominal_mismatch" and not has_nominal_plant(controller_cls):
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


def pipeline_rows(faults: tuple[FaultSpec, ...], *, seed: int, joint_index: int, n_samples: int):
    """The pipeline's vectors for one joint's faults: (spec rows, state rows, ring size, draws).

    ``spec``: one :data:`~hydrosim.core.pipeline.FAULT_SPEC` row per fault (edge-switched kinds get the code
    ``F_EDGE``: the pipeline only logs them); ``draws[f]``: the seeded random draws of a noise or dropout
    fault, one per sample of the joint (a fault uses one draw per active sample, in order), from
    ``default_rng([seed, joint_index, 1000 + f])``; ``ring``: the history length of each delay fault.
    """
    from hydrosim.core.pipeline import F_EDGE, FAULT_CODES, FAULT_SPEC, FAULT_STATE

    spec = np.zeros((len(faults), len(FAULT_SPEC)))
    draws = np.zeros((len(faults), n_samples))
    rings = []
    for f, fault in enumerate(faults):
        ring = int(fault.value) + 1 if fault.kind == "sensor_delay" else 0
        rings.append(ring)
        spec[f] = FAULT_SPEC.pack(code=FAULT_CODES.get(fault.kind, F_EDGE), start=fault.start, end=fault.end,
                                  value=fault.value, log_value=fault.log_value, ring=0.0, ring_size=ring)
        rng = np.random.default_rng([seed, joint_index, 1000 + f])
        if fault.kind == "sensor_noise":
            draws[f] = rng.normal(0.0, fault.value, n_samples)
        elif fault.kind == "sensor_dropout":
            draws[f] = rng.random(n_samples)
    return spec, np.zeros((len(faults), len(FAULT_STATE))), rings, draws


def changes_model(faults: tuple[FaultSpec, ...], actuator_kind: str) -> bool:
    """Whether the joint's faults write the MuJoCo model (a payload's body mass; friction on a joint not
    driven by a valve, MuJoCo's frictionloss): :meth:`JointFaults._apply` is what does it. A run with such
    faults needs a model of its own; others may share one (:mod:`hydrosim.core.batch`)."""
    return any(f.kind == "payload" or (f.kind == "friction" and actuator_kind != "servo_valve") for f in faults)


class JointFaults:
    """The edge-switched faults of one joint in one run (see the module docstring).

    The simulation calls :meth:`reset` before the run's reset (reverting the plant), :meth:`bind` with the
    pipeline's vectors of this joint once they are built, and :meth:`edges` before each row at which a
    fault window opens or closes (:meth:`edge_times`).
    """

    def __init__(self, faults: tuple[FaultSpec, ...], *, model, actuator, controller, dof: int):
        self.faults = faults
        self.model, self.actuator, self.dof = model, actuator, dof
        self.valve = getattr(actuator, "kind", "") == "servo_valve"
        self._jb = None
        if any(f.kind == "nominal_mismatch" for f in faults):
            layout = getattr(controller, "params_layout", None)
            if not has_nominal_plant(type(controller)):
                raise ValueError("a nominal_mismatch fault needs a law with a nominal J and B")
            self._jb = (layout.index("J"), layout.index("B"), float(controller.params[layout.index("J")]),
                        float(controller.params[layout.index("B")]))
        self._body = -1
        if any(f.kind == "payload" for f in faults):
            import mujoco

            self._body = int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, PAYLOAD_BODY))
            self._mass0 = float(model.body_mass[self._body])
        self._frictionloss0 = float(model.dof_frictionloss[dof])
        self._state = self._params = None
        self.reset()

    def edge_times(self) -> tuple[float, ...]:
        """The times at which an edge-switched fault turns on or off."""
        from hydrosim.core.pipeline import FAULT_CODES

        out = set()
        for f in self.faults:
            if f.kind not in FAULT_CODES:
                out.add(f.start)
                if math.isfinite(f.end):
                    out.add(f.end)
        return tuple(sorted(out))

    def bind(self, joint_state, law_params) -> None:
        """This run's pipeline vectors of the joint: its JOINT_STATE row and its law's parameter row."""
        self._state, self._params = joint_state, law_params

    def reset(self) -> None:
        """Revert every fault (the plant's and the valve's parameters)."""
        self._on = tuple(False for _ in self.faults)
        self._apply(self._on, force=True)

    def edges(self, t: float) -> None:
        on = tuple(f.active(t) for f in self.faults)
        if on != self._on:
            self._apply(on)

    def _apply(self, on: tuple[bool, ...], force: bool = False) -> None:
        from hydrosim.core.pipeline import S_CAP, S_STUCK, S_STUCKX

        was, self._on = self._on, on
        changed = [i for i in range(len(on)) if force or on[i] != was[i]]
        kinds = {self.faults[i].kind for i in changed}
        active = [f for f, a in zip(self.faults, on, strict=True) if a]
        st = self._state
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
        if self.valve and "spool_saturation" in kinds and st is not None:
            caps = [f.value for f in active if f.kind == "spool_saturation"]
            st[S_CAP] = self.actuator.spool_cap(min(caps) if caps else None)
        if self.valve and "valve_stick" in kinds and st is not None:
            stick = any(f.kind == "valve_stick" for f in active)
            if stick and st[S_STUCK] == 0.0:
                st[S_STUCKX] = self.actuator.stick_spool()
                st[S_STUCK] = 1.0
            elif not stick:
                st[S_STUCK] = 0.0
        if not self.valve and "friction" in kinds:
            self.model.dof_frictionloss[self.dof] = self._frictionloss0 + sum(
                f.value for f in active if f.kind == "friction")
        if "payload" in kinds:
            import mujoco

            self.model.body_mass[self._body] = self._mass0 + sum(f.value for f in active if f.kind == "payload")
            mujoco.mj_setConst(self.model, mujoco.MjData(self.model))
        if "nominal_mismatch" in kinds and self._params is not None:
            jf = math.prod(f.J_factor for f in active if f.kind == "nominal_mismatch")
            bf = math.prod(f.B_factor for f in active if f.kind == "nominal_mismatch")
            ij, ib, j0, b0 = self._jb
            self._params[ij] = j0 * jf
            self._params[ib] = b0 * bf
