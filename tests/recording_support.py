"""Shared by the recording tests (tests/test_recording*.py): a synthetic two-joint Trace and readers of the
.rrd files and blueprints they write."""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import rerun.blueprint as rrb
from rerun.chunk import RrdReader

from hydrosim.core.trace import GeomSpec, Trace

RERUN_CLI = Path(sys.executable).with_name("rerun")
SIGNALS = ("q", "qd", "ref", "ref_d", "ref_dd", "error", "u", "applied", "disturbance", "y")
SQ = np.sqrt(0.5)


# ------------------------------------------------------------------------------------------ fixtures
def make_trace(n: int = 200, phase: float = 0.0, controller_signals: dict | None = None) -> Trace:
    """2 joints, n samples at dt = 1 ms, 2 moving bodies with a box, a capsule and more geoms."""
    t = np.arange(n) * 1e-3
    if controller_signals is None:
        controller_signals = {"elbow": ("s", "saturated")}
    columns = {}
    for j, joint in enumerate(("shoulder", "elbow")):
        for k, sig in enumerate(SIGNALS):
            columns[f"{joint}/{sig}"] = np.sin(2 * np.pi * (k + 1) * t + phase + j) * (j + 1) + 0.1 * k
        for sig in controller_signals.get(joint, ()):
            if sig == "saturated":
                columns[f"{joint}/{sig}"] = (np.cos(40 * t + phase) > 0).astype(float)
            else:
                columns[f"{joint}/{sig}"] = np.cos(7 * t + phase) * 3.0
    theta = 3.0 * t + phase  # link1 rotates about z, link2 about x
    body_pos = np.zeros((n, 2, 3))
    body_pos[:, 0] = np.c_[np.cos(theta), np.sin(theta), np.full(n, 0.5)]
    body_pos[:, 1] = np.c_[2 * np.cos(theta), 2 * np.sin(theta), 0.5 + 0.1 * np.sin(5 * t)]
    body_quat = np.zeros((n, 2, 4))
    body_quat[:, 0] = np.c_[np.cos(theta / 2), np.zeros(n), np.zeros(n), np.sin(theta / 2)]
    body_quat[:, 1] = np.c_[np.cos(theta / 3), np.sin(theta / 3), np.zeros(n), np.zeros(n)]
    geometry = (
        GeomSpec("floor", "world", "plane", (0.0, 0.0, 0.1), (0, 0, 0), (1, 0, 0, 0), (0.5, 0.5, 0.5, 1)),
        GeomSpec("link1_box", "link1", "box", (0.5, 0.05, 0.04), (0.5, 0, 0), (1, 0, 0, 0), (1, 0, 0, 1)),
        GeomSpec("", "link2", "capsule", (0.03, 0.4, 0.0), (0.4, 0, 0), (SQ, 0, SQ, 0), (0, 1, 0, 0.5)),
        GeomSpec("piston", "link2", "cylinder", (0.02, 0.1, 0.0), (0, 0, 0.1), (1, 0, 0, 0), (0, 0, 1, 1)),
        GeomSpec("tip", "link2", "sphere", (0.05, 0.0, 0.0), (0.8, 0, 0), (1, 0, 0, 0), (1, 1, 0, 1)),
        GeomSpec("bulb", "link1", "ellipsoid", (0.1, 0.2, 0.3), (0, 0, 0), (1, 0, 0, 0), (1, 0, 1, 1)),
    )
    return Trace(
        scenario="synthetic",
        t=t,
        columns=columns,
        joints=("shoulder", "elbow"),
        controllers={"shoulder": "pid", "elbow": "smcspo"},
        body_names=("link1", "link2"),
        body_pos=body_pos,
        body_quat=body_quat,
        geometry=geometry,
    )



# ------------------------------------------------------------------------------------- read helpers
def rrd_reader(path) -> RrdReader:
    with warnings.catch_warnings():  # a file streamed by `rerun --save` has no footer
        warnings.simplefilter("ignore")
        return RrdReader(path)


def rrd_batches(path, entity: str, component: str, *, static: bool | None = False) -> list[pa.RecordBatch]:
    out = []
    for ch in rrd_reader(path).stream().filter(content=entity, components=component, is_static=static):
        batch = ch.to_record_batch()
        if component in batch.schema.names and batch.num_rows:
            out.append(batch)
    return out


def read_temporal(path, entity: str, component: str, width: int | None = None):
    """(times in int64 ns, values) of one component of one entity, all chunks, sorted by time."""
    batches = rrd_batches(path, entity, component)
    assert batches, f"no {component} on {entity}"
    times = np.concatenate([b.column("sim_time").cast(pa.int64()).to_numpy() for b in batches])
    vals = []
    for b in batches:
        col = b.column(component)
        if width is None:
            width_rows = {len(x) for x in col.to_pylist()}
            assert len(width_rows) == 1, "the same number of instances per row"
        flat = pc.list_flatten(col)
        if width is not None:
            flat = pc.list_flatten(flat)
        vals.append(flat.to_numpy(zero_copy_only=False))
    values = np.concatenate(vals)
    if width is not None:
        values = values.reshape(-1, width)
    else:
        values = values.reshape(len(times), -1)
    order = np.argsort(times, kind="stable")
    return times[order], values[order]


def read_static(path, entity: str, component: str) -> list:
    batches = rrd_batches(path, entity, component, static=True)
    assert batches, f"no static {component} on {entity}"
    return batches[-1].column(component).to_pylist()[-1]


def entity_paths(path) -> set[str]:
    return {ch.entity_path for ch in rrd_reader(path).stream()}


def blueprint_strings(path) -> set[str]:
    """Every string value stored in the file's blueprint store(s)."""
    reader = rrd_reader(path)
    out: set[str] = set()

    for store in reader.blueprints():
        for ch in reader.stream(store=store):
            batch = ch.to_record_batch()
            for field, col in zip(batch.schema, batch.columns, strict=True):
                if "string" in str(field.type) or "utf8" in str(field.type):
                    out.update(str(x) for x in pc.list_flatten(col).to_pylist() if x is not None)
    return out


def rrd_verify(path) -> subprocess.CompletedProcess:
    return subprocess.run([str(RERUN_CLI), "rrd", "verify", str(path)], capture_output=True, text=True)


def rotate(q_wxyz, v):
    w, x, y, z = q_wxyz
    u = np.array([x, y, z])
    return v + 2 * np.cross(u, np.cross(u, v) + w * np.asarray(v))


def full_rows(path, entity, n_rows: int):
    """(names, (n, k) values) of a plot entity, its thinned rows filled back in (each dropped row repeats the kept
    row before it: the rows dropped lie inside runs of equal rows)."""
    times, values = read_temporal(path, entity, "Scalars:scalars")
    index = np.rint(times / 1e6).astype(int)  # 1 ms samples
    out = values[np.searchsorted(index, np.arange(n_rows), side="right") - 1]
    np.testing.assert_array_equal(out[index], values)
    return read_static(path, entity, "SeriesLines:names"), out




def properties(path) -> dict:
    out = {}
    for ch in rrd_reader(path).stream():
        if ch.entity_path.startswith("/__properties/"):
            name = ch.entity_path[len("/__properties/"):].replace("\\", "")
            out[name] = {k: v for k, v in ch.to_record_batch().to_pylist()[-1].items() if k != "rerun.controls.RowId"}
    return out


def views_in(container) -> dict[str, object]:
    out = {}
    for item in container.contents:
        if isinstance(item, rrb.View):
            out[str(item.name)] = item
        else:
            out.update(views_in(item))
    return out
