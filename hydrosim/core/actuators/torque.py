"""``torque``: an ideal joint motor, applied torque = clip(u, -limit, limit). Key ``limit`` (N m, > 0,
optional: no limit; MuJoCo's ctrlrange implements it)."""

from __future__ import annotations

from controllers.jit import jitable
from controllers.layout import Layout
from hydrosim.core.actuators.base import (
    Actuator,
    ActuatorKind,
    add_motor,
    no_after,
    no_record,
    no_step,
    register,
)
from hydrosim.core.validate import number

PARAMS = Layout("torque.params", ("ctrl",))
P_CTRL = PARAMS.index("ctrl")
STATE = Layout("torque.state", ())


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

        act = add_motor(spec, f"{self.joint}_torque", self.joint, tendon=False)
        limit = self.params["limit"]
        if limit is not None:
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.ctrlrange = [-limit, limit]

    def bind(self, model, data) -> None:
        self._id = model.actuator(f"{self.joint}_torque").id

    def declare(self):
        return {"ctrl": self._id}, {}


@jitable(inline=True)
def command(i, AP, AS, u, ctrl):
    """ctrl = u: MuJoCo's ctrlrange implements the optional limit."""
    ctrl[int(AP[i, P_CTRL])] = u
    return True


DECLARATION = register(ActuatorKind("torque", 0, TorqueActuator, PARAMS, STATE, command, no_step, no_after,
                                    no_record))
