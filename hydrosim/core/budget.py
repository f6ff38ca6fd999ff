"""How big a run may be, decided at load: its physics steps, the memory its arrays will take and its hydraulic
sub-steps (docs/reliability.md says why each bound is there; the messages name the key that sets the size).
"""

from __future__ import annotations

import math

from hydrosim.core.rows import BODY_POSE, LANE_BASE, PHYS_BASE, REF_ROWS
from hydrosim.errors import InputError

MAX_STEPS = 5e7  # (the messages say 5e7)
MAX_RUN_BYTES = 2 << 30
MAX_SUBSTEPS = 2e8  # hydraulic valve sub-steps of a run, all valves (the messages say 2e8)


def run_footprint(joints, duration: float, physics_dt: float, n_bodies: int) -> tuple[int, int]:
    """(physics steps, bytes) a run will hold in memory for its arrays (the trace, references, disturbances,
    noise), counted from the scenario's joints with the pipeline's row layouts (:mod:`hydrosim.core.rows`), the
    laws' and actuator kinds' signals and the faults' columns, before anything is built (an estimate:
    :func:`hydrosim.core.program.footprint` is exact for a built run; the outputs then need about as much again)."""
    from controllers.law_layouts import SPO_SIGNALS
    from hydrosim.core.actuators.base import declaration
    from hydrosim.core.faults import column_names

    base = math.gcd(*(j.steps_per_sample for j in joints))
    n_rows = max(1, int(round(duration / (base * physics_dt))))
    n_steps = n_rows * base
    nj = len(joints)
    lane = max(len(LANE_BASE) + len(j.controller_cls.signal_names)
               + (len(SPO_SIGNALS) if j.observer_gains is not None else 0) + len(column_names(j.faults))
               for j in joints)
    phys = max(len(PHYS_BASE) + len(declaration(j.actuator.kind).signals or ()) for j in joints)
    per_row = nj * (lane + phys + len(REF_ROWS) + 2) + len(BODY_POSE) * n_bodies  # + its noise and fault draws
    varying = any(j.disturbance.kind != "constant" for j in joints)
    return n_steps, 8 * (n_rows * per_row + (n_steps * nj if varying else 0))


def check_footprint(joints, duration, physics_dt, plant, source, circuit=None) -> None:
    """The run's physics steps (:data:`MAX_STEPS`), its arrays' memory (:data:`MAX_RUN_BYTES`) and its hydraulic
    sub-steps (:func:`check_substeps`) within their bounds, else the InputError naming the key to change."""
    if not joints:
        return
    steps, nbytes = run_footprint(joints, duration, physics_dt, len(plant.joints) + 1)
    if steps > MAX_STEPS:
        raise InputError(source, "duration", f"expected at most 5e7 physics steps, got {steps:.3g}")
    if nbytes > MAX_RUN_BYTES:
        raise InputError(source, "duration", f"the run would hold {nbytes / 2**30:.3g} GiB of arrays in memory "
                                             f"(at most {MAX_RUN_BYTES / 2**30:g} GiB): shorten the duration or "
                                             "lengthen physics_dt")
    check_substeps(joints, steps, physics_dt, source, circuit)


def power_unit_substeps(circuit, valve_counts, physics_dt: float) -> int:
    """The sub-steps of a physics step on a power unit: every valve and the circuit step together at the finest
    of the circuit's ``max_substep`` and the valves' own counts (``hydrosim.core.simulation``'s circuit set-up)."""
    return max([math.ceil(physics_dt / circuit.max_substep - 1e-9), *valve_counts])


def check_substeps(joints, steps: int, physics_dt: float, source: str, circuit=None) -> None:
    """The hydraulic sub-steps over the run (:func:`~hydrosim.core.hydraulics.substep_count` per physics step,
    every valve; on a power unit, :func:`power_unit_substeps` for every valve and the circuit): at most
    :data:`MAX_SUBSTEPS`, the key that sets the count named."""
    from hydrosim.core.hydraulics import substep_count

    valves = [(j, j.actuator.params["hydraulics"]) for j in joints if j.actuator.kind == "servo_valve"]
    counts = [(j, p, substep_count(p, physics_dt)) for j, p in valves]
    if circuit is not None and not circuit.ideal and counts:
        n = power_unit_substeps(circuit, [c for _, _, c in counts], physics_dt)
        total = n * (len(counts) + 1) * steps
        if total > MAX_SUBSTEPS and n > max(c for _, _, c in counts):  # the circuit's max_substep sets it
            raise InputError(source, "hydraulics.max_substep",
                             f"expected at most 2e8 hydraulic sub-steps over the run, got {float(total):.3g} ({n:.3g} "
                             f"per physics step of {physics_dt:g} s for the circuit and each of {len(counts)} "
                             f"valve(s): max_substep = {circuit.max_substep:g} s); shorten the run or relax it")
        counts = [(j, p, n) for j, p, _ in counts]
    total = sum(n for _, _, n in counts) * steps
    if total <= MAX_SUBSTEPS:
        return
    j, p, n = max(counts, key=lambda c: c[2])
    given = j.actuator.params["values"]
    if p.max_substep * n <= physics_dt * (1 + 1e-9):  # the sub-step is max_substep's
        key = "max_substep"
    else:  # the stability bound 2/lambda_max: stiff oil
        key = next((k for k in ("bulk_modulus", "dead_volume_a", "dead_volume_b", "transition_pressure", "bleed",
                                "internal_leakage", "external_leakage", "rated_flow") if k in given), "bulk_modulus")
    raise InputError(source, f"joints.{j.name}.actuator.{key}",
                     f"expected at most 2e8 hydraulic sub-steps over the run, got {float(total):.3g} ({n:.3g} per "
                     f"physics step of {physics_dt:g} s on {j.name}: max_substep = {p.max_substep:g} s"
                     + ("" if key == "max_substep" else f", {key} = {getattr(p, key):g}")
                     + f"); shorten the run or relax {key}")
