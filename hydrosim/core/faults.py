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
not; and ``<joint>/faults_active``, the number of active faults. Sensor faults and the torque limit run in the
compiled sample pipeline; the others are switched between rows.

Each kind is one declaration in the table of :mod:`hydrosim.core.components.fault_kinds` (its code, where it
acts, its value's bounds, its state, its requirements): this module's validator, the pipeline and the tests read
that table, and a kind the pipeline cannot run is refused when it is registered.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from hydrosim.core.components import fault_kinds
from hydrosim.core.components.edge_faults import PAYLOAD_BODY, has_nominal_plant
from hydrosim.core.components.fault_kinds import FAULT_SPEC, FAULT_STATE, STAGES, FaultContext
from hydrosim.core.validate import check_choice, check_keys, number, string
from hydrosim.errors import InputError

__all__ = ["PAYLOAD_BODY", "FaultSpec", "JointFaults", "has_nominal_plant", "kinds", "parse_faults"]


def kinds() -> tuple[str, ...]:
    """Every registered fault kind (:mod:`hydrosim.core.components.fault_kinds`), in code order."""
    return tuple(fault_kinds.table())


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
        return fault_kinds.get(self.kind).logged(self)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"kind": self.kind, "start": self.start}
        if math.isfinite(self.end):
            out["end"] = self.end
        decl = fault_kinds.get(self.kind)
        for key in decl.keys:
            out[key] = getattr(self, key)
        if decl.value is not None:
            out["value"] = int(self.value) if decl.integer else self.value
        return out


def parse_faults(value: Any, path: str, source: str, *, joint: str, actuator_kind: str, controller_cls: type,
                 plant: str, hydraulics=None) -> tuple[FaultSpec, ...]:
    """Validate ``joints.<joint>.faults`` (an array of tables) into FaultSpecs; ``path`` is that key path.

    ``hydraulics``: the joint's ValveCylinderParams (servo_valve joints), to check a supply drop against
    the tank pressure. What each kind takes and needs is its declaration's (the table of
    :mod:`hydrosim.core.components.fault_kinds`)."""
    if not isinstance(value, list):
        raise InputError(source, path, "expected an array of tables ([[joints.<joint>.faults]])")
    ctx = FaultContext(joint, actuator_kind, controller_cls, plant, hydraulics)
    table = fault_kinds.table()
    out = []
    for i, t in enumerate(value):
        p = f"{path}[{i}]"
        if not isinstance(t, dict):
            raise InputError(source, p, "expected a table")
        kind = string(t, "kind", p, source)
        check_choice(kind, tuple(table), f"{p}.kind", source, "fault kind")
        decl = table[kind]
        keys = ["kind", "start", "end", *decl.keys] + (["value"] if decl.value is not None else [])
        check_keys(t, keys, p, source)
        start = number(t, "start", p, source, 0.0, minimum=0.0)
        end = number(t, "end", p, source, math.inf, exclusive_minimum=start) if "end" in t else math.inf
        why = decl.requires(ctx) if decl.requires is not None else None
        if why is not None:
            raise InputError(source, f"{p}.kind", why)
        extra = {key: number(t, key, p, source, default, exclusive_minimum=0.0) for key, default in decl.keys.items()}
        spec = FaultSpec(kind, start, end, **extra)
        if decl.value is not None:
            v = float(number(t, "value", p, source, **decl.bounds(ctx)))
            why = decl.check(v, ctx) if decl.check is not None else None
            if why is not None:
                raise InputError(source, f"{p}.value", why)
            spec = dataclasses.replace(spec, value=v)
        out.append(spec)
    return tuple(out)


def column_names(faults: tuple[FaultSpec, ...]) -> tuple[str, ...]:
    """The trace signals of a joint's faults (empty without faults)."""
    if not faults:
        return ()
    return tuple(f"fault_{i}_{f.kind}" for i, f in enumerate(faults)) + ("faults_active",)


def pipeline_rows(faults: tuple[FaultSpec, ...], *, seed: int, joint_index: int, n_samples: int):
    """The pipeline's vectors for one joint's faults: (spec rows, state rows, ring size, draws).

    ``spec``: one :data:`~hydrosim.core.components.fault_kinds.FAULT_SPEC` row per fault, with its kind's code
    and stage (an edge-switched kind is only logged by the pipeline); ``draws[f]``: the seeded random draws of
    a kind that uses them (one per sample of the joint; a fault uses one draw per active sample, in order), from
    ``default_rng([seed, joint_index, 1000 + f])``; ``ring``: the history length a kind keeps.
    """
    spec = np.zeros((len(faults), len(FAULT_SPEC)))
    draws = np.zeros((len(faults), n_samples))
    rings = []
    for f, fault in enumerate(faults):
        decl = fault_kinds.get(fault.kind)
        ring = decl.ring(fault.value) if decl.ring is not None else 0
        rings.append(ring)
        spec[f] = FAULT_SPEC.pack(code=decl.code, stage=STAGES.index(decl.stage), start=fault.start, end=fault.end,
                                  value=fault.value, log_value=fault.log_value, ring=0.0, ring_size=ring)
        if decl.draws is not None:
            draws[f] = decl.draws(np.random.default_rng([seed, joint_index, 1000 + f]), fault.value, n_samples)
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
    fault window opens or closes (:meth:`edge_times`). Each kind's switch
    (:mod:`hydrosim.core.components.edge_faults`) works on the public attributes below.
    """

    def __init__(self, faults: tuple[FaultSpec, ...], *, model, actuator, controller, dof: int):
        self.faults = faults
        self.model, self.actuator, self.dof = model, actuator, dof
        self.valve = getattr(actuator, "kind", "") == "servo_valve"
        #: (index of J, index of B, nominal J, nominal B) in the law's parameters (nominal_mismatch)
        self.nominal = None
        if any(f.kind == "nominal_mismatch" for f in faults):
            layout = getattr(controller, "params_layout", None)
            if not has_nominal_plant(type(controller)):
                raise ValueError("a nominal_mismatch fault needs a law with a nominal J and B")
            self.nominal = (layout.index("J"), layout.index("B"), float(controller.params[layout.index("J")]),
                            float(controller.params[layout.index("B")]))
        self.payload_body = -1
        if any(f.kind == "payload" for f in faults):
            import mujoco

            self.payload_body = int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, PAYLOAD_BODY))
            self.mass0 = float(model.body_mass[self.payload_body])
        self.frictionloss0 = float(model.dof_frictionloss[dof])
        self.state = self.law_params = self.state_layout = None
        self.reset()

    def edge_times(self) -> tuple[float, ...]:
        """The times at which an edge-switched fault turns on or off."""
        out = set()
        for f in self.faults:
            if fault_kinds.get(f.kind).stage == "edge":
                out.add(f.start)
                if math.isfinite(f.end):
                    out.add(f.end)
        return tuple(sorted(out))

    def bind(self, joint_state, law_params, state_layout) -> None:
        """This run's pipeline vectors of the joint: its joint-state row (laid out by ``state_layout``, a
        :class:`~controllers.layout.Layout`) and its law's parameter row."""
        self.state, self.law_params, self.state_layout = joint_state, law_params, state_layout

    def get_state(self, name: str) -> float:
        return float(self.state[self.state_layout.index(name)])

    def set_state(self, name: str, value: float) -> None:
        self.state[self.state_layout.index(name)] = value

    def reset(self) -> None:
        """Revert every fault (the plant's and the valve's parameters)."""
        self._on = tuple(False for _ in self.faults)
        self._apply(self._on, force=True)

    def edges(self, t: float) -> None:
        on = tuple(f.active(t) for f in self.faults)
        if on != self._on:
            self._apply(on)

    def _apply(self, on: tuple[bool, ...], force: bool = False) -> None:
        """Call the switch of every edge kind that changed (each switch once, in code order)."""
        was, self._on = self._on, on
        changed = {self.faults[i].kind for i in range(len(on)) if force or on[i] != was[i]}
        active = tuple(f for f, a in zip(self.faults, on, strict=True) if a)
        switches = []
        for decl in fault_kinds.kinds(stage="edge"):
            if decl.kind in changed and decl.switch not in switches:
                switches.append(decl.switch)
        for switch in switches:
            switch(self, active)
