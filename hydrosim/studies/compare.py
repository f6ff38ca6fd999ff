"""Run one scenario once per controller on one joint, and overlay the runs in one recording.

Each controller gets the joint's gains for it: the joint's ``gains`` if it is the scenario's
controller, else its ``gains_for.<controller>`` table, else that controller's defaults (design rules
may fill in the rest, e.g. from ``lam``). With ``matched``, each PD law (``pdsmc``, ``pdsmcspo``) is
also run as its matched conventional equivalent: SMC(K'/kd, kp/kd, eps_c/kd) (docs/paper.md),
labelled ``<smc law>_matched``. Every run keeps its own scenario, trace and metrics. The swap (and the
matched equivalent) is :func:`controller_scenario`, which the sweeps' cases use too.

The output directory (written whole or not at all) holds ``compare.json`` (the metrics by label),
``recording.rrd`` (one recording: each run under ``/<label>/...``, the same entity paths as a single
run's ``/run/...``; the compared joint's tab first), ``identical_runs`` in compare.json (pairs of labels whose
columns are bit-identical, also a row of :func:`metrics_table` and an event in the recording; the later run is
referenced in the recording, not written again), ``indistinguishable_runs`` (pairs whose outputs differ by at most
:data:`hydrosim.outputs.layout.INDISTINGUISHABLE_REL` of their magnitude, with the largest difference; also a row
of :func:`metrics_table`, an event and a property), and a folder per label with ``scenario.toml``,
``metrics.json`` and ``trace.parquet``. A name given twice in ``controllers`` is an input error (the runs would
share a label).
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from hydrosim.api import RunResult, run_scenario
from hydrosim.core.overrides import apply_controller_swaps, set_path
from hydrosim.core.scenario import Scenario, from_dict
from hydrosim.core.validate import check_choice
from hydrosim.errors import InputError
from hydrosim.interrupts import Interrupted, deferred_signals
from hydrosim.outputs.layout import INDISTINGUISHABLE_REL, close_text, identical_runs, indistinguishable_runs
from hydrosim.outputs.rundir import write_json, write_run_files, write_whole

MATCHED = {"pdsmc": "smc", "pdsmcspo": "smcspo"}


def matched_gains(gains) -> dict:
    """The explicit gains table of the matched conventional equivalent of a PD design."""
    values = dataclasses.asdict(gains.matched())
    values.pop("lam", None)  # every gain is explicit: nothing left for a design rule
    return {k: v for k, v in values.items() if v is not None}


def compare_scenarios(scenario: Scenario, joint: str, controllers: list[str], matched: bool = False
                      ) -> dict[str, Scenario]:
    """label -> the scenario of each run."""
    check_choice(joint, scenario.joint_names, "--joint", scenario.source, "joint")
    if not controllers:
        raise InputError("--controllers", "", "expected at least one controller name")
    twice = sorted({name for name in controllers if list(controllers).count(name) > 1})
    if twice:
        raise InputError("--controllers", ",".join(controllers),
                         f"expected each controller once (given more than once: {', '.join(twice)}); a run is "
                         "labelled by its controller")
    runs: dict[str, Scenario] = {}
    doc, source, joints = scenario.given(), scenario.source, scenario.plant.joints
    for name in controllers:
        runs[name] = controller_scenario(doc, joint, name, source, joints, allow_code=scenario.allow_code)
        if matched and name in MATCHED:
            runs[f"{MATCHED[name]}_matched"] = controller_scenario(doc, joint, name, source, joints, matched=True,
                                                                   allow_code=scenario.allow_code)
    return runs


def controller_scenario(doc: Mapping[str, Any], joint: str, controller: str, source: str, joints,
                        overrides: Mapping[str, Any] | Iterable[tuple[str, Any]] = (), *, matched: bool = False,
                        allow_code: bool = False) -> Scenario:
    """The scenario of the document ``doc`` (as given, not changed) with ``joint`` running ``controller``: the
    one place a controller and its gains are swapped in (:func:`compare_scenarios`, the sweeps' cases).

    The joint's gains become the controller's: its own ``gains`` if it is the document's controller, else its
    ``gains_for.<controller>`` table, else the controller's defaults (:func:`apply_controller_swaps`, which
    keeps the gains swapped out under ``gains_for``). Then the ``overrides`` apply (key path -> value, in
    order), a ``joints.<joint>.gains_for.<controller>.*`` key read as ``joints.<joint>.gains.*`` (this
    controller's gains, in its own run). With ``matched``, ``controller`` is a PD law (:data:`MATCHED`) and the
    scenario returned runs its matched conventional equivalent: that PD design (overrides included) swapped to
    ``MATCHED[controller]`` with the explicit gains :func:`matched_gains` of the design, so that it gives the PD
    run's torques. ``allow_code``: as for :func:`hydrosim.core.scenario.from_dict`.
    """
    doc = copy.deepcopy(dict(doc))
    apply_controller_swaps(doc, {joint: controller}, source, joints)
    own = f"joints.{joint}.gains_for.{controller}."
    for key, value in overrides.items() if isinstance(overrides, Mapping) else overrides:
        if key.startswith(own):  # this controller's gains, in its own run
            key = f"joints.{joint}.gains.{key[len(own):]}"
        set_path(doc, key, value, source)
    design = from_dict(doc, source, allow_code=allow_code)
    if not matched:
        return design
    swapped = design.replace(controllers={joint: MATCHED[controller]})
    return swapped.replace(overrides={f"joints.{joint}.gains": matched_gains(design.joint(joint).gains)})


def compare(scenario: Scenario, joint: str, controllers: list[str], *, matched: bool = False,
            out: str | Path | None = None, record: bool = True, progress: Any = None) -> dict[str, RunResult]:
    """Run every controller (and matched equivalent) and write the comparison to ``out``.

    A stop signal (Ctrl-C, SIGTERM, SIGHUP) ends the comparison at the run it stops: the runs done so far
    (the stopped one ``partial``, if it has rows) are returned and written; :func:`interrupted` tells.
    ``progress``: told the simulated time of each run as it goes (as for :func:`hydrosim.api.run_scenario`)."""
    runs = compare_scenarios(scenario, joint, controllers, matched)
    results = Comparison()
    try:
        # a stop signal outside a run's loop is held until the next loop (which it stops at once) or the end
        with deferred_signals():
            for label, sc in runs.items():
                r = run_scenario(sc, progress=progress)
                if r.interrupt is not None:  # a stop signal: the runs done so far are the comparison's outputs
                    results.interrupt = r.interrupt
                    if len(r.trace):
                        results[label] = r
                    break
                results[label] = r
            if out is not None and results:
                write_whole(out, lambda tmp: _write_compare(tmp, scenario, joint, results, record))
    except Interrupted as exc:  # held while the last run finished or the outputs were written: they are complete
        results.interrupt = exc
    return results


class Comparison(dict):
    """label -> RunResult of a comparison; ``interrupt``: the stop signal that ended it early, or None."""

    interrupt: BaseException | None = None


def interrupted(results: Mapping[str, RunResult]) -> BaseException | None:
    """The stop signal that ended a comparison (:class:`hydrosim.interrupts.Interrupted`), or None."""
    return getattr(results, "interrupt", None)


def _write_compare(tmp: Path, scenario: Scenario, joint: str, results: dict[str, RunResult], record: bool) -> None:
    """compare.json, recording.rrd and a folder per label into the directory ``tmp``."""
    from hydrosim.outputs.recording import write_recording

    doc = {"scenario": scenario.name, "joint": joint, "runs": {}}
    for label, r in results.items():
        (tmp / label).mkdir()
        write_run_files(tmp / label, r.scenario, r.trace, r.metrics, record=False)
        doc["runs"][label] = r.metrics
    traces = {label: r.trace for label, r in results.items()}
    doc["identical_runs"] = [list(pair) for pair in identical_runs(traces)]
    doc["indistinguishable_runs"] = [
        {"runs": [a, b], "largest_relative_difference": rel, "column": col, "largest_difference": diff,
         "tolerance": INDISTINGUISHABLE_REL} for a, b, rel, col, diff in indistinguishable_runs(traces)]
    if record:
        doc["recording_id"] = write_recording(tmp / "recording.rrd", traces, focus=joint,
                                              scenarios={label: r.scenario for label, r in results.items()})
    write_json(tmp / "compare.json", doc)


def metrics_table(results: dict[str, RunResult], joint: str) -> list[tuple[str, ...]]:
    """Rows (metric, value per label) of the joint's metrics side by side, as strings."""
    labels = list(results)
    keys = ["rms_error", "max_abs_error", "iae", "steady_state_error", "overshoot_pct", "rise_time_s",
            "settling_time_s", "u_rms", "u_peak", "u_total_variation_per_s", "ctrl_in_layer_fraction"]
    rows = [("metric", *labels)]
    for key in keys:
        values = [results[label].metrics["joints"][joint].get(key) for label in labels]
        if all(v is None for v in values) and key == "ctrl_in_layer_fraction":
            continue
        rows.append((key, *("-" if v is None else f"{v:.4g}" for v in values)))
    pert = [results[label].metrics["joints"][joint].get("perturbation") for label in labels]
    if any(p is not None for p in pert):
        rows.append(("D_hat_rms_error", *("-" if p is None else f"{p['D_hat_rms_error']:.4g}" for p in pert)))
    rows.append(("status", *(results[label].trace.status for label in labels)))
    twins = identical_runs({label: r.trace for label, r in results.items()})
    if twins:  # bit-identical runs draw one line in the recording: say so
        same = {label: [a if b == label else b for a, b in twins if label in (a, b)] for label in labels}
        rows.append(("identical_to", *(",".join(same[label]) or "-" for label in labels)))
    close = indistinguishable_runs({label: r.trace for label, r in results.items()})
    if close:  # not bit-identical, but the arm did the same: the metrics cannot tell them apart either
        near = {label: [a if b == label else b for a, b, *_ in close if label in (a, b)] for label in labels}
        rows.append((f"indistinguishable (<= {INDISTINGUISHABLE_REL:g})",
                     *(",".join(near[label]) or "-" for label in labels)))
    return rows


def closeness_lines(results: dict[str, RunResult]) -> list[str]:
    """One line per pair of indistinguishable runs, with their largest difference (for the terminal)."""
    return [f"{b} is indistinguishable from {a}: {close_text(rel, col, diff)} (tolerance {INDISTINGUISHABLE_REL:g})"
            for a, b, rel, col, diff in indistinguishable_runs({k: r.trace for k, r in results.items()})]

