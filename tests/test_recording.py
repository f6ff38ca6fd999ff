"""Tests of hydrosim.outputs.recording: write .rrd files from synthetic Traces and read them back."""

from __future__ import annotations

import dataclasses
import os
import shutil
import subprocess
import sys
import time
import uuid
import warnings
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pytest
import rerun as rr
import rerun.blueprint as rrb
from rerun.chunk import RrdReader
from tests_support import rerun_server

from hydrosim.outputs import recording
from hydrosim.outputs.recording import LiveViewer, blueprint, log_trace, sim_time_ns, write_recording
from hydrosim.outputs.trace import GeomSpec, Trace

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


@pytest.fixture
def trace() -> Trace:
    return make_trace()


# ------------------------------------------------------------------------------------- read helpers
def _reader(path) -> RrdReader:
    with warnings.catch_warnings():  # a file streamed by `rerun --save` has no footer
        warnings.simplefilter("ignore")
        return RrdReader(path)


def _batches(path, entity: str, component: str, *, static: bool | None = False) -> list[pa.RecordBatch]:
    out = []
    for ch in _reader(path).stream().filter(content=entity, components=component, is_static=static):
        batch = ch.to_record_batch()
        if component in batch.schema.names and batch.num_rows:
            out.append(batch)
    return out


def read_temporal(path, entity: str, component: str, width: int | None = None):
    """(times in int64 ns, values) of one component of one entity, all chunks, sorted by time."""
    batches = _batches(path, entity, component)
    assert batches, f"no {component} on {entity}"
    times = np.concatenate([b.column("sim_time").cast(pa.int64()).to_numpy() for b in batches])
    vals = []
    for b in batches:
        col = b.column(component)
        assert all(len(x) == 1 for x in col.to_pylist()), "one instance per row"
        flat = pc.list_flatten(col)
        if width is not None:
            flat = pc.list_flatten(flat)
        vals.append(flat.to_numpy(zero_copy_only=False))
    values = np.concatenate(vals)
    if width is not None:
        values = values.reshape(-1, width)
    order = np.argsort(times, kind="stable")
    return times[order], values[order]


def read_static(path, entity: str, component: str) -> list:
    batches = _batches(path, entity, component, static=True)
    assert batches, f"no static {component} on {entity}"
    return batches[-1].column(component).to_pylist()[-1]


def entity_paths(path) -> set[str]:
    return {ch.entity_path for ch in _reader(path).stream()}


def blueprint_strings(path) -> set[str]:
    """Every string value stored in the file's blueprint store(s)."""
    reader = _reader(path)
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


# ---------------------------------------------------------------------------------------- scalars
def test_every_column_round_trips_exactly(tmp_path, trace):
    path = tmp_path / "run.rrd"
    write_recording(path, trace)
    expected_ns = sim_time_ns(trace.t)
    for name, col in trace.columns.items():
        joint, sig = name.split("/")
        times, values = read_temporal(path, f"/joints/{joint}/{sig}", "Scalars:scalars")
        assert values.dtype == np.float64
        np.testing.assert_array_equal(values, col)
        np.testing.assert_array_equal(times, expected_ns)
    q_times, q = read_temporal(path, "/joints/elbow/q", "Scalars:scalars")
    np.testing.assert_array_equal(q, trace.col("elbow", "q"))
    assert len(_batches(path, "/joints/elbow/q", "Scalars:scalars")) == 1  # one batched chunk


def test_sim_time_is_rounded_to_the_nanosecond(tmp_path):
    # rr.TimeColumn(duration=<float s>) truncates t * 1e9: 1.025 s would become 1,024,999,999 ns (the
    # 1 ms grid has 1262 such samples in 100 s). recording.py rounds to the nearest nanosecond.
    tr = make_trace(n=1100)
    path = tmp_path / "run.rrd"
    write_recording(path, tr)
    times, _ = read_temporal(path, "/joints/shoulder/u", "Scalars:scalars")
    np.testing.assert_array_equal(times, np.arange(len(tr)) * 1_000_000)
    assert times[1025] == 1_025_000_000


def test_series_are_named_by_signal(tmp_path, trace):
    path = tmp_path / "run.rrd"
    write_recording(path, trace)
    assert read_static(path, "/joints/elbow/q", "SeriesLines:names") == ["q"]
    assert read_static(path, "/joints/elbow/s", "SeriesLines:names") == ["s"]


# -------------------------------------------------------------------------------- files and ids
def test_two_recordings_have_fresh_ids_verify_and_store_a_blueprint(tmp_path, trace):
    ids = []
    for name in ("a.rrd", "b.rrd"):
        path = tmp_path / name
        rid = write_recording(path, trace)
        reader = _reader(path)
        (entry,) = reader.recordings()
        assert entry.recording_id == rid
        assert entry.application_id == "hydrosim"
        assert uuid.UUID(rid).version == 4
        assert reader.blueprints(), "no stored blueprint"
        result = rrd_verify(path)
        assert result.returncode == 0, result.stdout + result.stderr
        ids.append(rid)
    assert ids[0] != ids[1]
    assert sorted(os.listdir(tmp_path)) == ["a.rrd", "b.rrd"]  # no temp files left


def test_application_id_is_used(tmp_path, trace):
    path = tmp_path / "run.rrd"
    write_recording(path, trace, application_id="bench")
    assert _reader(path).recordings()[0].application_id == "bench"


# ---------------------------------------------------------------------------------------- 3D view
def test_body_transforms_equal_the_trace_poses(tmp_path, trace):
    path = tmp_path / "run.rrd"
    write_recording(path, trace)
    for b, body in enumerate(trace.body_names):
        entity = f"/world/arm/{body}"
        times, trans = read_temporal(path, entity, "Transform3D:translation", width=3)
        _, quat = read_temporal(path, entity, "Transform3D:quaternion", width=4)
        np.testing.assert_array_equal(times, sim_time_ns(trace.t))
        np.testing.assert_allclose(trans, trace.body_pos[:, b], atol=1e-6)  # stored as float32
        w, x, y, z = np.moveaxis(trace.body_quat[:, b], -1, 0)
        np.testing.assert_allclose(quat, np.c_[x, y, z, w], atol=1e-6)


def test_known_rotation_is_converted_to_xyzw(tmp_path):
    # 90 degrees about z: MuJoCo (w, x, y, z) = (c, 0, 0, s); Rerun must hold (0, 0, s, c).
    tr = make_trace(n=3)
    quat = np.zeros_like(tr.body_quat)
    quat[:] = [SQ, 0.0, 0.0, SQ]
    tr = dataclasses.replace(tr, body_quat=quat)
    path = tmp_path / "rot.rrd"
    write_recording(path, tr)
    _, q = read_temporal(path, "/world/arm/link1", "Transform3D:quaternion", width=4)
    np.testing.assert_allclose(q, np.tile([0.0, 0.0, SQ, SQ], (3, 1)), atol=1e-7)
    assert q[0, 3] == pytest.approx(SQ) and q[0, 0] == 0.0  # w last


def test_static_geometry_under_its_body(tmp_path, trace):
    path = tmp_path / "run.rrd"
    write_recording(path, trace)
    box = "/world/arm/link1/link1_box"
    np.testing.assert_allclose(read_static(path, box, "Boxes3D:half_sizes"), [[0.5, 0.05, 0.04]], atol=1e-7)
    np.testing.assert_allclose(read_static(path, box, "Boxes3D:centers"), [[0.5, 0, 0]])
    assert read_static(path, box, "Boxes3D:colors") == [0xFF0000FF]
    assert read_static(path, box, "Boxes3D:quaternions") == [[0.0, 0.0, 0.0, 1.0]]

    cap = "/world/arm/link2/geom_2"  # unnamed geom: its index in trace.geometry
    assert read_static(path, cap, "Capsules3D:lengths") == pytest.approx([0.8])
    assert read_static(path, cap, "Capsules3D:radii") == pytest.approx([0.03])
    np.testing.assert_allclose(read_static(path, cap, "Capsules3D:quaternions"), [[0, SQ, 0, SQ]], atol=1e-7)
    # Rerun's capsule starts at its translation and runs along +z: that end is pos - R (0, 0, h).
    base = np.array([0.4, 0, 0]) - rotate((SQ, 0, SQ, 0), np.array([0, 0, 0.4]))
    np.testing.assert_allclose(read_static(path, cap, "Capsules3D:translations"), [base], atol=1e-6)
    np.testing.assert_allclose(base, [0.0, 0.0, 0.0], atol=1e-12)  # rotated to +x, centred at 0.4
    assert read_static(path, cap, "Capsules3D:colors") == [0x00FF0080]

    cyl = "/world/arm/link2/piston"
    assert read_static(path, cyl, "Cylinders3D:lengths") == pytest.approx([0.2])
    assert read_static(path, cyl, "Cylinders3D:radii") == pytest.approx([0.02])
    np.testing.assert_allclose(read_static(path, cyl, "Cylinders3D:centers"), [[0, 0, 0.1]], atol=1e-7)
    np.testing.assert_allclose(read_static(path, "/world/arm/link2/tip", "Ellipsoids3D:half_sizes"),
                               [[0.05] * 3], atol=1e-7)
    np.testing.assert_allclose(read_static(path, "/world/arm/link1/bulb", "Ellipsoids3D:half_sizes"),
                               [[0.1, 0.2, 0.3]], atol=1e-7)
    # The world body's plane is a static flat box with no transform.
    floor = "/world/arm/world/floor"
    assert read_static(path, floor, "Boxes3D:half_sizes")[0][2] == 0.0
    assert not _batches(path, "/world/arm/world", "Transform3D:translation", static=None)


def test_without_static_geometry(tmp_path, trace):
    path = tmp_path / "run.rrd"
    rec = rr.RecordingStream("hydrosim", recording_id=str(uuid.uuid4()))
    rec.save(path)
    log_trace(rec, trace, static_geometry=False)
    rec.disconnect()
    paths = entity_paths(path)
    assert "/world/arm/link1" in paths and "/joints/elbow/q" in paths
    assert "/world/arm/link1/link1_box" not in paths


def test_undrawable_geoms_are_skipped_with_a_warning(tmp_path, trace):
    extra = (
        GeomSpec("base_plate", "base", "box", (1, 1, 1), (0, 0, 0), (1, 0, 0, 0), (1, 1, 1, 1)),  # no pose
        GeomSpec("hull", "link1", "mesh", (1, 1, 1), (0, 0, 0), (1, 0, 0, 0), (1, 1, 1, 1)),
    )
    tr = dataclasses.replace(trace, geometry=trace.geometry + extra)
    path = tmp_path / "run.rrd"
    with pytest.warns(UserWarning, match="base_plate.*hull"):
        write_recording(path, tr)
    paths = entity_paths(path)
    assert "/world/arm/link1/link1_box" in paths
    assert not any(p.endswith(("base_plate", "hull")) for p in paths)


def test_empty_trace_and_escaped_names(tmp_path):
    tr = Trace("empty", t=np.zeros(0), columns={"my joint/x[0]": np.zeros(0)}, joints=("my joint",),
               controllers={})
    path = tmp_path / "empty.rrd"
    write_recording(path, tr)
    assert rrd_verify(path).returncode == 0
    assert recording.joint_entity("my joint", "x[0]") in entity_paths(path)  # series style only


# ---------------------------------------------------------------------------------------- overlay
def test_prefixed_overlay_keeps_each_trace(tmp_path):
    tr1 = make_trace(phase=0.0)
    tr2 = make_trace(phase=1.0, controller_signals={"elbow": ("sigma",)})
    path = tmp_path / "cmp.rrd"
    write_recording(path, {"smcspo": tr1, "pdsmcspo": tr2})
    for prefix, tr in (("smcspo", tr1), ("pdsmcspo", tr2)):
        for name, col in tr.columns.items():
            times, values = read_temporal(path, f"/{prefix}/joints/{name}", "Scalars:scalars")
            np.testing.assert_array_equal(values, col)
            np.testing.assert_array_equal(times, sim_time_ns(tr.t))
        _, trans = read_temporal(path, f"/{prefix}/world/arm/link2", "Transform3D:translation", width=3)
        np.testing.assert_allclose(trans, tr.body_pos[:, 1], atol=1e-6)
        assert read_static(path, f"/{prefix}/joints/elbow/q", "SeriesLines:names") == [f"{prefix}: q"]
    assert not np.array_equal(tr1.col("elbow", "q"), tr2.col("elbow", "q"))
    assert not any(p.startswith("/joints") for p in entity_paths(path))
    # The stored blueprint overlays both prefixes, each with its own controller signals.
    strings = blueprint_strings(path)
    for query in ("+ /smcspo/joints/elbow/q", "+ /pdsmcspo/joints/elbow/q", "+ /smcspo/joints/elbow/s",
                  "+ /pdsmcspo/joints/elbow/sigma", "/smcspo/world/arm"):
        assert any(query in s for s in strings), query


# -------------------------------------------------------------------------------------- blueprint
def _views(container) -> dict[str, object]:
    out = {}
    for item in container.contents:
        if isinstance(item, rrb.View):
            out[str(item.name)] = item
        else:
            out.update(_views(item))
    return out


def test_blueprint_layout(trace):
    bp = blueprint(trace)
    views = _views(bp.root_container)
    assert isinstance(views["arm"], rrb.Spatial3DView) and str(views["arm"].origin) == "/world/arm"
    assert views["elbow angle"].contents == ["+ /joints/elbow/q", "+ /joints/elbow/ref"]
    assert views["elbow error"].contents == ["+ /joints/elbow/error"]
    assert views["elbow torque"].contents == [
        "+ /joints/elbow/u", "+ /joints/elbow/applied", "+ /joints/elbow/disturbance"]
    assert views["elbow controller"].contents == ["+ /joints/elbow/s", "+ /joints/elbow/saturated"]
    assert "shoulder controller" not in views  # the PID exposes nothing extra here
    assert {"shoulder angle", "shoulder error", "shoulder torque"} <= set(views)


def test_blueprint_overlays_prefixes(trace):
    views = _views(blueprint(trace, prefixes=("pid", "smc")).root_container)
    assert str(views["arm"].origin) == "/pid/world/arm"
    assert views["elbow angle"].contents == [
        "+ /pid/joints/elbow/q", "+ /pid/joints/elbow/ref",
        "+ /smc/joints/elbow/q", "+ /smc/joints/elbow/ref",
    ]


# ------------------------------------------------------------------------------------- atomicity
def _failing_log_trace(rec, trace, prefix="", **kw):
    log_trace(rec, trace, prefix, **kw)  # some data reaches the temp file first
    raise RuntimeError("boom")


def test_failure_leaves_no_file(tmp_path, trace, monkeypatch):
    monkeypatch.setattr(recording, "log_trace", _failing_log_trace)
    path = tmp_path / "run.rrd"
    with pytest.raises(RuntimeError, match="boom"):
        write_recording(path, trace)
    assert os.listdir(tmp_path) == []


def test_failure_leaves_existing_file_unchanged(tmp_path, trace, monkeypatch):
    path = tmp_path / "run.rrd"
    write_recording(path, trace)
    before = path.read_bytes()
    monkeypatch.setattr(recording, "log_trace", _failing_log_trace)
    with pytest.raises(RuntimeError, match="boom"):
        write_recording(path, make_trace(phase=2.0))
    assert path.read_bytes() == before
    assert os.listdir(tmp_path) == ["run.rrd"]


def test_success_replaces_existing_file(tmp_path, trace):
    path = tmp_path / "run.rrd"
    path.write_bytes(b"old")
    rid = write_recording(str(path), trace)
    assert _reader(path).recordings()[0].recording_id == rid
    assert os.listdir(tmp_path) == ["run.rrd"]


# -------------------------------------------------------------------------------------- live view
def test_live_viewer_chunks_through_a_file_stream(tmp_path, trace):
    path = tmp_path / "live.rrd"
    rid = str(uuid.uuid4())
    stream = rr.RecordingStream("hydrosim", recording_id=rid)
    stream.save(path)
    with LiveViewer(trace.rows(0, 0), stream=stream) as lv:
        assert lv.recording_id == rid
        for start in range(0, len(trace), 64):
            lv.send(trace.rows(start, start + 64))
    times, q = read_temporal(path, "/joints/elbow/q", "Scalars:scalars")
    np.testing.assert_array_equal(q, trace.col("elbow", "q"))
    np.testing.assert_array_equal(times, sim_time_ns(trace.t))
    _, quat = read_temporal(path, "/world/arm/link1", "Transform3D:quaternion", width=4)
    assert len(quat) == len(trace)
    assert len(_batches(path, "/world/arm/link1/link1_box", "Boxes3D:half_sizes", static=True)) == 1
    assert len(_batches(path, "/joints/elbow/q", "Scalars:scalars")) == 4  # one per chunk
    assert _reader(path).blueprints()
    with pytest.raises(RuntimeError):
        lv.send(trace.rows(0, 1))
    lv.close()  # idempotent


@pytest.mark.skipif(not RERUN_CLI.exists() and shutil.which("rerun") is None, reason="no rerun CLI")
def test_live_viewer_to_a_real_grpc_server(tmp_path, trace):
    """`rerun --save` on a loopback port: a gRPC proxy that streams what it receives to a file."""
    out = tmp_path / "received.rrd"
    with rerun_server(out) as address:
        port = address.rsplit(":", 1)[1]
        lv = LiveViewer(trace.rows(0, 0), address=f"127.0.0.1:{port}")
        other = LiveViewer(trace.rows(0, 0), address=f"rerun+http://127.0.0.1:{port}/proxy")
        other.close()
        assert lv.recording_id != other.recording_id
        for start in range(0, len(trace), 50):
            lv.send(trace.rows(start, start + 50))
        lv.close()
        q = None
        deadline = time.monotonic() + 15.0
        while time.monotonic() < deadline:
            try:
                reader = _reader(out)
                rec = next(e for e in reader.recordings() if e.recording_id == lv.recording_id)
                chunks = [ch.to_record_batch() for ch in reader.stream(store=rec).filter(
                    content="/joints/elbow/q", components="Scalars:scalars", is_static=False)]
                q = np.concatenate([pc.list_flatten(b.column("Scalars:scalars")).to_numpy() for b in chunks])
                if len(q) == len(trace):
                    break
            except Exception:  # the file is still being written
                pass
            time.sleep(0.1)
        assert q is not None and len(q) == len(trace)
        np.testing.assert_array_equal(np.sort(q), np.sort(trace.col("elbow", "q")))


def test_prebuilt_batches_equal_the_archetypes(tmp_path, trace):
    """log_trace builds the Scalars and SeriesLines arrays itself (cheaper): the file holds exactly what
    rr.Scalars.columns and rr.SeriesLines would have logged, with the same Arrow types."""
    from tests_support import recording_content

    ours = tmp_path / "ours.rrd"
    rec = rr.RecordingStream("hydrosim")
    rec.save(ours)
    log_trace(rec, trace, static_geometry=False)
    rec.disconnect()
    theirs = tmp_path / "theirs.rrd"
    rec = rr.RecordingStream("hydrosim")
    rec.save(theirs)
    times = rr.TimeColumn("sim_time", duration=sim_time_ns(trace.t).astype("timedelta64[ns]"))
    position: dict[str, int] = {}
    for name, col in trace.columns.items():
        joint, signal = name.split("/")
        index = position[joint] = position.get(joint, -1) + 1
        path = recording.joint_entity(joint, signal)
        rec.log(path, rr.SeriesLines(names=signal, colors=[recording._series_color(index, 0)]), static=True)
        rec.send_columns(path, indexes=[times], columns=rr.Scalars.columns(scalars=col))
    rec.disconnect()
    a, b = recording_content(ours), recording_content(theirs)
    joints = {k: v for k, v in a.items() if k[0].startswith("/joints/")}
    assert joints == {k: v for k, v in b.items() if k[0].startswith("/joints/")}
    assert len(joints) == 3 * len(trace.columns)  # per column: its scalars, name and colour

    def types(path):
        out = {}
        for ch in _reader(path).stream():
            if ch.entity_path.startswith("/joints/"):
                for f in ch.to_record_batch().schema:
                    out[(ch.entity_path, f.name)] = str(f.type)
        return out

    assert types(ours) == types(theirs)
