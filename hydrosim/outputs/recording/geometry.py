"""The 3D arm: each body's static geoms under it, its pose over time, the fixed geoms and a floor sized to the
whole workspace, and the hydraulic cylinders drawn from their spatial tendons (barrel from the base pin, rod
from the rod eye). Also the 3D view's eye, from the model's ``overview`` camera.

Rerun 0.46 notes (checked by running it): quaternions are x, y, z, w (MuJoCo's are w, x, y, z); transforms and
geometry are stored as float32.
"""

from __future__ import annotations

import warnings

import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb

from hydrosim.core.trace import GeomSpec, Trace
from hydrosim.outputs.recording.paths import ArrowBatch, entity_root, part, time_column

__all__ = ["GHOST_ALPHA", "POSE_PERIOD_S", "camera_eye", "log_arm", "pose_rows", "site_positions", "tendons",
           "workspace_radius"]

POSE_PERIOD_S = 0.02  # the 3D view's poses at most every 20 ms (50 frames/s); the plots keep every sample
FLOOR_MARGIN = 0.5  # m beyond the farthest point of the arm over the run
GHOST_ALPHA = 0.35
_PLANE_RGBA = (0.22, 0.24, 0.27, 1.0)  # a dark floor, so that the arm stands out
_STRIPS = rr.LineStrips3D.descriptor_strips()
VEC3 = pa.list_(pa.field("item", pa.float32(), nullable=False), 3)  # rr.components.LineStrip3DBatch's types
STRIP = pa.list_(pa.field("item", VEC3, nullable=False))


def arm_entity(prefix: str = "") -> str:
    return f"{entity_root(prefix)}/world/arm"


def _xyzw(quat_wxyz) -> np.ndarray:
    """MuJoCo (w, x, y, z) quaternion(s) to Rerun's (x, y, z, w), last axis."""
    q = np.asarray(quat_wxyz, dtype=np.float64)
    return q[..., [1, 2, 3, 0]]


def _rotate(quat_wxyz, v) -> np.ndarray:
    """Rotate the vector(s) ``v`` (..., 3) by the unit quaternion(s) (..., 4) w, x, y, z."""
    q = np.asarray(quat_wxyz, dtype=np.float64)
    w, u = q[..., :1], q[..., 1:]
    v = np.broadcast_to(np.asarray(v, dtype=np.float64), u.shape)
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


def _normalized(quat_wxyz) -> np.ndarray:
    q = np.asarray(quat_wxyz, dtype=np.float64)
    n = np.linalg.norm(q)
    return q / n if n > 0 else np.array([1.0, 0.0, 0.0, 0.0])


_DRAWN = ("box", "sphere", "ellipsoid", "cylinder", "capsule", "plane")
_NOT_GEOMS = ("tendon", "site", "camera")  # model_geometry's extra entries, drawn otherwise


def _geom_archetype(g: GeomSpec, rgba=None, plane_half: float = 2.0):
    """The Rerun archetype drawing one MuJoCo geom in its body frame, or None for unsupported types."""
    size = np.asarray(g.size, dtype=np.float64)
    pos = np.asarray(g.pos, dtype=np.float64)
    quat = _normalized(g.quat)
    rgba = g.rgba if rgba is None else rgba
    common = dict(quaternions=[_xyzw(quat)], colors=[np.asarray(rgba, dtype=np.float32)])
    solid = rr.components.FillMode.Solid
    if g.type == "box":
        return rr.Boxes3D(half_sizes=[size], centers=[pos], fill_mode=solid, **common)
    if g.type == "sphere":
        return rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], centers=[pos], fill_mode=solid, **common)
    if g.type == "ellipsoid":
        return rr.Ellipsoids3D(half_sizes=[size], centers=[pos], fill_mode=solid, **common)
    if g.type == "cylinder":
        # MuJoCo: radius, half-length along local z, centred. Rerun: total length, centred on z.
        return rr.Cylinders3D(lengths=[2.0 * size[1]], radii=[size[0]], centers=[pos], fill_mode=solid, **common)
    if g.type == "capsule":
        # Rerun's capsule runs from its origin to (0, 0, length): shift the centred MuJoCo capsule down its axis.
        base = pos - _rotate(quat, [0.0, 0.0, size[1]])
        return rr.Capsules3D(lengths=[2.0 * size[1]], radii=[size[0]], translations=[base], fill_mode=solid,
                             **common)
    if g.type == "plane":
        # A flat box; MuJoCo's size 0 means an infinite plane: drawn under the whole workspace.
        hx = size[0] if size[0] > 0 else plane_half
        hy = size[1] if size[1] > 0 else plane_half
        common["colors"] = [np.asarray(_PLANE_RGBA if rgba is g.rgba else rgba, dtype=np.float32)]
        return rr.Boxes3D(half_sizes=[[hx, hy, 0.0]], centers=[pos], fill_mode=solid, **common)
    return None


def workspace_radius(trace: Trace) -> float:
    """The farthest horizontal distance (m) from the world origin that any drawn geom reaches over the run."""
    reach: dict[str, float] = {}
    for g in trace.geometry:
        if g.type in _DRAWN and g.type != "plane":
            r = float(np.linalg.norm(g.pos)) + float(max(g.size))
            reach[g.body] = max(reach.get(g.body, 0.0), r)
    out = reach.get("world", 0.0)
    if len(trace) and trace.body_names:
        pos = np.asarray(trace.body_pos, dtype=np.float64)
        horizontal = np.linalg.norm(pos[..., :2], axis=-1).max(axis=0)
        for b, body in enumerate(trace.body_names):
            out = max(out, float(horizontal[b]) + reach.get(body, 0.0))
    return out


def log_geometry(rec: rr.RecordingStream, trace: Trace, prefix: str, ghost_rgb=None, floor: bool = True) -> None:
    arm = arm_entity(prefix)
    known = set(trace.body_names) | {"world"}
    skipped = []
    half = workspace_radius(trace) + FLOOR_MARGIN
    for i, g in enumerate(trace.geometry):
        if g.type in _NOT_GEOMS:
            continue
        if g.body not in known:
            skipped.append(g.name or f"geom_{i}")
            continue
        if ghost_rgb is not None and g.body == "world":
            continue  # the fixed parts (pedestal, floor) once, with the first run
        if g.type == "plane" and not floor:
            continue
        rgba = None if ghost_rgb is None else (*(c / 255 for c in ghost_rgb), GHOST_ALPHA)
        archetype = _geom_archetype(g, rgba, plane_half=half)
        if archetype is None:
            skipped.append(g.name or f"geom_{i}")
            continue
        rec.log(f"{arm}/{part(g.body)}/{part(g.name or f'geom_{i}')}", archetype, static=True)
    if skipped:
        warnings.warn(f"geoms not drawn (unsupported type, or on a body with no pose in the trace): {skipped}",
                      stacklevel=3)


def tendons(trace: Trace) -> list[tuple[GeomSpec, list[GeomSpec]]]:
    """(tendon, its sites in path order) for the tendons in the trace's geometry (see model_geometry)."""
    out = []
    for i, g in enumerate(trace.geometry):
        if g.type == "tendon":
            sites = []
            for h in trace.geometry[i + 1:]:
                if h.type != "site" or not h.name.startswith(f"{g.name}/"):
                    break
                sites.append(h)
            if len(sites) >= 2:
                out.append((g, sites))
    return out


def site_positions(trace: Trace, site: GeomSpec, rows=slice(None)) -> np.ndarray:
    """(n, 3) world positions of a site over the rows, from its body's poses and its position in the body."""
    if site.body == "world" or site.body not in trace.body_names:
        n = len(trace.t[rows])
        return np.broadcast_to(np.asarray(site.pos, dtype=np.float64), (n, 3)).copy()
    b = trace.body_names.index(site.body)
    pos = np.asarray(trace.body_pos, dtype=np.float64)[rows, b, :]
    quat = np.asarray(trace.body_quat, dtype=np.float64)[rows, b, :]
    return pos + _rotate(quat, site.pos)


def log_cylinders(rec, trace: Trace, prefix: str, rows, times, ghost_rgb=None) -> None:
    """Barrel (from the base pin along the axis, the retracted length less a clearance) and rod (from the rod
    eye back towards the base, as long) of every two-site tendon, as line strips over time."""
    found = tendons(trace)
    if not found or times is None:
        return
    barrels, rods, radii_b, radii_r = [], [], [], []
    for tendon, sites in found:
        a, b = site_positions(trace, sites[0], rows), site_positions(trace, sites[-1], rows)
        axis = b - a
        length = np.linalg.norm(axis, axis=1, keepdims=True)
        unit = axis / np.where(length > 0, length, 1.0)
        piece = 0.85 * float(tendon.size[0])  # the retracted length less a rod-eye clearance
        barrels.append(np.stack([a, a + unit * piece], axis=1))
        rods.append(np.stack([b, b - unit * piece], axis=1))
        width = float(tendon.size[2]) or 0.02
        radii_b.append(max(2.0 * width, 0.04))
        radii_r.append(width * 0.8)
    n, k = len(barrels[0]), len(barrels)
    root = f"{entity_root(prefix)}/world/cylinders"
    barrel_rgb = ghost_rgb or (70, 110, 160)
    rod_rgb = ghost_rgb or (215, 215, 222)
    alpha = int(255 * GHOST_ALPHA) if ghost_rgb else 255
    for name, strips, radii, rgb in (("barrel", barrels, radii_b, barrel_rgb), ("rod", rods, radii_r, rod_rgb)):
        rec.log(f"{root}/{name}", rr.LineStrips3D.from_fields(radii=radii, colors=[(*rgb, alpha)] * k,
                                                              labels=[t.name for t, _ in found] if name == "barrel"
                                                              else None), static=True)
        pts = np.ascontiguousarray(np.stack(strips, axis=1), dtype=np.float32).reshape(-1)  # (n, k, 2, 3)
        vec3 = pa.FixedSizeListArray.from_arrays(pa.array(pts, pa.float32()), type=VEC3)
        strip = pa.ListArray.from_arrays(pa.array(np.arange(0, 2 * n * k + 1, 2, dtype=np.int32)), vec3,
                                         type=STRIP)
        rec.send_columns(f"{root}/{name}", indexes=[times], columns=[rr.ComponentColumn(
            _STRIPS, ArrowBatch(_STRIPS, strip), offsets=np.arange(0, n * k + 1, k, dtype=np.int32))])


def camera_eye(trace: Trace, name: str = "overview") -> rrb.EyeControls3D | None:
    """The 3D view's eye from the model's camera ``name`` (else its first camera), on a world-fixed camera."""
    cams = [g for g in trace.geometry if g.type == "camera"]
    cam = next((g for g in cams if g.name == name), cams[0] if cams else None)
    if cam is None:
        return None
    q = _normalized(cam.quat)
    pos = np.asarray(cam.pos, dtype=np.float64)
    if cam.body != "world" and cam.body in trace.body_names and len(trace):
        b = trace.body_names.index(cam.body)
        bq = np.asarray(trace.body_quat[0, b], dtype=np.float64)
        pos = np.asarray(trace.body_pos[0, b]) + _rotate(bq, pos)
        w1, v1 = bq[0], bq[1:]
        w2, v2 = q[0], q[1:]
        q = np.concatenate(([w1 * w2 - v1 @ v2], w1 * v2 + w2 * v1 + np.cross(v1, v2)))
    forward, up = -_rotate(q, [0.0, 0.0, 1.0]), _rotate(q, [0.0, 1.0, 0.0])
    distance = float(np.linalg.norm(pos)) or 1.0
    return rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital, position=pos, look_target=pos + forward * distance,
                             eye_up=up)




def pose_rows(t: np.ndarray) -> slice:
    """The rows of the 3D view's poses: every k-th sample, k the largest with k*dt <= POSE_PERIOD_S."""
    if len(t) < 2:
        return slice(None)
    dt = float(t[1] - t[0])
    return slice(None, None, max(1, int(POSE_PERIOD_S / dt + 1e-9)) if dt > 0 else 1)


def log_arm(rec, trace: Trace, prefix: str, *, static_geometry: bool, ghost_rgb=None, floor: bool = True) -> None:
    """The run's arm: static geoms (with ``static_geometry``), each moving body's pose at the pose rows, and the
    cylinders."""
    if static_geometry and (trace.geometry or trace.body_names):
        log_geometry(rec, trace, prefix, ghost_rgb=ghost_rgb, floor=floor)
    n, nbody = len(trace), len(trace.body_names)
    rows = pose_rows(trace.t)
    ptimes = time_column(trace.t[rows]) if n else None
    if nbody and n:
        pos = np.asarray(trace.body_pos, dtype=np.float64)
        quat = np.asarray(trace.body_quat, dtype=np.float64)
        if pos.shape != (n, nbody, 3) or quat.shape != (n, nbody, 4):
            raise ValueError(f"body_pos {pos.shape} / body_quat {quat.shape} do not match {n} rows x {nbody} bodies")
        arm = arm_entity(prefix)
        xyzw = _xyzw(quat[rows])
        for b, body in enumerate(trace.body_names):
            if body == "world":
                continue
            rec.send_columns(f"{arm}/{part(body)}", indexes=[ptimes],
                             columns=rr.Transform3D.columns(translation=pos[rows, b, :], quaternion=xyzw[:, b, :]))
    if n:
        log_cylinders(rec, trace, prefix, rows, ptimes, ghost_rgb=ghost_rgb)
