"""``servo_valve``: a valve-controlled double-acting cylinder on the joint's cylinder tendon (the physics:
:mod:`hydrosim.core.hydraulics`, docs/valve_cylinder.md), and its compiled per-sample and per-step functions.

On a power unit (``[hydraulics]``) the kind is ``coupled``: its valves and the circuit are stepped together by
:func:`hydrosim.core.hydraulics.coupling.circuit_step`, which uses :func:`valve_start` and the layouts here.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from controllers.jit import jitable
from controllers.layout import Layout
from hydrosim.core import hydraulics
from hydrosim.core.actuators.base import (
    Actuator,
    ActuatorKind,
    add_motor,
    cylinder_tendon,
    moment_arm_index,
    no_after,
    register,
)
from hydrosim.core.hydraulics.kernel import O_FORCE, STATE_SLOTS
from hydrosim.core.validate import string
from hydrosim.errors import InputError

PARAMS = Layout("servo_valve.params", ("ctrl", "jac", "tendon", "retracted", "g", "x0", "spool_limit"))
P_CTRL, P_JAC, P_TENDON, P_RETRACTED, P_G, P_X0, P_SPOOL_LIMIT = PARAMS.indices
#: x_cmd and its cap (spool_saturation), the stuck spool (valve_stick), and what the row logs: the state before
#: the row's first step (rec_*) and the force
STATE = Layout("servo_valve.state", ("x_cmd", "cap", "stuck", "stuck_x", "rec_x", "rec_p1", "rec_p2", "rec_qa",
                                     "rec_qb", "rec_y", "rec_v", "rec_r", "force"))
(S_XCMD, S_CAP, S_STUCK, S_STUCKX, S_RX, S_RP1, S_RP2, S_RQA, S_RQB, S_RY, S_RV, S_RR,
 S_FORCE) = STATE.indices
#: the signals logged per row (trace columns <joint>/<name>)
SIGNALS = Layout("servo_valve.signals", ("spool", "spool_cmd", "p1", "p2", "Q_A", "Q_B", "piston_pos",
                                         "piston_vel", "force", "moment_arm", "torque", "g", "x0"))
(G_SPOOL, G_SPOOL_CMD, G_P1, G_P2, G_QA, G_QB, G_PISTON_POS, G_PISTON_VEL, G_FORCE, G_MOMENT_ARM, G_TORQUE, G_G,
 G_X0) = SIGNALS.indices
# the valve-cylinder's state slots read here (hydrosim.core.hydraulics.kernel.STATE_SLOTS)
V_SPOOL, V_P1, V_P2, V_QA, V_QB, V_DIVERGED = (STATE_SLOTS[n] for n in ("spool", "p1", "p2", "Q_A", "Q_B",
                                                                          "diverged"))
#: the valve-cylinder step (the compiled kernel, or its Python function), set by :func:`prepare` when the
#: pipeline composes its dispatch (not at import: loading a scenario reads this module and needs no numba)
valve_step = None


def prepare() -> None:
    global valve_step
    valve_step = hydraulics.step_function()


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
    signal_names = SIGNALS.names

    @classmethod
    def parse(cls, joint, table, path, source, **context):
        return cls(joint, cls.validate(table, path, source, **context))

    @classmethod
    def validate(cls, table, path, source, *, tendons=(), default_tendon=None, viscosity_ratio=1.0, **context):
        from hydrosim.core.hydraulics import ParamError, ValveCylinderParams

        tendon = cylinder_tendon(table, path, source, tendons, default_tendon, "a servo valve")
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
        add_motor(spec, f"{self.joint}_valve", self.params["tendon"], tendon=True)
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
        y, v, r, force = self._initial
        x_v, _, p1, p2 = self.cylinder.state
        qa, qb = self.cylinder.flows()
        return ({"ctrl": self._id, "jac": self._jac, "tendon": self._tendon,
                 "retracted": self._retracted, "g": self.g, "x0": self.x0,
                 "spool_limit": self.params["hydraulics"].spool_limit},
                {"x_cmd": x_v, "cap": math.inf, "stuck": 0.0, "stuck_x": 0.0, "rec_x": x_v, "rec_p1": p1,
                 "rec_p2": p2, "rec_qa": qa, "rec_qb": qb, "rec_y": y, "rec_v": v, "rec_r": r, "force": force})

    def divergence(self) -> str:
        return self.cylinder.divergence()

    def events(self) -> dict[str, int]:
        c = self.cylinder.counts
        return {"spool_saturated_steps": c.saturated_steps, "cavitation_steps": c.cavitation_steps,
                "end_stop_hits": c.stop_hits}


@jitable(inline=True)
def command(i, AP, AS, u, ctrl):
    """The equivalent torque becomes a spool command about the linearisation, within the cap."""
    x_cmd = AP[i, P_X0] + u / AP[i, P_G]
    cap = AS[i, S_CAP]
    if x_cmd > cap:
        x_cmd = cap
    elif x_cmd < -cap:
        x_cmd = -cap
    AS[i, S_XCMD] = x_cmd
    return True


@jitable(inline=True)
def valve_start(i, AP, AS, VS, ten_length, ten_velocity, ten_J):
    """Joint i's valve at the start of a physics step: its piston state (y, v) and the spool command it takes,
    with the state the row logs (piston, moment arm, spool, pressures and flows before the step)."""
    S = AS[i]
    vs = VS[i]
    tendon = int(AP[i, P_TENDON])
    y = ten_length[tendon] - AP[i, P_RETRACTED]
    v = ten_velocity[tendon]
    S[S_RY] = y
    S[S_RV] = v
    S[S_RR] = ten_J[int(AP[i, P_JAC])]
    S[S_RX] = vs[V_SPOOL]
    S[S_RP1] = vs[V_P1]
    S[S_RP2] = vs[V_P2]
    S[S_RQA] = vs[V_QA]
    S[S_RQB] = vs[V_QB]
    x_cmd = S[S_STUCKX] if S[S_STUCK] != 0.0 else S[S_XCMD]
    return y, v, x_cmd


@jitable(inline=True)
def step(i, AP, AS, VS, VC, dt, ctrl, ten_length, ten_velocity, ten_J):
    """One valve-cylinder step at its own supply; its force along the tendon. False if it diverged."""
    S = AS[i]
    vs = VS[i]
    y, v, x_cmd = valve_start(i, AP, AS, VS, ten_length, ten_velocity, ten_J)
    out = valve_step(vs, VC[i], dt, y, v, x_cmd)
    force = out[O_FORCE]
    if force != force and vs[V_DIVERGED] != 0.0:
        return False
    S[S_FORCE] = force
    ctrl[int(AP[i, P_CTRL])] = force
    return True


@jitable(inline=True)
def record(i, AP, AS, PHYS, k, first):
    """Row k's signals (SIGNALS, from PHYS[i, first]): the state before the row's first step, the clipped spool
    command."""
    S = AS[i]
    lim = AP[i, P_SPOOL_LIMIT]
    xc = S[S_XCMD]
    PHYS[i, first + G_SPOOL, k] = S[S_RX]
    PHYS[i, first + G_SPOOL_CMD, k] = -lim if xc < -lim else (lim if xc > lim else xc)
    PHYS[i, first + G_P1, k] = S[S_RP1]
    PHYS[i, first + G_P2, k] = S[S_RP2]
    PHYS[i, first + G_QA, k] = S[S_RQA]
    PHYS[i, first + G_QB, k] = S[S_RQB]
    PHYS[i, first + G_PISTON_POS, k] = S[S_RY]
    PHYS[i, first + G_PISTON_VEL, k] = S[S_RV]
    PHYS[i, first + G_FORCE, k] = S[S_FORCE]
    PHYS[i, first + G_MOMENT_ARM, k] = S[S_RR]
    PHYS[i, first + G_TORQUE, k] = S[S_RR] * S[S_FORCE]
    PHYS[i, first + G_G, k] = AP[i, P_G]
    PHYS[i, first + G_X0, k] = AP[i, P_X0]
    return True


DECLARATION = register(ActuatorKind("servo_valve", 3, ServoValveActuator, PARAMS, STATE, command, step, no_after,
                                    record, signals=SIGNALS, coupled=True, prepare=prepare))
