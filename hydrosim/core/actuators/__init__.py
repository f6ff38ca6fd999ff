"""Actuators: what turns a joint's torque command u (N m) into what MuJoCo applies; one module per kind.

An actuator is built from its scenario table (``[joints.<joint>.actuator]``, key ``kind``), adds what it needs
to the model's MjSpec before compilation (:meth:`Actuator.add_to_spec`), binds to the compiled model
(:meth:`Actuator.bind`), sets its initial state (:meth:`Actuator.reset`) and gives its parameter and state
vectors by name (:meth:`Actuator.declare`). Its per-sample and per-step work is compiled code of its own module,
declared with its layouts and signals by one :class:`~hydrosim.core.actuators.base.ActuatorKind`, which the
sample pipeline reads and dispatches on by code (:mod:`hydrosim.core.pipeline`; docs/design.md, "Recipes").

Kinds (each module's docstring has its keys): ``torque`` (:mod:`.torque`), ``servo_motor``
(:mod:`.servo_motor`), ``cylinder`` (:mod:`.cylinder`), ``servo_valve`` (:mod:`.servo_valve`). A package
rather than one module: each kind's class, layouts and compiled functions sit together, and a new kind is a new
file plus one import line here.
"""

from __future__ import annotations

from hydrosim.core.actuators import base, cylinder, servo_motor, servo_valve, torque
from hydrosim.core.actuators.base import Actuator, ActuatorKind, moment_arm_index, tendon_jacobian_index
from hydrosim.core.actuators.cylinder import CylinderActuator
from hydrosim.core.actuators.servo_motor import ServoMotorActuator
from hydrosim.core.actuators.servo_valve import ServoValveActuator
from hydrosim.core.actuators.torque import TorqueActuator

#: kind -> class, in code order (the scenario's ``kind`` key)
ACTUATORS: dict[str, type[Actuator]] = {decl.kind: decl.cls for decl in base.kinds()}

__all__ = ["ACTUATORS", "Actuator", "ActuatorKind", "CylinderActuator", "ServoMotorActuator", "ServoValveActuator",
           "TorqueActuator", "cylinder", "moment_arm_index", "servo_motor", "servo_valve", "tendon_jacobian_index",
           "torque"]
