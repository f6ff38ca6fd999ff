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

from hydrosim.core.trace import GeomSpec, Trace
from hydrosim.outputs import recording
from hydrosim.outputs.events import trace_events
from hydrosim.outputs.layout import focus_joint, joint_order, joint_plots
from hydrosim.outputs.recording import LiveViewer, blueprint, log_trace, sim_time_ns, write_recording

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


def full_rows(path, entity, n_rows: int):
    """(names, (n, k) values) of a plot entity, its thinned rows filled back in (each dropped row repeats the kept
    row before it: the rows dropped lie inside runs of equal rows)."""
    times, values = read_temporal(path, entity, "Scalars:scalars")
    index = np.rint(times / 1e6).astype(int)  # 1 ms samples
    out = values[np.searchsorted(index, np.arange(n_rows), side="right") - 1]
    np.testing.assert_array_equal(out[index], values)
    return read_static(path, entity, "SeriesLines:names"), out


# ---------------------------------------------------------------------------------------- plots
def test_every_plot_holds_its_columns_in_display_units(tmp_path, trace):
    path = tmp_path / "run.rrd"
    write_recording(path, trace)
    for joint in trace.joints:
        for plot in joint_plots(joint, trace.signals(joint)):
            names, values = full_rows(path, recording.joint_entity(joint, plot.key), len(trace))
            expected = [trace.col(joint, s.column) * s.scale for s in plot.series]
            # series with bit-identical values are one line named "a = b"
            assert len(names) == values.shape[1] <= len(expected)
            for name, col in zip(names, values.T, strict=True):
                first = name.split(" = ")[0]
                s = next(s for s in plot.series if s.name == first)
                np.testing.assert_array_equal(col, trace.col(joint, s.column) * s.scale)


def test_plot_titles_carry_units_and_the_sign_convention(trace):
    titles = {p.key: p.title for p in joint_plots("elbow", trace.signals("elbow") + ["spool", "spool_cmd", "g",
                                                                                     "x0", "p1", "p2", "Q_A"])}
    assert titles["angle"] == "angle [rad], + = link 3 out"
    assert titles["error"] == "error q - ref [rad]"
    assert titles["torque"].startswith("torque [N m]")
    assert "[normalised" in titles["spool"] and "[MPa gauge]" in titles["pressure"] and "[L/min]" in titles["flow"]
    assert titles["flags"] == "flags [0/1]"


def test_valve_plot_shows_the_law_command_as_a_spool_command_and_pressures_in_mpa(tmp_path):
    tr = make_trace(n=50)
    n = len(tr)
    extra = {"elbow/spool": np.linspace(-0.2, 0.3, n), "elbow/spool_cmd": np.linspace(-0.25, 0.3, n),
             "elbow/g": np.full(n, 4.0e4), "elbow/x0": np.full(n, -0.05), "elbow/p1": np.linspace(5e6, 9e6, n),
             "elbow/p2": np.linspace(8e6, 1e7, n), "elbow/Q_A": np.linspace(-1e-4, 1e-4, n)}
    tr = dataclasses.replace(tr, columns={**tr.columns, **extra})
    path = tmp_path / "valve.rrd"
    write_recording(path, tr)
    names, v = full_rows(path, recording.joint_entity("elbow", "spool"), n)
    assert names == ["spool", "cmd", "x0+u/g"]
    np.testing.assert_allclose(v[:, 2], -0.05 + tr.col("elbow", "u") / 4.0e4, rtol=0, atol=1e-15)
    _, p = full_rows(path, recording.joint_entity("elbow", "pressure"), n)
    np.testing.assert_allclose(p[:, 0], extra["elbow/p1"] / 1e6)
    _, q = full_rows(path, recording.joint_entity("elbow", "flow"), n)
    np.testing.assert_allclose(q[:, 0], extra["elbow/Q_A"] * 60_000.0)
    # without a valve u is in the torque plot; with one it is not (an equivalent torque, not the valve's)
    torque_names = read_static(path, recording.joint_entity("elbow", "torque"), "SeriesLines:names")
    assert "u" not in torque_names and "applied" in torque_names
    assert "u" in read_static(path, recording.joint_entity("shoulder", "torque"), "SeriesLines:names")
    # g and x0 are constants: recording properties, not series
    props = properties(path)
    assert props["runs/run"]["elbow.g"] == [4.0e4] and props["runs/run"]["elbow.x0"] == [-0.05]


def properties(path) -> dict:
    out = {}
    for ch in _reader(path).stream():
        if ch.entity_path.startswith("/__properties/"):
            name = ch.entity_path[len("/__properties/"):].replace("\\", "")
            out[name] = {k: v for k, v in ch.to_record_batch().to_pylist()[-1].items() if k != "rerun.controls.RowId"}
    return out


def test_sim_time_is_rounded_to_the_nanosecond(tmp_path):
    # rr.TimeColumn(duration=<float s>) truncates t * 1e9: 1.025 s would become 1,024,999,999 ns.
    tr = make_trace(n=1100)
    path = tmp_path / "run.rrd"
    write_recording(path, tr)
    times, _ = read_temporal(path, recording.joint_entity("shoulder", "error"), "Scalars:scalars")
    np.testing.assert_array_equal(times, np.arange(len(tr)) * 1_000_000)
    assert times[1025] == 1_025_000_000


def test_changing_rows_keeps_exactly_the_ends_of_each_run_of_equal_rows():
    rng = np.random.default_rng(0)
    block = np.repeat(rng.integers(0, 3, size=(40, 2)).astype(float), rng.integers(1, 6, size=40), axis=0)
    keep = recording.changing_rows(block)
    assert keep[0] and keep[-1]
    kept = np.flatnonzero(keep)
    # filling each dropped row with the kept row before it gives the block back exactly
    filled = block[kept[np.searchsorted(kept, np.arange(len(block)), side="right") - 1]]
    np.testing.assert_array_equal(filled, block)
    # and no row is kept that equals both neighbours
    inner = np.arange(1, len(block) - 1)
    both = np.all(block[inner] == block[inner - 1], axis=1) & np.all(block[inner] == block[inner + 1], axis=1)
    assert not np.any(keep[inner][both])


def test_distinct_colours_within_every_plot_and_one_colour_per_run(tmp_path):
    tr1, tr2 = make_trace(phase=0.0), make_trace(phase=1.0)
    single = tmp_path / "one.rrd"
    write_recording(single, tr1)
    for plot in joint_plots("elbow", tr1.signals("elbow")):
        colors = read_static(single, recording.joint_entity("elbow", plot.key), "SeriesLines:colors")
        assert len(set(colors)) == len(colors), plot.key
    cmp = tmp_path / "cmp.rrd"
    write_recording(cmp, {"a": tr1, "b": tr2})
    first = {}
    for plot in joint_plots("elbow", tr1.signals("elbow")):
        for label in ("a", "b"):
            names = read_static(cmp, recording.joint_entity("elbow", plot.key, label), "SeriesLines:names")
            colors = read_static(cmp, recording.joint_entity("elbow", plot.key, label), "SeriesLines:colors")
            assert all(n == label or n.startswith((f"{label}: ", f"{label} (rms ")) for n in names)
            first.setdefault(label, set()).add(colors[0])  # a run's first series: its colour
    assert len(first["a"]) == 1 and len(first["b"]) == 1 and first["a"] != first["b"]


# -------------------------------------------------------------------------------- files and ids
def test_two_recordings_have_fresh_ids_verify_and_store_a_blueprint(tmp_path, trace):
    ids = []
    for name in ("a.rrd", "b.rrd"):
        path = tmp_path / name
        rid = write_recording(path, trace)
        reader = _reader(path)
        (entry,) = reader.recordings()
        assert entry.recording_id == rid
        assert uuid.UUID(rid).version == 4
        assert reader.blueprints(), "no stored blueprint"
        result = rrd_verify(path)
        assert result.returncode == 0, result.stdout + result.stderr
        ids.append(rid)
    assert ids[0] != ids[1]
    assert sorted(os.listdir(tmp_path)) == ["a.rrd", "b.rrd"]  # no temp files left


def test_an_application_id_per_layout(tmp_path, trace):
    """The viewer keeps one layout per application id: two recordings share one only if their layouts match."""
    def app(traces, **kw):
        path = tmp_path / f"{uuid.uuid4()}.rrd"
        write_recording(path, traces, **kw)
        return _reader(path).recordings()[0].application_id

    single, again = app(trace), app(make_trace(phase=3.0))
    cmp = app({"pid": trace, "smc": make_trace(phase=1.0)})
    other_signals = app(make_trace(controller_signals={"elbow": ("s", "s_hat")}))
    assert single == again  # same entities and views
    assert len({single, cmp, other_signals}) == 3
    assert single.startswith("hydrosim-synthetic-")
    assert app(trace, application_id="bench") == "bench"


def test_recording_name_and_facts(tmp_path, trace):
    path = tmp_path / "run.rrd"
    write_recording(path, trace)
    names = [ch.to_record_batch().column("RecordingInfo:name").to_pylist()[-1] for ch in _reader(path).stream()
             if ch.entity_path == "/__properties" and "RecordingInfo:name" in ch.to_record_batch().schema.names]
    assert names == [["synthetic: elbow smcspo, shoulder pid"]]  # in tab order: the focus joint first
    facts = properties(path)["scenario"]
    assert facts["name"] == ["synthetic"] and facts["samples"] == [len(trace)]
    assert facts["sample_period_s"] == pytest.approx([1e-3])
    assert facts["focus_joint"] == ["elbow"] and facts["joints"] == ["shoulder", "elbow"]


# ------------------------------------------------------------------------------------ tab order
def test_first_tab_is_the_joint_the_recording_is_about(trace):
    assert focus_joint([trace]) == "elbow"  # driven, and not a PID
    held = make_trace()
    cols = dict(held.columns)
    cols["elbow/ref"] = np.zeros(len(held))
    cols["elbow/q"] = np.zeros(len(held))
    held = dataclasses.replace(held, columns=cols)
    assert focus_joint([held]) == "shoulder"
    assert joint_order([held]) == ["shoulder", "elbow"]  # the joint held still last
    faulted = dataclasses.replace(trace, columns={**trace.columns, "shoulder/fault_0_bias": np.ones(len(trace))})
    assert focus_joint([faulted]) == "shoulder"
    assert focus_joint([trace], "shoulder") == "shoulder"  # e.g. the compared joint
    tabs = blueprint(held).root_container.contents[1]
    # the joint held still: one small tab of its error, and only that is recorded of it
    assert [str(t.name) for t in tabs.contents] == ["shoulder: pid", "held: elbow"]
    assert tabs.active_tab is not None
    (view,) = _views(tabs.contents[1]).values()
    assert [str(c) for c in view.contents] == ["+ /run/joints/elbow/error"]


# ---------------------------------------------------------------------------------------- 3D view
def test_body_transforms_equal_the_trace_poses(tmp_path, trace):
    path = tmp_path / "run.rrd"
    write_recording(path, trace)
    rows = recording.pose_rows(trace.t)
    assert rows.step == round(recording.POSE_PERIOD_S / 1e-3)
    for b, body in enumerate(trace.body_names):
        entity = f"/run/world/arm/{body}"
        times, trans = read_temporal(path, entity, "Transform3D:translation", width=3)
        _, quat = read_temporal(path, entity, "Transform3D:quaternion", width=4)
        np.testing.assert_array_equal(times, sim_time_ns(trace.t[rows]))
        np.testing.assert_allclose(trans, trace.body_pos[rows, b], atol=1e-6)  # stored as float32
        w, x, y, z = np.moveaxis(trace.body_quat[rows, b], -1, 0)
        np.testing.assert_allclose(quat, np.c_[x, y, z, w], atol=1e-6)


def test_known_rotation_is_converted_to_xyzw(tmp_path):
    # 90 degrees about z: MuJoCo (w, x, y, z) = (c, 0, 0, s); Rerun must hold (0, 0, s, c).
    tr = make_trace(n=3)
    quat = np.zeros_like(tr.body_quat)
    quat[:] = [SQ, 0.0, 0.0, SQ]
    tr = dataclasses.replace(tr, body_quat=quat)
    path = tmp_path / "rot.rrd"
    write_recording(path, tr)
    _, q = read_temporal(path, "/run/world/arm/link1", "Transform3D:quaternion", width=4)
    np.testing.assert_allclose(q, np.tile([0.0, 0.0, SQ, SQ], (1, 1)), atol=1e-7)


def test_static_geometry_under_its_body(tmp_path, trace):
    path = tmp_path / "run.rrd"
    write_recording(path, trace)
    box = "/run/world/arm/link1/link1_box"
    np.testing.assert_allclose(read_static(path, box, "Boxes3D:half_sizes"), [[0.5, 0.05, 0.04]], atol=1e-7)
    np.testing.assert_allclose(read_static(path, box, "Boxes3D:centers"), [[0.5, 0, 0]])
    assert read_static(path, box, "Boxes3D:colors") == [0xFF0000FF]
    cap = "/run/world/arm/link2/geom_2"  # unnamed geom: its index in trace.geometry
    assert read_static(path, cap, "Capsules3D:lengths") == pytest.approx([0.8])
    base = np.array([0.4, 0, 0]) - rotate((SQ, 0, SQ, 0), np.array([0, 0, 0.4]))
    np.testing.assert_allclose(read_static(path, cap, "Capsules3D:translations"), [base], atol=1e-6)
    cyl = "/run/world/arm/link2/piston"
    assert read_static(path, cyl, "Cylinders3D:lengths") == pytest.approx([0.2])


def test_floor_lies_under_the_whole_workspace(tmp_path, trace):
    path = tmp_path / "run.rrd"
    write_recording(path, trace)
    half = read_static(path, "/run/world/arm/world/floor", "Boxes3D:half_sizes")[0]
    # the farthest point: link2's origin (2 m out) plus its farthest geom (the tip sphere 0.8 m + 0.05 m)
    assert half[0] == half[1] == pytest.approx(2.0 + 0.85 + recording.geometry.FLOOR_MARGIN, rel=1e-6)
    assert half[2] == 0.0


def test_undrawable_geoms_are_skipped_with_a_warning(tmp_path, trace):
    extra = (
        GeomSpec("base_plate", "base", "box", (1, 1, 1), (0, 0, 0), (1, 0, 0, 0), (1, 1, 1, 1)),  # no pose
        GeomSpec("hull", "link1", "mesh", (1, 1, 1), (0, 0, 0), (1, 0, 0, 0), (1, 1, 1, 1)),
    )
    tr = dataclasses.replace(trace, geometry=trace.geometry + extra)
    path = tmp_path / "run.rrd"
    with pytest.warns(UserWarning, match="base_plate.*hull"):
        write_recording(path, tr)
    assert not any(p.endswith(("base_plate", "hull")) for p in entity_paths(path))


@pytest.fixture(scope="module")
def arm():
    import mujoco

    return mujoco.MjModel.from_xml_path(str(Path(__file__).resolve().parents[1] / "models/arm/scene.xml"))


def test_site_world_positions_equal_mujoco(arm):
    """The cylinders' end points computed from body poses and the sites' local positions are MuJoCo's."""
    import mujoco

    from hydrosim.core.simulation import model_geometry

    d = mujoco.MjData(arm)
    geometry = model_geometry(arm)
    tendons = [g for g in geometry if g.type == "tendon"]
    assert [g.name for g in tendons] == ["shoulder_cyl", "elbow_cyl"]
    assert tendons[1].size[:2] == pytest.approx((0.63, 1.10))
    poses, expected = [], []
    for qpos in ([0.0, 0.0, 0.0], [0.7, 0.4, -0.6], [-2.0, -0.5, 1.1]):
        d.qpos[:] = qpos
        mujoco.mj_forward(arm, d)
        poses.append((d.xpos[1:].copy(), d.xquat[1:].copy()))
        expected.append({arm.site(s).name: d.site_xpos[s].copy() for s in range(arm.nsite)})
    tr = Trace("arm", t=np.arange(3) * 1e-3, columns={}, joints=(), controllers={},
               body_names=tuple(arm.body(b).name for b in range(1, arm.nbody)),
               body_pos=np.stack([p for p, _ in poses]), body_quat=np.stack([q for _, q in poses]),
               geometry=geometry)
    for _, sites in recording.geometry.tendons(tr):
        for site in sites:
            got = recording.site_positions(tr, site)
            want = np.stack([e[site.name.split("/")[1]] for e in expected])
            np.testing.assert_allclose(got, want, atol=1e-12)


def test_cylinders_are_drawn_from_their_pins(tmp_path, arm):
    from hydrosim import load, run_scenario

    r = run_scenario(load(Path(__file__).resolve().parents[1] / "scenarios/elbow_step.toml"))
    path = tmp_path / "arm.rrd"
    write_recording(path, r.trace, scenarios=r.scenario)
    rows = recording.pose_rows(r.trace.t)
    (tendon, sites), = [x for x in recording.geometry.tendons(r.trace) if x[0].name == "elbow_cyl"]
    base = recording.site_positions(r.trace, sites[0], rows)
    rod = recording.site_positions(r.trace, sites[1], rows)
    for part, start in (("barrel", base), ("rod", rod)):
        batches = _batches(path, f"/run/world/cylinders/{part}", "LineStrips3D:strips")
        strips = [s for b in batches for s in b.column("LineStrips3D:strips").to_pylist()]
        assert len(strips) == len(base)
        ends = np.array([row[1][0] for row in strips])  # the elbow cylinder is the second strip of each row
        np.testing.assert_allclose(ends, start, atol=1e-6)  # float32
        far = np.array([row[1][1] for row in strips])
        np.testing.assert_allclose(np.linalg.norm(far - start, axis=1), 0.85 * tendon.size[0], rtol=1e-5)
    assert read_static(path, "/run/world/cylinders/barrel", "LineStrips3D:labels") == ["shoulder_cyl", "elbow_cyl"]


def test_the_3d_view_looks_from_the_overview_camera(arm):
    from hydrosim.core.simulation import model_geometry

    tr = Trace("arm", t=np.zeros(0), columns={}, joints=(), controllers={}, geometry=model_geometry(arm))
    eye = recording.geometry.camera_eye(tr)
    cam = arm.camera("overview")
    pos = np.array(eye.position.as_arrow_array().to_pylist()[0])
    target = np.array(eye.look_target.as_arrow_array().to_pylist()[0])
    np.testing.assert_allclose(pos, arm.cam_pos[cam.id], atol=1e-6)
    forward = (target - pos) / np.linalg.norm(target - pos)
    # the scene's camera: xyaxes "0.9162 0.4008 0  -0.1171 0.2676 0.9564": it looks along -(x cross y)
    x, y = np.array([0.9162, 0.4008, 0.0]), np.array([-0.1171, 0.2676, 0.9564])
    np.testing.assert_allclose(forward, -np.cross(x, y) / np.linalg.norm(np.cross(x, y)), atol=1e-3)


# ---------------------------------------------------------------------------------------- events
def test_events_from_the_trace():
    n = 1000
    t = np.arange(n) * 1e-3
    on = ((t >= 0.2) & (t < 0.5)).astype(float) * 0.8
    u = np.where((t >= 0.6) & (t < 0.7), 9e4, 1e3)  # spool command beyond +-1 for 0.1 s
    cmd = np.clip(-0.05 + u / 4e4, -1, 1)
    p1 = np.where((t >= 0.3) & (t < 0.35), -9e4, 5e6)  # below 0.5 bar absolute
    y = np.where(t >= 0.9, 0.48, 0.2)  # past the 0.47 m stroke
    relief = (t >= 0.8).astype(float)
    cols = {"elbow/fault_0_supply_drop": on, "elbow/u": u, "elbow/g": np.full(n, 4e4), "elbow/x0": np.full(n, -0.05),
            "elbow/spool_cmd": cmd, "elbow/p1": p1, "elbow/p2": np.full(n, 6e6), "elbow/piston_pos": y,
            "elbow/relief_open": relief}
    geometry = (GeomSpec("elbow_cyl", "world", "tendon", (0.63, 1.10, 0.03), (0, 0, 0), (1, 0, 0, 0), (1, 1, 1, 1)),)
    tr = Trace("ev", t=t, columns=cols, joints=("elbow",), controllers={"elbow": "smcspo"}, geometry=geometry,
               status="diverged", message="state not finite")
    ev = [(round(e.t, 3), e.level, e.text) for e in trace_events(tr)]
    assert (0.2, "WARN", "elbow: fault 0_supply_drop starts (value 0.8)") in ev
    assert (0.5, "INFO", "elbow: fault 0_supply_drop ends") in ev
    assert (0.3, "WARN", "elbow: cavitation (a chamber below -0.0513 MPa gauge) starts") in ev
    assert (0.6, "WARN", "elbow: spool command clamped (saturated) starts (law asks +2.2)") in ev
    assert (0.7, "INFO", "elbow: spool command clamped (saturated) ends after 0.1 s") in ev
    assert (0.8, "WARN", "elbow: relief valve open (relief_open) starts") in ev
    assert (0.9, "WARN", "elbow: cylinder end-stop contact starts (extended end)") in ev
    assert ev[-2] == (0.999, "ERROR", "run diverged: state not finite")
    # one summary per run (what the trace has of the RMS error, the peak torque, the time saturated: here the
    # spool command clamped for 100 samples of 1 ms)
    assert ev[-1] == (0.999, "INFO", "summary: elbow saturated 0.1 s")
    assert [e[0] for e in ev] == sorted(e[0] for e in ev)


def test_events_are_text_log_entries(tmp_path, trace):
    faulted = dataclasses.replace(trace, columns={**trace.columns,
                                                  "elbow/fault_0_bias": (trace.t >= 0.05).astype(float)})
    path = tmp_path / "run.rrd"
    write_recording(path, faulted)
    batches = _batches(path, "/run/events", "TextLog:text")
    text = [x for b in batches for x in pc.list_flatten(b.column("TextLog:text")).to_pylist()]
    when = np.concatenate([b.column("sim_time").cast(pa.int64()).to_numpy() for b in batches])
    assert text[0] == "elbow: fault 0_bias starts (value 1)" and when[0] == 50_000_000  # a single run: no label
    assert text[-2] == "run complete: 0.199 s simulated"
    assert text[-1].startswith("summary: elbow rms error")  # in tab order: the focus joint first


# ---------------------------------------------------------------------------------------- overlay
def test_comparison_keeps_each_run_and_ghosts_the_others(tmp_path):
    tr1 = make_trace(phase=0.0)
    tr2 = make_trace(phase=1.0, controller_signals={"elbow": ("s", "s_hat")})
    path = tmp_path / "cmp.rrd"
    write_recording(path, {"smcspo": tr1, "pdsmcspo": tr2})
    for prefix, tr in (("smcspo", tr1), ("pdsmcspo", tr2)):
        names, v = full_rows(path, recording.joint_entity("elbow", "angle", prefix), len(tr))
        assert names == [prefix]  # one line per run in a comparison, named by the run (y: single runs only)
        np.testing.assert_array_equal(v[:, 0], tr.col("elbow", "q"))
        _, trans = read_temporal(path, f"/{prefix}/world/arm/link2", "Transform3D:translation", width=3)
        np.testing.assert_allclose(trans, tr.body_pos[recording.pose_rows(tr.t), 1], atol=1e-6)
    # the second arm is a ghost in its run's colour; the floor is drawn once
    color = read_static(path, "/pdsmcspo/world/arm/link1/link1_box", "Boxes3D:colors")[0]
    assert color & 0xFF == round(255 * recording.geometry.GHOST_ALPHA)  # translucent
    assert color >> 8 == 0xFF7F0E  # the second run's colour (orange), also its lines'
    assert read_static(path, recording.joint_entity("elbow", "angle", "pdsmcspo"), "SeriesLines:colors") == [
        0xFF7F0EFF]
    assert "/smcspo/world/arm/world/floor" in entity_paths(path)
    assert "/pdsmcspo/world/arm/world/floor" not in entity_paths(path)
    strings = blueprint_strings(path)
    for query in ("+ /smcspo/joints/elbow/angle", "+ /pdsmcspo/joints/elbow/angle", "+ /smcspo/world/**"):
        assert any(query in s for s in strings), query


def test_inputs_identical_in_every_run_are_shown_once(trace):
    other = dataclasses.replace(trace, columns={**trace.columns, "elbow/q": trace.col("elbow", "q") + 0.1})
    bp = blueprint({"a": trace, "b": other})  # the same ref and disturbance, another q
    views = _views(bp.root_container)
    angle = views["angle [rad], + = link 3 out"]
    assert [str(c) for c in angle.contents] == ["+ /a/joints/elbow/angle", "+ /b/joints/elbow/angle",
                                                "+ /a/joints/elbow/angle/given"]


def test_bit_identical_runs_are_said_so(tmp_path, trace):
    from hydrosim.outputs.layout import identical_runs

    twin = make_trace()
    assert identical_runs({"a": trace, "b": twin, "c": make_trace(phase=0.5)}) == [("a", "b")]
    path = tmp_path / "cmp.rrd"
    write_recording(path, {"a": trace, "b": twin})
    assert properties(path)["identical_runs"]["pairs"] == ["a = b"]
    assert properties(path)["runs/b"]["identical_to"] == ["a"]
    text = [x for b in _batches(path, "/b/events", "TextLog:text")
            for x in pc.list_flatten(b.column("TextLog:text")).to_pylist()]
    assert text[0] == "b: bit-identical to a: not written again, its lines are a's"
    # drawn once: the first run's lines name both; the twin is referenced, not written again
    rms = float(np.sqrt(np.mean(trace.col("elbow", "error") ** 2)))
    assert read_static(path, recording.joint_entity("elbow", "error", "a"), "SeriesLines:names") == [
        f"a = b (rms {rms:.3g})"]
    assert not any(p.startswith(("/b/joints", "/b/world")) for p in entity_paths(path))
    strings = blueprint_strings(path)
    assert any("+ /a/joints/elbow/error" in x for x in strings)
    assert not any("+ /b/joints/" in x for x in strings)
    # so the pair's file is about the size of one run's (it was 1.77x); two distinct runs: about twice
    long = make_trace(n=5000)
    sizes = {}
    for name, traces in (("single", long), ("twins", {"a": long, "b": make_trace(n=5000)}),
                         ("distinct", {"a": long, "c": make_trace(n=5000, phase=0.5)})):
        write_recording(tmp_path / f"{name}.rrd", traces)
        sizes[name] = (tmp_path / f"{name}.rrd").stat().st_size
    assert sizes["twins"] < 1.2 * sizes["single"] and sizes["distinct"] > 1.6 * sizes["single"], sizes


def test_compare_prints_identical_runs():
    from types import SimpleNamespace

    from hydrosim.studies.compare import metrics_table

    tr = make_trace()
    metrics = {"joints": {"elbow": {"rms_error": 1.0}}}
    results = {k: SimpleNamespace(trace=tr if k != "c" else make_trace(phase=1.0), metrics=metrics)
               for k in ("a", "b", "c")}
    rows = metrics_table(results, "elbow")
    assert rows[-1] == ("identical_to", "b", "a", "-")
    assert all(r[0] != "identical_to" for r in metrics_table({"a": results["a"], "c": results["c"]}, "elbow"))


# -------------------------------------------------------------------------------------- blueprint
def _views(container) -> dict[str, object]:
    out = {}
    for item in container.contents:
        if isinstance(item, rrb.View):
            out[str(item.name)] = item
        else:
            out.update(_views(item))
    return out


def _prop(view, archetype: str) -> list:
    return [b.as_arrow_array().to_pylist() for b in view.properties[archetype].as_component_batches()]


def test_blueprint_layout_reads_at_1440x900(trace):
    """At most two columns of plots, a joint's plots in sub-tabs by question, the 3D and events column a quarter
    of the width, every time axis linked, a legend only where a plot has several lines."""
    from hydrosim.outputs.layout import QUESTIONS

    bp = blueprint(trace)
    root = bp.root_container
    assert isinstance(root, rrb.Horizontal) and list(root.column_shares) == [1, 3]
    views = _views(root)
    arm = next(v for v in views.values() if isinstance(v, rrb.Spatial3DView))
    assert [str(c) for c in arm.contents] == ["+ /run/world/**"]
    assert isinstance(views["events"], rrb.TextLogView)
    tabs = root.contents[1]
    assert isinstance(tabs, rrb.Tabs)
    elbow = tabs.contents[0]
    assert isinstance(elbow, rrb.Tabs) and str(elbow.name) == "elbow: smcspo"
    assert [str(t.name) for t in elbow.contents] == [q for q in QUESTIONS if q != "actuator & hydraulics"]
    tracking = _views(elbow.contents[0])
    assert [str(c) for c in tracking["angle [rad], + = link 3 out"].contents] == ["+ /run/joints/elbow/angle"]
    assert [str(c) for c in tracking["error q - ref [rad]"].contents] == ["+ /run/joints/elbow/error"]

    def containers(c):
        yield c
        for x in c.contents:
            if not isinstance(x, rrb.View):
                yield from containers(x)

    for c in containers(root):
        if isinstance(c, rrb.Grid):
            assert c.grid_columns <= 2
        if isinstance(c, rrb.Horizontal) and c is not root:
            raise AssertionError("plots side by side beyond the grid's two columns")
    for name, v in views.items():
        if isinstance(v, rrb.TimeSeriesView):
            assert _prop(v, "TimeAxis") == [[2]], name  # LinkAxis.LinkToGlobal
    legend = {name: _prop(v, "PlotLegend") for name, v in views.items() if isinstance(v, rrb.TimeSeriesView)}
    assert [True] in legend["angle [rad], + = link 3 out"]  # q, y, ref
    assert [False] in legend["error q - ref [rad]"]  # one line: the title names it


# ------------------------------------------------------------------------------------- atomicity
def _failing_log_trace(rec, trace, prefix="", **kw):
    log_trace(rec, trace, prefix, **kw)  # some data reaches the temp file first
    raise RuntimeError("boom")


def test_failure_leaves_no_file(tmp_path, trace, monkeypatch):
    monkeypatch.setattr(recording.writing, "log_trace", _failing_log_trace)  # in this process: write_here
    path = tmp_path / "run.rrd"
    with pytest.raises(RuntimeError, match="boom"):
        recording.write_here(path, trace)
    assert os.listdir(tmp_path) == []


def test_failure_leaves_existing_file_unchanged(tmp_path, trace, monkeypatch):
    path = tmp_path / "run.rrd"
    write_recording(path, trace)
    before = path.read_bytes()
    monkeypatch.setattr(recording.writing, "log_trace", _failing_log_trace)
    with pytest.raises(RuntimeError, match="boom"):
        recording.write_here(path, make_trace(phase=2.0))
    assert path.read_bytes() == before
    assert os.listdir(tmp_path) == ["run.rrd"]


def test_success_replaces_existing_file(tmp_path, trace):
    path = tmp_path / "run.rrd"
    path.write_bytes(b"old")
    rid = write_recording(str(path), trace)
    assert _reader(path).recordings()[0].recording_id == rid
    assert os.listdir(tmp_path) == ["run.rrd"]


def test_empty_trace_and_escaped_names(tmp_path):
    tr = Trace("empty", t=np.zeros(0), columns={"my joint/q": np.zeros(0)}, joints=("my joint",), controllers={})
    path = tmp_path / "empty.rrd"
    write_recording(path, tr)
    assert rrd_verify(path).returncode == 0
    assert recording.joint_entity("my joint", "angle") in entity_paths(path)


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
    entity = recording.joint_entity("elbow", "error")
    times, err = read_temporal(path, entity, "Scalars:scalars")
    np.testing.assert_array_equal(err[:, 0], trace.col("elbow", "error"))
    np.testing.assert_array_equal(times, sim_time_ns(trace.t))
    assert len(_batches(path, "/run/world/arm/link1/link1_box", "Boxes3D:half_sizes", static=True)) == 1
    assert len(_batches(path, entity, "Scalars:scalars")) == 4  # one per chunk
    assert _reader(path).blueprints()
    with pytest.raises(RuntimeError):
        lv.send(trace.rows(0, 1))
    lv.close()  # idempotent


@pytest.mark.skipif(not RERUN_CLI.exists() and shutil.which("rerun") is None, reason="no rerun CLI")
def test_live_viewer_to_a_real_grpc_server(tmp_path, trace):
    """`rerun --save` on a loopback port: a gRPC proxy that streams what it receives to a file."""
    out = tmp_path / "received.rrd"
    entity = recording.joint_entity("elbow", "error")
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
                    content=entity, components="Scalars:scalars", is_static=False)]
                q = np.concatenate([pc.list_flatten(b.column("Scalars:scalars")).to_numpy() for b in chunks])
                if len(q) == len(trace):
                    break
            except Exception:  # the file is still being written
                pass
            time.sleep(0.1)
        assert q is not None and len(q) == len(trace)
        np.testing.assert_array_equal(np.sort(q), np.sort(trace.col("elbow", "error")))


def test_prebuilt_batches_equal_the_archetypes(tmp_path, trace):
    """The Scalars, SeriesLines and LineStrips3D arrays built by hand have exactly the archetypes' Arrow types."""
    ours = tmp_path / "ours.rrd"
    rec = rr.RecordingStream("hydrosim")
    rec.save(ours)
    recording.paths.send_series(rec, "/a", ["x", "y"], [(1, 2, 3), (4, 5, 6)], [trace.t, 2 * trace.t], trace.t,
                           recording.paths.time_column(trace.t), len(trace), True)
    rec.disconnect()
    theirs = tmp_path / "theirs.rrd"
    rec = rr.RecordingStream("hydrosim")
    rec.save(theirs)
    rec.log("/a", rr.SeriesLines(names=["x", "y"], colors=[(1, 2, 3), (4, 5, 6)]), static=True)
    rec.send_columns("/a", indexes=[recording.paths.time_column(trace.t)],
                     columns=rr.Scalars.columns(scalars=np.c_[trace.t, 2 * trace.t]))
    rec.disconnect()
    from tests_support import recording_content

    assert recording_content(ours) == recording_content(theirs)

    def types(path):
        return {(ch.entity_path, f.name): str(f.type) for ch in _reader(path).stream()
                if ch.entity_path == "/a" for f in ch.to_record_batch().schema}

    assert types(ours) == types(theirs)
    strips = rr.components.LineStrip3DBatch([np.zeros((2, 3), np.float32)]).as_arrow_array().type
    assert recording.geometry.STRIP == strips


# ------------------------------------------------------------------------------------------- cost
BUNDLED = sorted(str(p.relative_to(Path(__file__).resolve().parents[1]))
                 for p in (Path(__file__).resolve().parents[1] / "scenarios").glob("**/*.toml")
                 if "sweeps" not in p.parts and "paper" not in p.parent.name)


@pytest.mark.parametrize("scenario", BUNDLED)
def test_recordings_data_is_at_most_twice_the_parquet_and_its_layout_is_bounded(tmp_path, scenario):
    """Sizes are deterministic (not timings). The recording's data (recording.rrd less its stored layout) is at most
    2 x trace.parquet for the bundled scenarios, and the stored layout alone (the same blueprint saved with no
    data) at most 256 kB. Two bounds, not one: the layout is a fixed cost per plot (Rerun stores each view's
    properties, such as the linked time axis and the legend, as chunks of their own), which a short run's
    parquet cannot pay for (paper_smc_vs_pdsmc: 101 kB of layout beside a 159 kB parquet)."""
    from hydrosim import load, run_scenario
    from hydrosim.outputs.parquet import write_parquet
    from hydrosim.outputs.recording.series import as_mapping
    from hydrosim.outputs.recording.writing import contexts_of

    root = Path(__file__).resolve().parents[1]
    r = run_scenario(load(root / scenario))
    write_recording(tmp_path / "recording.rrd", r.trace, scenarios=r.scenario)
    write_parquet(r.trace, tmp_path / "trace.parquet")
    mapping = as_mapping(r.trace)
    layout_only = rr.RecordingStream("hydrosim-layout-size")
    layout_only.save(tmp_path / "layout.rrd", default_blueprint=recording.blueprint(
        mapping, contexts=contexts_of(mapping, r.scenario)))
    layout_only.flush()
    layout = (tmp_path / "layout.rrd").stat().st_size
    data = (tmp_path / "recording.rrd").stat().st_size - layout
    ratio = data / (tmp_path / "trace.parquet").stat().st_size
    assert ratio <= 2.0, f"{scenario}: the recording's data is {ratio:.3f} x trace.parquet"
    assert layout <= 256 * 1024, f"{scenario}: the stored layout is {layout / 1024:.0f} kB"


def test_a_power_unit_run_has_its_tab_and_relief_events(tmp_path):
    """The circuit/ group gets a tab of its own (pressures, flows, accumulator, pump) and its relief opening
    is an event on the timeline."""
    import hydrosim
    from hydrosim.outputs.events import trace_events
    from hydrosim.outputs.layout import CIRCUIT, joint_order

    sc = hydrosim.load("circuit/elbow_relief_stall", {"duration": 1.5})
    tr = hydrosim.run(sc)
    assert CIRCUIT in joint_order({"": tr})
    texts = [e.text for e in trace_events(tr)]
    assert any("power unit: relief valve open" in x for x in texts)
    path = tmp_path / "r.rrd"
    recording.write_recording(path, tr, scenarios=sc)
    entities = {ch.entity_path for ch in RrdReader(path).stream()}
    assert {"/run/joints/circuit/pressure", "/run/joints/circuit/flow"} <= entities
    # the power unit's tab is named for it (never "circuit:  (held)"), the return pressure on its own axis
    tabs = blueprint(tr, contexts={"": recording.run_context(sc)}).root_container.contents[1]
    names = [str(t.name) for t in tabs.contents]
    assert "power unit" in names and not any("held" in n or n.startswith("circuit") for n in names)
    views = _views(tabs.contents[names.index("power unit")])
    assert [str(c) for c in views["return pressure [MPa gauge]"].contents] == ["+ /run/joints/circuit/return"]
    assert "p_return" not in read_static(path, "/run/joints/circuit/pressure", "SeriesLines:names")
    # the relief valve's cracking pressure is drawn on the supply pressures
    (relief,) = read_static(path, "/run/joints/circuit/pressure/limits", "SeriesLines:names")
    _, v = read_temporal(path, "/run/joints/circuit/pressure/limits", "Scalars:scalars")
    assert relief == "relief cracks" and v[0, 0] == pytest.approx(sc.hydraulics.relief_cracking_pressure / 1e6)


# ------------------------------------------------------------------------------- runs told apart
def valve_trace(n: int = 400, phase: float = 0.0) -> Trace:
    tr = make_trace(n=n, phase=phase)
    t = tr.t
    extra = {"elbow/spool": np.sin(9 * t), "elbow/spool_cmd": np.clip(1.4 * np.sin(9 * t), -1, 1),
             "elbow/g": np.full(n, 4.0e4), "elbow/x0": np.zeros(n), "elbow/p1": np.linspace(5e6, 9e6, n),
             "elbow/p2": np.linspace(8e6, 1e7, n), "elbow/fault_0_bias": ((t >= 0.1) & (t < 0.2)) * 0.5}
    extra["elbow/u"] = 1.4 * np.sin(9 * t) * 4.0e4
    return dataclasses.replace(tr, columns={**tr.columns, **extra})


def test_limit_lines_and_fault_windows(tmp_path):
    from hydrosim.core.hydraulics.params import ValveCylinderParams

    hp = ValveCylinderParams()
    ctx = recording.RunContext(limits={"elbow": {"supply": hp.supply_pressure, "cavitation": -5e4}})
    tr = valve_trace()
    path = tmp_path / "v.rrd"
    write_recording(path, tr, scenarios=ctx)
    names = read_static(path, recording.joint_entity("elbow", "spool") + "/limits", "SeriesLines:names")
    times, v = read_temporal(path, recording.joint_entity("elbow", "spool") + "/limits", "Scalars:scalars")
    assert names == ["+1", "-1"] and v.tolist() == [[1.0, -1.0], [1.0, -1.0]]
    np.testing.assert_array_equal(times, sim_time_ns(tr.t[[0, -1]]))  # over the whole run
    names = read_static(path, recording.joint_entity("elbow", "pressure") + "/limits", "SeriesLines:names")
    _, v = read_temporal(path, recording.joint_entity("elbow", "pressure") + "/limits", "Scalars:scalars")
    assert names == ["supply", "cavitation"] and v[0].tolist() == [hp.supply_pressure / 1e6, -0.05]
    # the fault window on the tracking plots: the line again where the fault is on, NaN (a gap) elsewhere
    for plot, column in (("angle", "q"), ("error", "error")):
        _, w = full_rows(path, recording.joint_entity("elbow", plot) + "/faults", len(tr))
        on = tr.col("elbow", "fault_0_bias") != 0
        np.testing.assert_array_equal(w[on, 0], tr.col("elbow", column)[on])
        assert np.all(np.isnan(w[~on, 0]))
    assert not any("/faults" in p and "shoulder" in p for p in entity_paths(path))  # not faulted


def test_a_comparison_identifies_its_runs(tmp_path):
    """Gains and headline metrics per run as properties, the RMS error in the error plot's legend, a difference
    to the first run, and near-identical runs flagged with their largest difference."""
    a, b = valve_trace(), valve_trace(phase=0.4)
    c = dataclasses.replace(a, columns={**a.columns, "elbow/q": a.col("elbow", "q") * (1 + 3e-6),
                                        "elbow/s": a.col("elbow", "s") * 10})  # a PD law's s: kd times
    ctx = recording.RunContext(gains={"elbow": {"K": 30.0, "kd": 10.0}})
    path = tmp_path / "cmp.rrd"
    write_recording(path, {"a": a, "b": b, "c": c}, scenarios={"a": ctx, "b": ctx, "c": ctx}, focus="elbow")
    props = properties(path)
    rms = float(np.sqrt(np.mean(b.col("elbow", "error") ** 2)))
    assert props["runs/b"]["elbow.gains.K"] == [30.0] and props["runs/b"]["elbow.rms_error"] == [pytest.approx(rms)]
    assert props["runs/b"]["elbow.peak_torque"] == [pytest.approx(np.max(np.abs(b.col("elbow", "applied"))))]
    assert read_static(path, recording.joint_entity("elbow", "error", "b"), "SeriesLines:names") == [
        f"b (rms {rms:.3g})"]
    names, d = full_rows(path, recording.joint_entity("elbow", "diff", "b"), len(b))
    assert names == ["b"]
    np.testing.assert_array_equal(d[:, 0], b.col("elbow", "q") - a.col("elbow", "q"))
    diff = float(np.max(np.abs(c.col("elbow", "q") - a.col("elbow", "q"))))
    rel = diff / float(np.max(np.abs(c.col("elbow", "q"))))
    assert props["indistinguishable_runs"]["pairs"] == [f"a ~ c: largest output difference {diff:.3g} in "
                                                        f"elbow/q ({rel:.2g} of its largest value)"]
    assert props["runs/c"]["indistinguishable_from"] == ["a"]
    text = [x for bt in _batches(path, "/c/events", "TextLog:text")
            for x in pc.list_flatten(bt.column("TextLog:text")).to_pylist()]
    assert text[0].startswith("c: indistinguishable from a (tolerance 0.0001): largest output difference")
    strings = blueprint_strings(path)
    assert any(x.startswith("arm: a solid, b orange ghost, c green ghost") for x in strings)  # no "solid;"


def test_events_merge_repeats_and_warn_of_saturation():
    from hydrosim.outputs.events import MAX_LISTED

    n = 4000
    t = np.arange(n) * 1e-3
    y = np.where((np.arange(n) // 200) % 2 == 1, 0.48, 0.2)  # 10 end-stop bounces of 0.2 s
    swash = np.where(t >= 3.0, 1.0, 0.5)
    geometry = (GeomSpec("elbow_cyl", "world", "tendon", (0.63, 1.10, 0.03), (0, 0, 0), (1, 0, 0, 0), (1, 1, 1, 1)),)
    tr = Trace("ev", t=t, columns={"elbow/piston_pos": y, "circuit/swash": swash}, joints=("elbow",),
               controllers={"elbow": "smcspo"}, geometry=geometry)
    ev = [(round(e.t, 3), e.level, e.text) for e in trace_events(tr)]
    bounces = [e for e in ev if "end-stop" in e[2]]
    assert len(bounces) == 1 and 10 > MAX_LISTED  # one entry for the ten, with their count and span
    assert bounces[0] == (0.2, "WARN", "elbow: cylinder end-stop contact: 10 times from 0.2 s to 4 s, 2 s in all")
    assert (3.0, "WARN", "power unit: pump at full displacement (saturated) starts") in ev


def _writes(code: str) -> dict:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=Path(__file__).resolve().parents[1])
    return eval(out.stdout.strip().splitlines()[-1])  # the dict the script prints last


LEAK = """
import os, sys, tempfile
import numpy as np
from hydrosim.outputs import recording
from hydrosim.core.trace import Trace
def threads(pid="self"):
    return len(os.listdir(f"/proc/{pid}/task"))
def rss_mib():
    return int(open("/proc/self/statm").read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
def trace(phase):
    t = np.arange(3000) * 1e-3
    cols = {f"elbow/{s}": np.sin(7 * t * (k + 1) + phase) for k, s in enumerate(("q", "ref", "error", "applied"))}
    return Trace("leak", t=t, columns=cols, joints=("elbow",), controllers={"elbow": "smc"})
d = tempfile.mkdtemp()
seen = []
for i in range(50):
    recording.write_recording(f"{d}/{i}.rrd", {"a": trace(0.0), "b": trace(1.0)})
    pid = recording.writer_pid()
    seen.append((threads(), rss_mib(), pid, threads(pid)))
print(dict(seen=seen, rerun="rerun" in sys.modules, files=len(os.listdir(d))))
"""


@pytest.mark.slow  # seconds of a real process or many runs: make test, not make check
def test_fifty_recordings_leave_threads_and_memory_bounded():
    """rerun-io/rerun#2116: each RecordingStream left OS threads and buffers behind (6 recordings: 6 -> 30
    threads). Recordings are written by the writer process (hydrosim.outputs.recording.sinks): the process that
    writes 50 never loads Rerun, its OS threads (counted from /proc/self/task) and memory stay flat, and the
    writer is replaced every WRITER_RECORDINGS recordings, which bounds its own threads."""
    from hydrosim.outputs.recording.sinks import WRITER_RECORDINGS

    got = _writes(LEAK)
    threads, rss, pids, writer_threads = zip(*got["seen"], strict=True)
    assert got["files"] == 50 and not got["rerun"]
    assert max(threads) == min(threads), threads  # no thread left behind by any recording
    assert rss[-1] - rss[9] < 10.0, rss  # MiB over the last 40 recordings (each holds ~0.4 MB of data)
    assert len(set(pids)) == 50 // WRITER_RECORDINGS + 1  # replaced after every WRITER_RECORDINGS
    assert max(writer_threads) <= writer_threads[0] + 2 * WRITER_RECORDINGS, writer_threads


def test_errors_in_the_writer_are_raised_here(tmp_path, trace):
    with pytest.raises(FileNotFoundError):
        write_recording(tmp_path / "missing" / "run.rrd", trace)
    bad = dataclasses.replace(trace, columns={**trace.columns, "nojoint": trace.t})
    with pytest.raises(ValueError, match="is not named '<joint>/<signal>'"):
        write_recording(tmp_path / "run.rrd", bad)
    assert os.listdir(tmp_path) == []
    assert recording.writer_pid() is not None  # and the writer still runs
