"""What a recording needs of a run's scenario, as plain data (no Rerun, no MuJoCo): picklable, so that the
recording can be written in the writer process (:mod:`hydrosim.outputs.recording.sinks`).

:func:`run_context` reads a :class:`hydrosim.core.scenario.Scenario`: the facts shown as properties, each joint's
nominal plant (J, B) for D_true, the valve parameters (cavitation threshold), the pressure limits drawn on the
plots (the valve's supply, the power unit's relief and compensator settings, the cavitation threshold, all Pa
gauge) and each joint's gains.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

__all__ = ["RunContext", "run_context"]


@dataclass(frozen=True)
class RunContext:
    facts: dict = field(default_factory=dict)
    nominal: dict = field(default_factory=dict)  # joint -> (J, B)
    hydraulics: dict = field(default_factory=dict)  # joint -> ValveCylinderParams
    limits: dict = field(default_factory=dict)  # joint (or "circuit") -> {name: Pa gauge}
    gains: dict = field(default_factory=dict)  # joint -> {gain: value}


def _numbers(obj) -> dict[str, float]:
    if obj is None or not dataclasses.is_dataclass(obj):
        return {}
    out = {}
    for k, v in dataclasses.asdict(obj).items():
        if isinstance(v, bool) or v is None:
            continue
        if isinstance(v, (int, float)):
            out[k] = float(v)
    return out


def run_context(scenario) -> RunContext:
    """The RunContext of ``scenario`` (a Scenario, a RunContext, or None for none)."""
    if scenario is None or isinstance(scenario, RunContext):
        return scenario or RunContext()
    facts: dict[str, Any] = dict(physics_dt_s=float(scenario.physics_dt), requested_duration_s=float(scenario.duration),
                                 seed=int(scenario.seed), integrator=str(scenario.integrator),
                                 plant=str(getattr(scenario.plant, "name", "")))
    nominal, hydraulics, limits, gains = {}, {}, {}, {}
    circuit = getattr(scenario, "hydraulics", None)
    ideal = circuit is None or bool(getattr(circuit, "ideal", True))
    for j in scenario.joints:
        facts[f"{j.name}.control_dt_s"] = float(j.control_dt)
        facts[f"{j.name}.actuator"] = str(getattr(j.actuator, "kind", ""))
        if j.faults:
            facts[f"{j.name}.faults"] = [f"{f.kind}" for f in j.faults]
        try:
            if j.nominal_plant is not None:
                nominal[j.name] = j.nominal_plant
        except AttributeError:
            pass
        g = _numbers(j.gains)
        g.update({f"observer.{k}": v for k, v in _numbers(j.observer_gains).items()})
        if g:
            gains[j.name] = g
        params = getattr(j.actuator, "params", None)
        if isinstance(params, Mapping) and "hydraulics" in params:
            hp = params["hydraulics"]
            hydraulics[j.name] = hp
            lim = {"cavitation": float(hp.cavitation_pressure - hp.atmospheric_pressure)}
            if ideal:
                lim["supply"] = float(hp.supply_pressure)
            else:
                lim["relief"] = float(circuit.relief_cracking_pressure)
            limits[j.name] = lim
    if not ideal:
        lim = {"relief": float(circuit.relief_cracking_pressure)}
        if getattr(circuit, "pump", "") == "compensated":
            lim["compensator"] = float(circuit.compensator_pressure)
        limits["circuit"] = lim
    return RunContext(facts, nominal, hydraulics, limits, gains)
