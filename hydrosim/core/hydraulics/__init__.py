"""A valve-controlled hydraulic cylinder: 4/3 servo valve, double-acting single-rod cylinder (pure math).

The physics written up in docs/valve_cylinder.md (the forms of Merritt; Hopsan 4/3 valve and cylinder C; Simscape Fluids
orifice, entrained-air bulk modulus, translational friction and hard stop). No MuJoCo here: the actuator
wrapper passes the piston position ``y`` (m, 0 = fully retracted, ``stroke`` = fully extended) and velocity
``v`` (m/s, positive extends) of the cylinder tendon to :meth:`ValveCylinder.step` at every physics step and
applies :meth:`ValveCylinder.force` (N, positive extends) along the tendon.

One concept per module:

- :mod:`~hydrosim.core.hydraulics.params`: the parameter set :class:`ValveCylinderParams` (validation, the
  elbow and shoulder sets) and the units :data:`LPM`, :data:`BAR`;
- :mod:`~hydrosim.core.hydraulics.physics`: the conventions, the equations and their pure pieces (orifice,
  bulk modulus, edge openings, flows, friction, stops, pressure rates and Jacobian, spool transition);
- :mod:`~hydrosim.core.hydraulics.kernel`: the discrete step (integration scheme, the state and constant
  layouts ``VALVE_STATE``/``VALVE_CONSTANTS`` and their slots ``VS_*``/``VC_*``, the numba build
  :func:`jit_kernel`, :func:`step_function` for the sample pipeline);
- :mod:`~hydrosim.core.hydraulics.equilibrium`: holding equilibrium, no-load speed, linearisation and the
  hydraulic mode;
- :mod:`~hydrosim.core.hydraulics.cylinder`: the stateful :class:`ValveCylinder`, its coupling to the host's
  mechanics, and :class:`EventCounts`;
- :mod:`~hydrosim.core.hydraulics.circuit`: the power unit and the lines the valves share (``[hydraulics]``:
  pump, relief valve, accumulator, supply and return nodes, oil viscosity), stepped with the valves by
  :func:`hydrosim.core.hydraulics.coupling.circuit_step` (docs/hydraulics.md);
- :mod:`~hydrosim.core.hydraulics.coupling`: the valves and the circuit stepped together, and their state at
  rest (what the sample pipeline calls on a power unit).

The names below are re-exported here (``hydrosim.core.hydraulics.<name>``); the state and constant slots are
the kernel's public layouts (``VALVE_STATE``, ``VALVE_CONSTANTS``, ``STATE_SLOTS``). The kernel's mutable
globals (``_jit_kernel``, ``_jit_error``, ``jit_setup_seconds``) live in
:mod:`~hydrosim.core.hydraulics.kernel`: reading them here gives their current value; to change them, set them
on that module.
"""

from __future__ import annotations

from hydrosim.core.hydraulics import kernel as _kernel
from hydrosim.core.hydraulics.cylinder import MAX_SUBSTEPS_PER_STEP, ValveCylinder, substep_count
from hydrosim.core.hydraulics.cylinder import EventCounts as EventCounts
from hydrosim.core.hydraulics.equilibrium import Equilibrium as Equilibrium
from hydrosim.core.hydraulics.equilibrium import Linearisation, holding_equilibrium, linearise, no_load_speed
from hydrosim.core.hydraulics.kernel import KERNEL_CALLEES as KERNEL_CALLEES
from hydrosim.core.hydraulics.kernel import STATE_SLOTS as STATE_SLOTS
from hydrosim.core.hydraulics.kernel import jit_kernel
from hydrosim.core.hydraulics.kernel import step_core as step_core
from hydrosim.core.hydraulics.kernel import step_entry as step_entry
from hydrosim.core.hydraulics.kernel import step_function as step_function
from hydrosim.core.hydraulics.params import BAR, LPM, ParamError, ValveCylinderParams, cylinder_areas
from hydrosim.core.hydraulics.physics import (
    bulk_modulus,
    chamber_volumes,
    compressibility_potential,
    cylinder_force,
    edge_openings,
    friction_force,
    hydraulic_rhs,
    orifice_flow,
    orifice_flow_slope,
    pressure_rates,
    spool_transition,
    stop_force,
    valve_flows,
)
from hydrosim.core.hydraulics.physics import valve_consts as valve_consts

__all__ = [
    "ParamError",
    "ValveCylinderParams",
    "ValveCylinder",
    "MAX_SUBSTEPS_PER_STEP",
    "substep_count",
    "Linearisation",
    "linearise",
    "holding_equilibrium",
    "no_load_speed",
    "cylinder_areas",
    "orifice_flow",
    "orifice_flow_slope",
    "bulk_modulus",
    "edge_openings",
    "valve_flows",
    "chamber_volumes",
    "friction_force",
    "stop_force",
    "cylinder_force",
    "hydraulic_rhs",
    "pressure_rates",
    "spool_transition",
    "compressibility_potential",
    "jit_kernel",
    "LPM",
    "BAR",
]

#: the kernel's globals that change at run time: read through to the kernel module (a copy here would go stale)
_KERNEL_STATE = ("_jit_kernel", "_jit_error", "jit_setup_seconds")


def __getattr__(name: str):
    if name in _KERNEL_STATE:
        return getattr(_kernel, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
