"""``servo_motor``: an electric servo motor: torque ``limit`` (N m, optional) and an optional first-order
current loop ``time_constant`` (s, default 0 = ideal)."""

from __future__ import annotations

import math

from controllers.jit import jitable
from controllers.layout import Layout
from hydrosim.core.actuators.base import Actuator, ActuatorKind, add_motor, no_record, register
from hydrosim.core.validate import number

PARAMS = Layout("servo_motor.params", ("ctrl", "limit", "current_loop", "current_gain"))
P_CTRL, P_LIMIT, P_LOOP, P_GAIN = PARAMS.indices
STATE = Layout("servo_motor.state", ("cmd", "tau"))
S_CMD, S_TAU = STATE.indices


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
        add_motor(spec, f"{self.joint}_motor", self.joint, tendon=False)

    def model_key(self) -> tuple:
        return (self.kind, self.joint)  # the limit and the current loop are the pipeline's, not the model's

    def bind(self, model, data) -> None:
        self._id = model.actuator(f"{self.joint}_motor").id
        self._dt = float(model.opt.timestep)

    def reset(self, model, data) -> None:
        data.ctrl[self._id] = 0.0

    def declare(self):
        lim, tc = self.params["limit"], self.params["time_constant"]
        return ({"ctrl": self._id, "limit": math.inf if lim is None else lim,
                 "current_loop": 1.0 if tc > 0 else 0.0, "current_gain": -math.expm1(-self._dt / tc) if tc > 0
                 else 0.0}, {"cmd": 0.0, "tau": 0.0})


@jitable
def command(i, AP, AS, u, ctrl):
    """The command clipped to the limit; without a current loop it is the torque at once."""
    lim = AP[i, P_LIMIT]
    cmd = -lim if u < -lim else (lim if u > lim else u)
    AS[i, S_CMD] = cmd
    if AP[i, P_LOOP] == 0.0:
        ctrl[int(AP[i, P_CTRL])] = cmd
    return True


@jitable
def step(i, AP, AS, VS, VC, dt, ctrl, ten_length, ten_velocity, ten_J):
    """The current loop's torque, held over the physics step."""
    if AP[i, P_LOOP] != 0.0:
        ctrl[int(AP[i, P_CTRL])] = AS[i, S_TAU]
    return True


@jitable
def after(i, AP, AS):
    """The current loop over the step just taken: tau += (1 - exp(-dt/T)) (cmd - tau)."""
    if AP[i, P_LOOP] != 0.0:
        AS[i, S_TAU] += AP[i, P_GAIN] * (AS[i, S_CMD] - AS[i, S_TAU])
    return True


DECLARATION = register(ActuatorKind("servo_motor", 1, ServoMotorActuator, PARAMS, STATE, command, step, after,
                                    no_record))
