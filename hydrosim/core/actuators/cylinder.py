"""``cylinder``: MuJoCo's native ``cylinder`` actuator on the joint's cylinder tendon.

Its control is a pressure p (Pa) and it applies the force F = area * p_f along the tendon, p_f being p through
MuJoCo's first-order filter (``timeconst``). The torque command becomes p = u / (r(q) * area) with r(q) the
current moment arm dL/dq (m) of the tendon, re-evaluated at every physics step, so the applied torque is
r(q) * F. Keys: ``area`` (m^2, > 0, default the elbow's bore 3.12e-3), ``timeconst`` (s, >= 0, default 0.005;
0 gives no filter), ``pressure_limit`` (Pa, > 0, default 210e5: |p| is clipped to it), ``tendon`` (default
``<joint>_cyl``).
"""

from __future__ import annotations

from controllers.jit import jitable
from controllers.layout import Layout
from hydrosim.core.actuators.base import (
    Actuator,
    ActuatorKind,
    cylinder_tendon,
    moment_arm_index,
    no_after,
    no_record,
    register,
)
from hydrosim.core.validate import number

PARAMS = Layout("cylinder.params", ("ctrl", "jac", "area"))
P_CTRL, P_JAC, P_AREA = PARAMS.indices
STATE = Layout("cylinder.state", ("held",))
S_HELD = STATE.index("held")


class CylinderActuator(Actuator):
    """``cylinder``: MuJoCo's cylinder on the joint's tendon, pressure command p = u / (r(q) A) per step."""

    kind = "cylinder"
    keys = ("kind", "area", "timeconst", "pressure_limit", "tendon")

    @classmethod
    def validate(cls, table, path, source, *, tendons=(), default_tendon=None, **context):
        tendon = cylinder_tendon(table, path, source, tendons, default_tendon, "a cylinder")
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
        return {"ctrl": self._id, "jac": self._jac, "area": self.params["area"]}, {"held": 0.0}


@jitable
def command(i, AP, AS, u, ctrl):
    """The held command, mapped to a pressure at each physics step."""
    AS[i, S_HELD] = u
    return True


@jitable
def step(i, AP, AS, VS, VC, dt, ctrl, ten_length, ten_velocity, ten_J):
    """p = u / (r(q) A) at the start of the step (0 where the moment arm vanishes)."""
    r = ten_J[int(AP[i, P_JAC])]
    ctrl[int(AP[i, P_CTRL])] = AS[i, S_HELD] / (r * AP[i, P_AREA]) if r != 0.0 else 0.0
    return True


DECLARATION = register(ActuatorKind("cylinder", 2, CylinderActuator, PARAMS, STATE, command, step, no_after,
                                    no_record))
