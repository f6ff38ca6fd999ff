"""Actuators: what turns a joint's torque command u (N m) into what MuJoCo applies.

An actuator is built from its scenario table (``[joints.<joint>.actuator]``, key ``kind``), adds what
it needs to the model's MjSpec before compilation (:meth:`Actuator.add_to_spec`), binds to the compiled
model (:meth:`Actuator.bind`) and then, inside the run's control callback, applies the held command
(:meth:`Actuator.apply`). The simulation loop only knows this interface, so a new actuator model (the
valve-controlled cylinder) plugs in without touching the loop.

Kinds:

- ``torque``: an ideal joint motor, applied torque = clip(u, -limit, limit). Key ``limit`` (N m, > 0,
  optional: no limit).
- ``servo_motor``: an electric servo motor: torque ``limit`` (N m, optional) and an optional first-order
  current loop ``time_constant`` (s, default 0 = ideal).
- ``cylinder``: MuJoCo's native ``cylinder`` actuator on the joint's cylinder tendon. Its control is a
  pressure p (Pa) and it applies the force F = area * p_f along the tendon, p_f being p through MuJoCo's
  first-order filter (``timeconst``). The torque command becomes p = u / (r(q) * area) with r(q) the
  current moment arm dL/dq (m) of the tendon, re-evaluated at every physics step, so the applied torque
  is r(q) * F. Keys: ``area`` (m^2, > 0, default the elbow's bore 3.12e-3), ``timeconst`` (s, >= 0,
  default 0.005; 0 gives no filter), ``pressure_limit`` (Pa, > 0, default 210e5: |p| is clipped to it),
  ``tendon`` (default ``<joint>_cyl``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar

from .errors import InputError
from .validate import check_keys, number, string


class Actuator:
    """Interface of an actuator on one joint (see the module docstring)."""

    kind: ClassVar[str] = ""
    keys: ClassVar[tuple[str, ...]] = ("kind",)
    #: True when :meth:`apply` must run at every call of the control callback (a state-dependent
    #: mapping such as the moment arm), not only when the held command changes.
    per_step: ClassVar[bool] = False
    #: names of the signals the actuator logs per sample (trace columns ``<joint>/<name>``)
    signal_names: tuple[str, ...] = ()

    def __init__(self, joint: str, params: Mapping[str, Any]):
        self.joint = joint
        self.params = dict(params)

    def fresh(self) -> Actuator:
        """A new, unbound instance with the same parameters (one per run: it may hold state)."""
        return type(self)(self.joint, self.params)

    @property
    def stateful(self) -> bool:
        """True for an actuator with its own dynamics: the run then calls :meth:`begin_step` at the start
        of every physics step (inside the control callback, state x(t_k)) and :meth:`advance` after it."""
        return False

    def reset(self, model, data) -> None:
        """Called once at the start of a run, after the initial state is set (mj_forward done)."""

    def begin_step(self, model, data) -> None:
        """Start of a physics step (stateful actuators): read the state and set the held force."""

    def advance(self, dt: float) -> None:
        """Advance the actuator's own state over the physics step just taken (stateful actuators)."""

    def signal(self, index: int) -> float:
        """The value of ``signal_names[index]`` at the current sample."""
        raise IndexError(index)

    def events(self) -> dict[str, int]:
        """Event counters of the run so far (e.g. saturation, cavitation, end-stop hits)."""
        return {}

    @classmethod
    def parse(cls, joint: str, table: Mapping[str, Any], path: str, source: str, **context) -> Actuator:
        check_keys(table, cls.keys, path, source)
        return cls(joint, cls.validate(table, path, source, **context))

    @classmethod
    def validate(cls, table, path, source, **context) -> dict[str, Any]:
        return {}

    def add_to_spec(self, spec) -> None:
        """Add this actuator's MuJoCo actuator(s) to ``spec`` (an MjSpec) before compilation."""

    def bind(self, model, data) -> None:
        """Resolve ids in the compiled model."""

    def apply(self, model, data, u: float) -> None:
        """Apply the torque command ``u`` (N m): write MuJoCo controls. Runs inside the control callback."""
        raise NotImplementedError

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, **{k: v for k, v in self.params.items() if v is not None}}

    def __eq__(self, other) -> bool:
        return type(other) is type(self) and (other.joint, other.params) == (self.joint, self.params)

    def __hash__(self) -> int:
        return hash((type(self), self.joint, tuple(sorted(self.params.items()))))


class TorqueActuator(Actuator):
    kind = "torque"
    keys = ("kind", "limit")

    @classmethod
    def validate(cls, table, path, source, **context):
        limit = number(table, "limit", path, source, None, exclusive_minimum=0.0)
        return {"limit": limit}

    def add_to_spec(self, spec) -> None:
        import mujoco

        act = spec.add_actuator()
        act.name = f"{self.joint}_torque"
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.target = self.joint
        act.set_to_motor()
        limit = self.params["limit"]
        if limit is not None:
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.ctrlrange = [-limit, limit]

    def bind(self, model, data) -> None:
        self._id = model.actuator(f"{self.joint}_torque").id

    def apply(self, model, data, u: float) -> None:
        # MuJoCo clamps ctrl to ctrlrange, which implements the optional limit.
        data.ctrl[self._id] = u


class ServoMotorActuator(Actuator):
    """``servo_motor``: an electric servo motor on a joint (the arm's base).

    The commanded torque is clipped to ``limit`` (N m, optional) and, with ``time_constant`` T > 0 (s), passes
    a first-order current loop: tau' = (u - tau)/T, discretised exactly over each physics step (the motor
    torque is held over the step). T = 0 is an ideal torque source (then the same as ``torque``).
    """

    kind = "servo_motor"
    keys = ("kind", "limit", "time_constant")

    @classmethod
    def validate(cls, table, path, source, **context):
        return {"limit": number(table, "limit", path, source, None, exclusive_minimum=0.0),
                "time_constant": number(table, "time_constant", path, source, 0.0, minimum=0.0)}

    def add_to_spec(self, spec) -> None:
        import mujoco

        act = spec.add_actuator()
        act.name = f"{self.joint}_motor"
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.target = self.joint
        act.set_to_motor()

    def bind(self, model, data) -> None:
        self._id = model.actuator(f"{self.joint}_motor").id
        self._data = data
        self._limit = self.params["limit"]

    @property
    def stateful(self) -> bool:
        return self.params["time_constant"] > 0

    def reset(self, model, data) -> None:
        self._cmd = 0.0
        self._tau = 0.0
        data.ctrl[self._id] = 0.0

    def apply(self, model, data, u: float) -> None:
        lim = self._limit
        self._cmd = u if lim is None else max(-lim, min(lim, u))
        if not self.stateful:
            data.ctrl[self._id] = self._cmd

    def begin_step(self, model, data) -> None:
        data.ctrl[self._id] = self._tau

    def advance(self, dt: float) -> None:
        self._tau += -math.expm1(-dt / self.params["time_constant"]) * (self._cmd - self._tau)


class CylinderActuator(Actuator):
    kind = "cylinder"
    keys = ("kind", "area", "timeconst", "pressure_limit", "tendon")
    per_step = True

    @classmethod
    def validate(cls, table, path, source, *, tendons=(), default_tendon=None, **context):
        tendon = string(table, "tendon", path, source, default_tendon or "")
        if not tendon or tendon not in tendons:
            have = ", ".join(tendons) or "none"
            raise InputError(source, f"{path}.tendon" if "tendon" in table else f"{path}.kind",
                             f"a cylinder needs a cylinder tendon on this joint; tendons in the model: {have}")
        return {
            "tendon": tendon,
            "area": number(table, "area", path, source, 3.12e-3, exclusive_minimum=0.0),
            "timeconst": number(table, "timeconst", path, source, 0.005, minimum=0.0),
            "pressure_limit": number(table, "pressure_limit", path, source, 210e5, exclusive_minimum=0.0),
        }

    def add_to_spec(self, spec) -> None:
        import mujoco

        act = spec.add_actuator()
        act.name = f"{self.joint}_cylinder"
        act.trntype = mujoco.mjtTrn.mjTRN_TENDON
        act.target = self.params["tendon"]
        tau = self.params["timeconst"]
        act.set_to_cylinder(tau, 0.0, self.params["area"])
        act.dyntype = mujoco.mjtDyn.mjDYN_FILTEREXACT if tau > 0 else mujoco.mjtDyn.mjDYN_NONE
        plim = self.params["pressure_limit"]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = [-plim, plim]

    def bind(self, model, data) -> None:
        self._id = model.actuator(f"{self.joint}_cylinder").id
        self._tendon = model.tendon(self.params["tendon"]).id
        self._dof = model.jnt_dofadr[model.joint(self.joint).id]
        self._area = self.params["area"]
        self._jac = tendon_jacobian_index(model, self._tendon, self._dof)

    def moment_arm(self, data) -> float:
        """The tendon's moment arm dL/dq about the joint, m (from MuJoCo's tendon Jacobian)."""
        return float(data.ten_J[self._jac])

    def apply(self, model, data, u: float) -> None:
        r = data.ten_J[self._jac]
        data.ctrl[self._id] = u / (r * self._area) if r != 0.0 else 0.0


def tendon_jacobian_index(model, tendon: int, dof: int) -> int:
    """Index of dL_tendon/dq_dof in MuJoCo 4's sparse ``data.ten_J`` (its structure is fixed by the model)."""
    row = int(model.ten_J_rowadr[tendon])
    cols = list(model.ten_J_colind[row: row + int(model.ten_J_rownnz[tendon])])
    if dof not in cols:
        raise ValueError(f"tendon {model.tendon(tendon).name} does not depend on dof {dof}")
    return row + cols.index(dof)


ACTUATORS: dict[str, type[Actuator]] = {
    cls.kind: cls for cls in (TorqueActuator, ServoMotorActuator, CylinderActuator)
}
