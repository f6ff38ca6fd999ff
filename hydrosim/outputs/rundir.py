"""Run outputs, each a pure function of the Trace: metrics.json, trace.parquet, recording.rrd.

A run directory is written whole or not at all: everything goes into a fresh temporary directory
beside the target, which then replaces the target by renames (an older run of the same name is moved
aside first and deleted only once the new one is in place).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from hydrosim.core.scenario import Scenario
from hydrosim.outputs.metrics import joint_metrics
from hydrosim.outputs.parquet import read_parquet, trace_table, write_parquet  # noqa: F401  (re-exported)
from hydrosim.outputs.trace import Trace


def run_metrics(scenario: Scenario, trace: Trace, wall_time_s: float) -> dict:
    """The metrics.json document of a run (see README, "Outputs")."""
    joints = {}
    for j in scenario.joints:
        entry = {"controller": trace.controllers.get(j.name, j.controller)}
        if len(trace) >= 2:
            step = j.reference.step_info()
            entry.update(joint_metrics(trace.t, trace.col(j.name, "q"), trace.col(j.name, "ref"),
                                       trace.col(j.name, "u"), step=step))
            entry.update(observer_metrics(trace, j.name, j.nominal_plant))
        if j.name in trace.events:
            entry["actuator_events"] = dict(trace.events[j.name])
        if getattr(j, "faults", ()):
            entry["faults"] = [fault_summary(f, i, trace, j.name) for i, f in enumerate(j.faults)]
        joints[j.name] = entry
    doc = {
        "scenario": scenario.name,
        "status": trace.status,
        "duration": float(trace.t[-1] + (trace.t[1] - trace.t[0]) if len(trace) >= 2 else 0.0),
        "requested_duration": scenario.duration,
        "wall_time_s": float(wall_time_s),
        "samples": len(trace),
        "joints": joints,
        "warnings": list(trace.warnings),
    }
    if trace.message:
        doc["message"] = trace.message
    return _finite(doc)


def fault_summary(fault, index: int, trace: Trace, joint: str) -> dict:
    """A fault of the scenario and the time it was active in the run (s), from its trace column."""
    out = fault.to_dict()
    col = trace.columns.get(f"{joint}/fault_{index}_{fault.kind}")
    if col is not None and len(trace) >= 2:
        dt = float(trace.t[1] - trace.t[0])
        active = np.nonzero(col != 0.0)[0]
        out["active_s"] = float(len(active) * dt)
        out["first_active_t"] = float(trace.t[active[0]]) if len(active) else None
    return out


def true_perturbation(trace: Trace, joint: str, J: float, B: float) -> np.ndarray:
    """The lumped perturbation torque an observer of nominal plant (J, B) estimates, N m.

    D_true = J*th'' + B*th' - u: everything in the nominal model's torque balance that the commanded
    torque u does not explain (external disturbance, gravity, coupling, model mismatch, actuator
    dynamics and limits). th'' is MuJoCo's acceleration in the step that starts at each sample.
    """
    return J * trace.col(joint, "qdd") + B * trace.col(joint, "qd") - trace.col(joint, "u")


def observer_metrics(trace: Trace, joint: str, nominal: tuple[float, float] | None) -> dict:
    """Perturbation-estimate and boundary-layer metrics of a joint whose law has an observer.

    ``perturbation``: {"estimate": the signal used (``D_hat`` or ``obs_D_hat``), "D_true_rms" and
    "D_hat_rms_error" (RMS of D_hat - D_true, see :func:`true_perturbation`), N m}. ``ctrl_in_layer`` /
    ``obs_in_layer``: the fraction of samples inside the controller's / observer's boundary layer.
    """
    signals = set(trace.signals(joint))
    out: dict = {}
    for name in ("ctrl_in_layer", "obs_in_layer"):
        if name in signals:
            out[f"{name}_fraction"] = float(np.mean(trace.col(joint, name)))
    estimate = next((s for s in ("D_hat", "obs_D_hat") if s in signals), None)
    if estimate is not None and nominal is not None:
        d_true = true_perturbation(trace, joint, *nominal)
        err = trace.col(joint, estimate) - d_true
        out["perturbation"] = {"estimate": estimate, "J": nominal[0], "B": nominal[1],
                               "D_true_rms": float(np.sqrt(np.mean(d_true**2))),
                               "D_hat_rms_error": float(np.sqrt(np.mean(err**2)))}
    return out


def finite_json(obj):
    """``obj`` with non-finite floats replaced by None, so that the JSON is standard."""
    if isinstance(obj, dict):
        return {k: finite_json(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [finite_json(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


_finite = finite_json


@contextlib.contextmanager
def atomic_directory(target: str | Path):
    """Yield a fresh temporary directory beside ``target``; on success it replaces ``target`` whole, on
    any exception it is removed and ``target`` is left as it was."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent))
    os.chmod(tmp, 0o755)  # mkdtemp makes it private; an output directory is an ordinary one
    try:
        yield tmp
        _replace_dir(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def write_json(path: str | Path, doc: dict) -> None:
    Path(path).write_text(json.dumps(finite_json(doc), indent=2, allow_nan=False) + "\n", encoding="utf-8")


def write_run_files(directory: Path, scenario: Scenario, trace: Trace, metrics: dict, *, record: bool) -> None:
    """scenario.toml, trace.parquet, (recording.rrd) and metrics.json into an existing ``directory``, in this
    process, from the final trace (the one way a run directory is written: see :func:`write_run`)."""
    (directory / "scenario.toml").write_text(scenario.document, encoding="utf-8")
    write_parquet(trace, directory / "trace.parquet")
    if record:
        from hydrosim.outputs.recording import write_recording  # imports Rerun (~0.45 s): only when recording

        metrics = dict(metrics, recording_id=write_recording(directory / "recording.rrd", trace))
    write_json(directory / "metrics.json", metrics)


def write_run(run_dir: str | Path, scenario: Scenario, trace: Trace, metrics: dict, *, record: bool = True) -> Path:
    """Write scenario.toml, metrics.json, trace.parquet (and recording.rrd) into ``run_dir`` atomically.

    Everything goes into a fresh temporary directory beside ``run_dir`` (:func:`atomic_directory`), which
    replaces ``run_dir`` whole once complete; on any exception, including a KeyboardInterrupt while writing,
    the temporary directory is removed and ``run_dir`` is left as it was.
    """
    with atomic_directory(run_dir) as tmp:
        write_run_files(tmp, scenario, trace, metrics, record=record)
    return Path(run_dir)


def _replace_dir(new: Path, target: Path) -> None:
    old = None
    if target.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".old", dir=target.parent))
        os.rmdir(old)
        os.replace(target, old)
    try:
        os.replace(new, target)
    except BaseException:
        if old is not None:
            os.replace(old, target)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
