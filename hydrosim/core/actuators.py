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

import dataclasses
import math
from collections.abc import Mapping
from typing import Any, ClassVar

from hydrosim.core.validate import check_keys, number, string
from hydrosim.errors import InputError


class Actuator:
    """Interface of an actuator on one joint (see the module docstring).

    The actuator's per-step work (clipping, the current loop, the moment-arm mapping, the valve-cylinder
    step) is code of the sample pipeline (:mod:`hydrosim.core.pipeline`, one compiled implementation); an
    actuator object is its data: it validates its table, adds itself to the MjSpec, resolves its ids in the
    compiled model (:meth:`bind`), sets its initial state (:meth:`reset`) and declares, by name, what the
    pipeline needs (:meth:`declare`: slots of :data:`hydrosim.core.pipeline.JOINT_SPEC` and
    :data:`hydrosim.core.pipeline.JOINT_STATE`).
    """

    kind: ClassVar[str] = ""
    keys: ClassVar[tuple[str, ...]] = ("kind",)
    #: names of the signals the actuator logs per sample (trace columns ``<joint>/<name>``)
    signal_names: tuple[str, ...] = ()

    def __init__(self, joint: str, params: Mapping[str, Any]):
        self.joint = joint
        self.params = dict(params)

    def fresh(self) -> Actuator:
        """A new, unbound instance with the same parameters (one per run: it may hold state)."""
        return type(self)(self.joint, self.params)

    def reset(self, model, data) -> None:
        """Called once at the start of a run, after the initial state is set (mj_forward done)."""

    def declare(self) -> tuple[dict[str, float], dict[str, float]]:
        """(spec, state): the pipeline slots this actuator sets, by name (after :meth:`reset`)."""
        return {}, {}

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

    def model_key(self) -> tuple:
        """What :meth:`add_to_spec` puts in the model (hashable): the key of the compiled-model cache
        (:mod:`hydrosim.core.model_cache`). By default the kind, the joint and every parameter."""
        return (self.kind, self.joint, tuple(sorted(self.params.items())))

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, **{k: v for k, v in self.params.items() if v is not None}}

    def __eq__(self, other) -> bool:
        return type(other) is type(self) and (other.joint, other.params) == (self.joint, self.params)

    def __hash__(self) -> int:
        return hash((type(self), self.joint, tuple(sorted(self.params.items()))))


class TorqueActuator(Actuator):
    """``torque``: ctrl = u on a MuJoCo motor; MuJoCo's ctrlrange implements the optional limit."""

    kind = "torque"
    keys = ("kind", "limit")

    @classmethod
    def validate(cls, table, path, source, **context):
        limit = number(table, "limit", path, source, None, exclusive_minimum=0.0)
        return {"limit": limit}

    def add_to_spec(self, spec) -> None:
        import mujoco

        act = _add_motor(spec, f"{self.joint}_torque", self.joint, tendon=False)
        limit = self.params["limit"]
        if limit is not None:
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.ctrlrange = [-limit, limit]

    def bind(self, model, data) -> None:
        self._id = model.actuator(f"{self.joint}_torque").id

    def declare(self):
        from hydrosim.core.pipeline import ACT_TORQUE

        return {"actuator": ACT_TORQUE, "ctrl": self._id, "limit": math.inf}, {}


class ServoMotorActuator(Actuator):
    """``servo_motor``: an electric servo motor on a joint (the arm's base).

    The commanded torque is clipped to ``limit`` (N m, optional) and, with ``time_constant`` T > 0 (s), passes
    a first-order current loop: tau' = (u - tau)/T, discretised exactly over each physics step (the motor
    torque is held over the step: tau += (1 - exp(-dt/T)) (u - tau)). T = 0 is an ideal torque source.
    """

    kind = "servo_motor"
    keys = ("kind", "limit", "time_constant")

    @classmethod
    def validate(cls, table, path, source, **context):
        return {"limit": number(table, "limit", path, source, None, exclusive_minimum=0.0),
                "time_constant": number(table, "time_constant", path, source, 0.0, minimum=0.0)}

    def add_to_spec(self, spec) -> None:
        _add_motor(spec, f"{self.joint}_motor", self.joint, tendon=False)

    def model_key(self) -> tuple:
        return (self.kind, self.joint)  # the limit and the current loop are the pipeline's, not the model's

    def bind(self, model, data) -> None:
        self._id = model.actuator(f"{self.joint}_motor").id
        self._dt = float(model.opt.timestep)

    def reset(self, model, data) -> None:
        data.ctrl[self._id] = 0.0

    def declare(self):
        from hydrosim.core.pipeline import ACT_SERVO

        lim, tc = self.params["limit"], self.params["time_constant"]
        return ({"actuator": ACT_SERVO, "ctrl": self._id, "limit": math.inf if lim is None else lim,
                 "current_loop": 1.0 if tc > 0 else 0.0, "current_gain": -math.expm1(-self._dt / tc) if tc > 0
                 else 0.0}, {"cmd": 0.0, "tau": 0.0})


class CylinderActuator(Actuator):
    """``cylinder``: MuJoCo's cylinder on the joint's tendon, pressure command p = u / (r(q) A) per step."""

    kind = "cylinder"
    keys = ("kind", "area", "timeconst", "pressure_limit", "tendon")

    @classmethod
    def validate(cls, table, path, source, *, tendons=(), default_tendon=None, **context):
        tendon = _cylinder_tendon(table, path, source, tendons, default_tendon, "a cylinder")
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
        self._jac = moment_arm_index(model, self._tendon, model.joint(self.joint).id)

    def moment_arm(self, data) -> float:
        """The tendon's moment arm dL/dq about the joint, m (from MuJoCo's tendon Jacobian)."""
        return float(data.ten_J[self._jac])

    def declare(self):
        from hydrosim.core.pipeline import ACT_CYLINDER

        return {"actuator": ACT_CYLINDER, "ctrl": self._id, "jac": self._jac, "area": self.params["area"],
                "limit": math.inf}, {}


def _add_motor(spec, name: str, target: str, *, tendon: bool):
    """A MuJoCo motor actuator (force or torque = ctrl) on a joint or a tendon."""
    import mujoco

    act = spec.add_actuator()
    act.name = name
    act.trntype = mujoco.mjtTrn.mjTRN_TENDON if tendon else mujoco.mjtTrn.mjTRN_JOINT
    act.target = target
    act.set_to_motor()
    return act


def _cylinder_tendon(table, path: str, source: str, tendons, default_tendon, what: str) -> str:
    """The cylinder tendon an actuator acts on (``tendon`` key or the joint's), checked against the model."""
    tendon = string(table, "tendon", path, source, default_tendon or "")
    if not tendon or tendon not in tendons:
        have = ", ".join(tendons) or "none"
        raise InputError(source, f"{path}.tendon" if "tendon" in table else f"{path}.kind",
                         f"{what} needs a cylinder tendon on this joint; tendons in the model: {have}")
    return tendon


def tendon_jacobian_index(model, tendon: int, dof: int) -> int | None:
    """Index of dL_tendon/dq_dof in MuJoCo's sparse ``data.ten_J``, or None where the entry is not stored.

    The sparsity structure is the model's (``ten_J_rowadr``/``ten_J_rownnz``/``ten_J_colind``) and fixed for a
    run, but which entries it stores is MuJoCo's choice: 4.0 keeps every dof of the tendon's kinematic chain,
    4.1 and later prune the structural zeros (a yaw joint that does not change a cylinder's length). An entry
    that is not stored is zero at every configuration.
    """
    row = int(model.ten_J_rowadr[tendon])
    cols = [int(c) for c in model.ten_J_colind[row: row + int(model.ten_J_rownnz[tendon])]]
    return row + cols.index(dof) if dof in cols else None


def moment_arm_index(model, tendon: int, joint: int) -> int:
    """Index of a cylinder tendon's moment arm about its joint in ``data.ten_J``.

    A tendon whose length does not depend on the joint it is meant to drive has no moment arm about it, on
    any layout MuJoCo chooses: a ValueError naming the tendon and the joint.
    """
    dof = int(model.jnt_dofadr[joint])
    k = tendon_jacobian_index(model, tendon, dof)
    if k is None:
        raise ValueError(f"tendon {model.tendon(tendon).name} does not depend on joint {model.joint(joint).name} "
                         f"(dof {dof}): it has no moment arm about it")
    return k


class ServoValveActuator(Actuator):
    """``servo_valve``: a valve-controlled double-acting cylinder on the joint's cylinder tendon.

    The physics is :mod:`hydrosim.core.hydraulics` (spool, four metering edges, chamber pressures with entrained
    air, leakage and bleed, friction, push-only end stops), advanced once per physics step with the piston
    position y = L - L_retracted and velocity v of the tendon at the start of the step; its force acts along
    the tendon, so MuJoCo applies the moment arm. The joint's and tendon's own MuJoCo limits are switched off:
    the cylinder's end stops are the limits.

    The controller's command is an equivalent torque u (N m); the spool command is
    x_cmd = x0 + u/g, clamped to the spool range, where g = r*dF/dx_v (N m per unit spool: the blocked-torque
    gain, pressures settled, piston held) and x0 (the spool offset that holds zero force) come from
    linearising the cylinder at the run's initial piston position (zero load). Both are logged (``g``,
    ``x0``). The run starts from the static equilibrium that holds the initial load (gravity).

    Keys: every :class:`~hydrosim.core.hydraulics.ValveCylinderParams` field (SI units in their names and
    docstrings, e.g. ``supply_pressure`` Pa, ``bore_area`` m^2, ``spool_frequency`` Hz), defaults the
    elbow's or the shoulder's set (``size = "elbow" | "shoulder"``, default: the joint's); ``tendon``.
    The spool's imperfections are the keys ``dead_band`` and ``hysteresis`` (fractions of the spool stroke,
    0 = off). The laminar leakages, the bleed and the orifice's transition pressure are given at the
    ``[hydraulics]`` reference temperature and follow the oil temperature there (docs/hydraulics.md).
    """

    kind = "servo_valve"
    signal_names = ("spool", "spool_cmd", "p1", "p2", "Q_A", "Q_B", "piston_pos", "piston_vel", "force",
                    "moment_arm", "torque", "g", "x0")

    @classmethod
    def parse(cls, joint, table, path, source, **context):
        return cls(joint, cls.validate(table, path, source, **context))

    @classmethod
    def validate(cls, table, path, source, *, tendons=(), default_tendon=None, viscosity_ratio=1.0, **context):
        from hydrosim.core.hydraulics import ParamError, ValveCylinderParams

        tendon = _cylinder_tendon(table, path, source, tendons, default_tendon, "a servo valve")
        size = string(table, "size", path, source, "shoulder" if tendon.startswith("shoulder") else "elbow",
                      choices=("elbow", "shoulder"))
        values = {k: v for k, v in table.items() if k not in ("kind", "tendon", "size")}
        base = ValveCylinderParams.shoulder() if size == "shoulder" else ValveCylinderParams.elbow()
        try:
            params = ValveCylinderParams.from_mapping(values, base=base)
        except ParamError as exc:
            raise InputError(source, f"{path}.{exc.key}", exc.expected) from None
        if viscosity_ratio != 1.0:  # the oil temperature ([hydraulics]): laminar paths ~ 1/mu, p_cr ~ mu^2
            params = dataclasses.replace(
                params, internal_leakage=params.internal_leakage / viscosity_ratio,
                external_leakage=params.external_leakage / viscosity_ratio, bleed=params.bleed / viscosity_ratio,
                transition_pressure=params.transition_pressure * viscosity_ratio ** 2)
        return {"tendon": tendon, "size": size, "values": values, "hydraulics": params}

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "tendon": self.params["tendon"], "size": self.params["size"],
                **self.params["values"]}

    def __hash__(self) -> int:
        return hash((type(self), self.joint, self.params["tendon"], self.params["hydraulics"]))

    def model_key(self) -> tuple:
        return (self.kind, self.joint, self.params["tendon"])  # the hydraulics are the pipeline's

    def add_to_spec(self, spec) -> None:
        import mujoco

        # force along the tendon = ctrl (N), computed by the hydraulics
        _add_motor(spec, f"{self.joint}_valve", self.params["tendon"], tendon=True)
        spec.joint(self.joint).limited = mujoco.mjtLimited.mjLIMITED_FALSE
        for tendon in spec.tendons:
            if tendon.name == self.params["tendon"]:
                tendon.limited = mujoco.mjtLimited.mjLIMITED_FALSE

    def bind(self, model, data) -> None:
        from hydrosim.core.hydraulics import ValveCylinder

        h = self.params["hydraulics"]
        self._id = model.actuator(f"{self.joint}_valve").id
        t = model.tendon(self.params["tendon"]).id
        self._tendon = t
        self._dof = int(model.jnt_dofadr[model.joint(self.joint).id])
        self._jac = moment_arm_index(model, t, model.joint(self.joint).id)
        self._retracted = float(model.tendon_range[t][0])
        stroke = float(model.tendon_range[t][1] - model.tendon_range[t][0])
        if abs(stroke - h.stroke) > 1e-6:
            raise ValueError(f"{self.joint}: the model's stroke {stroke:.4f} m differs from the valve's "
                             f"{h.stroke:.4f} m")
        self._dt = float(model.opt.timestep)
        try:  #: the valve-cylinder (its storage is stepped in place by the sample pipeline)
            self.cylinder = ValveCylinder(h)  # (set at mid-stroke, holding nothing)
        except (ValueError, ArithmeticError) as exc:
            raise self._no_equilibrium(h, 0.5 * h.stroke, 0.0, 0.0, exc) from None

    # -- fault hooks (hydrosim.core.faults), between samples ---------------------------------------------
    def set_hydraulics(self, params) -> None:
        """Swap the valve-cylinder parameters mid-run (state kept); g and x0 stay the nominal ones."""
        self.cylinder.set_params(params)

    def spool_cap(self, fraction: float | None) -> float:
        """The |x_cmd| cap for ``fraction`` of the spool range (inf: no extra limit)."""
        return math.inf if fraction is None else fraction * self.params["hydraulics"].spool_limit

    def stick_spool(self) -> float:
        """Hold the spool where it is (velocity zeroed); returns the held position."""
        x, _, p1, p2 = self.cylinder.state
        self.cylinder.set_state(x, 0.0, p1, p2)
        return x

    def reset(self, model, data) -> None:
        from hydrosim.core.hydraulics import linearise

        h = self.params["hydraulics"]
        supply = getattr(self, "supply", None)
        if supply is not None:  # on a power unit ([hydraulics]): linearise and settle at its initial pressures
            h = dataclasses.replace(h, supply_pressure=supply[0], tank_pressure=supply[1])
        if self.cylinder.params != h:  # a fault changed them in an earlier run (or the supply did)
            self.cylinder.set_params(h)
        y = float(data.ten_length[self._tendon]) - self._retracted
        v = float(data.ten_velocity[self._tendon])
        r = float(data.ten_J[self._jac])
        # start from the static equilibrium that holds the load on this joint (gravity, at rest)
        load = float(data.qfrc_bias[self._dof]) / r if r != 0 else 0.0
        try:
            lin = linearise(h, y)
            self.cylinder.reset(y, v, load_force=load)
        except (ValueError, ArithmeticError) as exc:
            raise self._no_equilibrium(h, y, v, load, exc) from None
        self.g = r * lin.force_gain
        self.x0 = lin.x0
        self.cylinder.plan(self._dt)
        self._initial = (y, v, r, self.cylinder.force(y, v))
        data.ctrl[self._id] = self._initial[3]

    #: the parameters that decide whether the cylinder can hold a load (named when it cannot)
    _HOLDING_KEYS = ("dead_volume_a", "dead_volume_b", "internal_leakage", "external_leakage", "bleed",
                     "supply_pressure", "tank_pressure", "underlap", "leakage_opening", "dead_band", "rated_flow",
                     "bore_area", "rod_side_area", "bore_diameter", "rod_diameter", "spool_limit")

    def _no_equilibrium(self, h, y: float, v: float, load: float, exc: Exception) -> InputError:
        """The InputError (no source: the pipeline adds the scenario's) for a start the cylinder cannot hold:
        the initial velocity if the cylinder holds the load at rest, else the valve keys given."""
        from hydrosim.core.hydraulics import ParamError, holding_equilibrium

        path = f"joints.{self.joint}"
        if isinstance(exc, ParamError):
            return InputError("", f"{path}.actuator.{exc.key}", exc.expected)
        at = f"at the initial piston position y = {y:.4g} m holding {load:.6g} N"
        if v != 0.0:
            try:
                holding_equilibrium(h, y, load, 0.0)
            except (ValueError, ArithmeticError):
                pass
            else:
                return InputError("", f"{path}.initial.qd", f"expected an initial velocity the cylinder can hold "
                                                            f"{at}: its piston speed {v:.4g} m/s needs more flow "
                                                            "than the valve passes (no steady state)")
        values = self.params["values"]
        given = [k for k in self._HOLDING_KEYS if k in values]
        key = f"{path}.actuator" + (f".{given[0]}" if len(given) == 1 else "")
        keys = " (given: " + ", ".join(f"{k} = {values[k]!r}" for k in given) + ")" if given else ""
        return InputError("", key, f"expected valve parameters with a holding equilibrium {at}{keys}: "
                                   f"there is none ({exc})")

    def declare(self):
        from hydrosim.core.pipeline import ACT_VALVE

        y, v, r, force = self._initial
        x_v, _, p1, p2 = self.cylinder.state
        qa, qb = self.cylinder.flows()
        return ({"actuator": ACT_VALVE, "ctrl": self._id, "jac": self._jac, "tendon": self._tendon,
                 "retracted": self._retracted, "g": self.g, "x0": self.x0,
                 "spool_limit": self.params["hydraulics"].spool_limit, "limit": math.inf},
                {"x_cmd": x_v, "cap": math.inf, "stuck": 0.0, "stuck_x": 0.0, "rec_x": x_v, "rec_p1": p1,
                 "rec_p2": p2, "rec_qa": qa, "rec_qb": qb, "rec_y": y, "rec_v": v, "rec_r": r, "force": force})

    def events(self) -> dict[str, int]:
        c = self.cylinder.counts
        return {"spool_saturated_steps": c.saturated_steps, "cavitation_steps": c.cavitation_steps,
                "end_stop_hits": c.stop_hits}


ACTUATORS: dict[str, type[Actuator]] = {
    cls.kind: cls for cls in (TorqueActuator, ServoMotorActuator, CylinderActuator, ServoValveActuator)
}
