"""Tests of the recording's 3D scene (hydrosim.outputs.recording.geometry): body poses, geometry, cylinders, camera."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from recording_support import SQ, entity_paths, make_trace, read_static, read_temporal, rotate, rrd_batches

from hydrosim.core.trace import GeomSpec, Trace
from hydrosim.outputs import recording
from hydrosim.outputs.recording import sim_time_ns, write_recording


@pytest.fixture
def trace() -> Trace:
    return make_trace()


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
        batches = rrd_batches(path, f"/run/world/cylinders/{part}", "LineStrips3D:strips")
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
