"""Run outputs, each a pure function of the Trace: metrics.json, trace.parquet, recording.rrd.

A run directory is written whole or not at all: everything goes into a fresh temporary directory
beside the target, which then replaces the target by renames (an older run of the same name is moved
aside first and deleted only once the new one is in place).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .metrics import joint_metrics
from .scenario import Scenario
from .trace import Trace


def run_metrics(scenario: Scenario, trace: Trace, wall_time_s: float) -> dict:
    """The metrics.json document of a run (see README, "Outputs")."""
    joints = {}
    for j in scenario.joints:
        entry = {"controller": trace.controllers.get(j.name, j.controller)}
        if len(trace) >= 2:
            step = j.reference.step_info()
            entry.update(joint_metrics(trace.t, trace.col(j.name, "q"), trace.col(j.name, "ref"),
                                       trace.col(j.name, "u"), step=step))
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


def _finite(obj):
    """Replace non-finite floats by None so that the JSON is standard."""
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_finite(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def trace_table(trace: Trace) -> pa.Table:
    """The trace as an Arrow table: column ``t`` (s) then ``<joint>/<signal>``."""
    arrays = {"t": pa.array(trace.t, pa.float64())}
    for name, col in trace.columns.items():
        arrays[name] = pa.array(np.asarray(col, dtype=np.float64), pa.float64())
    meta = {b"scenario": trace.scenario.encode(), b"status": trace.status.encode(),
            b"controllers": json.dumps(trace.controllers).encode()}
    return pa.table(arrays).replace_schema_metadata(meta)


def write_parquet(trace: Trace, path: str | Path) -> None:
    pq.write_table(trace_table(trace), str(path))


def read_parquet(path: str | Path) -> dict[str, np.ndarray]:
    """A trace.parquet read back as ``{column: numpy array}``."""
    table = pq.read_table(str(path))
    return {name: table.column(name).to_numpy() for name in table.column_names}


def write_run(run_dir: str | Path, scenario: Scenario, trace: Trace, metrics: dict, *, record: bool = True) -> Path:
    """Write scenario.toml, metrics.json, trace.parquet (and recording.rrd) into ``run_dir`` atomically."""
    from .recording import write_recording

    run_dir = Path(run_dir)
    run_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{run_dir.name}.", suffix=".tmp", dir=run_dir.parent))
    os.chmod(tmp, 0o755)  # mkdtemp makes it private; a run directory is an ordinary one
    try:
        (tmp / "scenario.toml").write_text(scenario.document, encoding="utf-8")
        write_parquet(trace, tmp / "trace.parquet")
        if record:
            metrics = dict(metrics, recording_id=write_recording(tmp / "recording.rrd", trace))
        (tmp / "metrics.json").write_text(json.dumps(metrics, indent=2, allow_nan=False) + "\n", encoding="utf-8")
        _replace_dir(tmp, run_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return run_dir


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
