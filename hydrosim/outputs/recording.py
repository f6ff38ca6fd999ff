"""Rerun output: Traces as a Rerun recording (.rrd file or live viewer), laid out for a control engineer.

Everything here is a pure function of the Trace(s) (and, when given, their scenarios, for facts and the
observer's nominal plant) and is never called inside the simulation step loop. Temporal data is logged in
batches with ``send_columns`` (one call per entity), never per sample. The layout is in docs/recordings.md.

Every recording is a comparison: a single run is a comparison of one, labelled ``run``. Under each run's
root ``/<label>`` (escaped):

- ``joints/<joint>/<plot>``: the run's series of one plot (:func:`hydrosim.outputs.layout.joint_plots`), several
  ``rr.Scalars`` per row in one entity, in display units, named and coloured by a static ``rr.SeriesLines``;
  ``joints/<joint>/<plot>/given``: the plot's inputs (ref, disturbance); ``joints/<joint>/other``: every other
  column of the joint, in SI units (not in a view). The constants g, x0 are recording properties instead.
- ``world/arm/<body>``: a ``rr.Transform3D`` per pose sample (world pose of each moving body, at most every
  :data:`POSE_PERIOD_S`), with the body's static geoms under it; ``world/arm/world``: the fixed geoms and the
  floor (sized to the whole workspace; the first run only); ``world/cylinders/barrel`` and ``.../rod``: the
  hydraulic cylinders, from their tendon's sites (barrel from the base pin, rod from the rod eye).
- ``events``: ``rr.TextLog`` entries (:func:`hydrosim.outputs.events.trace_events`).

Recording properties: ``scenario`` (name, joints, controllers, focus joint, samples, status, ...) and
``run <label>`` per run (controllers, status, the valve constants g and x0, identical runs). The application id
is ``hydrosim-<scenario>-<digest of the layout>``: the viewer keeps one layout per application id, so two
recordings share one only when their entity paths and views are the same.

Rerun 0.46 notes (checked by running it): quaternions are x, y, z, w (MuJoCo's are w, x, y, z); transforms
and geometry are stored as float32, scalars as float64; times are handed over as int64 nanoseconds (rounded
here; 0.41 truncated float seconds, 0.46 rounds them too); ``rec.save(path, default_blueprint=bp)`` stores the
blueprint in the file (about 5 kB a view: most of a short run's file); ``rec.disconnect()`` writes the footer;
``rec.send_recording_name`` names the recording in the viewer; the viewer's default aggregation of a line
plot averages the points that share a pixel column, so an entity whose rows were thinned has it switched off.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import warnings
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from uuid import uuid4

import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb

from hydrosim.outputs.events import trace_events
from hydrosim.outputs.layout import (
    CIRCUIT,
    CONSTANTS,
    Plot,
    constant_flags,
    focus_joint,
    groups,
    identical_runs,
    is_held,
    joint_order,
    joint_plots,
)
from hydrosim.outputs.trace import GeomSpec, Trace

__all__ = [
    "SINGLE_LABEL",
    "TIMELINE",
    "LiveViewer",
    "layout_application_id",
    "blueprint",
    "entity_root",
    "identical_runs",
    "joint_entity",
    "log_trace",
    "recording_name",
    "sim_time_ns",
    "write_recording",
]

TIMELINE = "sim_time"
SINGLE_LABEL = "run"  # the label of a single run: a comparison of one
POSE_PERIOD_S = 0.02  # the 3D view's poses at most every 20 ms (50 frames/s); the plots keep every sample
_FLOOR_MARGIN = 0.5  # m beyond the farthest point of the arm over the run
_GHOST_ALPHA = 0.35


# --------------------------------------------------------------------------------------------- paths
def _part(name: str) -> str:
    return rr.escape_entity_path_part(str(name))


def entity_root(prefix: str = "") -> str:
    """``"/<prefix>"`` (escaped; a prefix may hold ``/`` separators), ``"/run"`` for no prefix."""
    parts = [p for p in str(prefix).split("/") if p] or [SINGLE_LABEL]
    return "".join("/" + _part(p) for p in parts)


def joint_entity(joint: str, plot: str, prefix: str = "") -> str:
    """The entity path of a joint's plot (``given``: its inputs, at ``<plot>/given``) or ``other`` entity."""
    return f"{entity_root(prefix)}/joints/{_part(joint)}/{_part(plot)}"


def _arm_entity(prefix: str = "") -> str:
    return f"{entity_root(prefix)}/world/arm"


def _split_column(name: str) -> tuple[str, str]:
    joint, sep, signal = name.partition("/")
    if not sep or not joint or not signal:
        raise ValueError(f"trace column {name!r} is not named '<joint>/<signal>'")
    return joint, signal


def sim_time_ns(t: np.ndarray) -> np.ndarray:
    """Sample times (s) as int64 nanoseconds, rounded to nearest (what the ``sim_time`` index holds)."""
    return np.rint(np.asarray(t, dtype=np.float64) * 1e9).astype(np.int64)


def _time_column(t: np.ndarray) -> rr.TimeColumn:
    return rr.TimeColumn(TIMELINE, duration=sim_time_ns(t).astype("timedelta64[ns]"))


# ------------------------------------------------------------------------------------------ geometry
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


def _log_geometry(rec: rr.RecordingStream, trace: Trace, prefix: str, ghost_rgb=None, floor: bool = True) -> None:
    arm = _arm_entity(prefix)
    known = set(trace.body_names) | {"world"}
    skipped = []
    half = workspace_radius(trace) + _FLOOR_MARGIN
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
        rgba = None if ghost_rgb is None else (*(c / 255 for c in ghost_rgb), _GHOST_ALPHA)
        archetype = _geom_archetype(g, rgba, plane_half=half)
        if archetype is None:
            skipped.append(g.name or f"geom_{i}")
            continue
        rec.log(f"{arm}/{_part(g.body)}/{_part(g.name or f'geom_{i}')}", archetype, static=True)
    if skipped:
        warnings.warn(f"geoms not drawn (unsupported type, or on a body with no pose in the trace): {skipped}",
                      stacklevel=3)


def _tendons(trace: Trace) -> list[tuple[GeomSpec, list[GeomSpec]]]:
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


def _log_cylinders(rec, trace: Trace, prefix: str, rows, times, ghost_rgb=None) -> None:
    """Barrel (from the base pin along the axis, the retracted length less a clearance) and rod (from the rod
    eye back towards the base, as long) of every two-site tendon, as line strips over time."""
    tendons = _tendons(trace)
    if not tendons or times is None:
        return
    barrels, rods, radii_b, radii_r = [], [], [], []
    for tendon, sites in tendons:
        a, b = site_positions(trace, sites[0], rows), site_positions(trace, sites[-1], rows)
        axis = b - a
        length = np.linalg.norm(axis, axis=1, keepdims=True)
        unit = axis / np.where(length > 0, length, 1.0)
        part = 0.85 * float(tendon.size[0])  # the retracted length less a rod-eye clearance
        barrels.append(np.stack([a, a + unit * part], axis=1))
        rods.append(np.stack([b, b - unit * part], axis=1))
        width = float(tendon.size[2]) or 0.02
        radii_b.append(max(2.0 * width, 0.04))
        radii_r.append(width * 0.8)
    n, k = len(barrels[0]), len(barrels)
    root = f"{entity_root(prefix)}/world/cylinders"
    barrel_rgb = ghost_rgb or (70, 110, 160)
    rod_rgb = ghost_rgb or (215, 215, 222)
    alpha = int(255 * _GHOST_ALPHA) if ghost_rgb else 255
    for name, strips, radii, rgb in (("barrel", barrels, radii_b, barrel_rgb), ("rod", rods, radii_r, rod_rgb)):
        rec.log(f"{root}/{name}", rr.LineStrips3D.from_fields(radii=radii, colors=[(*rgb, alpha)] * k,
                                                              labels=[t.name for t, _ in tendons] if name == "barrel"
                                                              else None), static=True)
        pts = np.ascontiguousarray(np.stack(strips, axis=1), dtype=np.float32).reshape(-1)  # (n, k, 2, 3)
        vec3 = pa.FixedSizeListArray.from_arrays(pa.array(pts, pa.float32()), type=_VEC3)
        strip = pa.ListArray.from_arrays(pa.array(np.arange(0, 2 * n * k + 1, 2, dtype=np.int32)), vec3,
                                         type=_STRIP)
        rec.send_columns(f"{root}/{name}", indexes=[times], columns=[rr.ComponentColumn(
            _STRIPS, _ArrowBatch(_STRIPS, strip), offsets=np.arange(0, n * k + 1, k, dtype=np.int32))])


def _camera_eye(trace: Trace, name: str = "overview") -> rrb.EyeControls3D | None:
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


# --------------------------------------------------------------------------------------------- log
# tab10 without its grey: one colour per run (and per series within a plot of a single run)
_PALETTE = ((31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75),
            (227, 119, 194), (188, 189, 34), (23, 190, 207))
_GIVEN = ((200, 200, 200), (140, 140, 140))  # inputs (ref, disturbance): greys
_PLANE_RGBA = (0.22, 0.24, 0.27, 1.0)  # a dark floor, so that the arm stands out


def _tint(rgb, k: int) -> tuple[int, int, int]:
    """The k-th shade of a run's colour: itself, lighter, darker, ..."""
    f = (0.0, 0.5, -0.4, 0.75, -0.6)[k % 5]
    if f >= 0:
        return tuple(int(c + (255 - c) * f) for c in rgb)
    return tuple(int(c * (1 + f)) for c in rgb)


def run_color(run_index: int) -> tuple[int, int, int]:
    return _PALETTE[run_index % len(_PALETTE)]


class _ArrowBatch:
    """A prebuilt Arrow array with its descriptor: Rerun's public ``ComponentBatchLike`` interface.

    Logging through it skips the archetype constructors and their per-call conversions; the arrays built here
    have exactly the Arrow types the archetypes produce (checked in tests/test_recording.py).
    """

    __slots__ = ("_descriptor", "_array")

    def __init__(self, descriptor: rr.ComponentDescriptor, array: pa.Array) -> None:
        self._descriptor = descriptor
        self._array = array

    def component_descriptor(self) -> rr.ComponentDescriptor:
        return self._descriptor

    def as_arrow_array(self) -> pa.Array:
        return self._array


_SCALARS = rr.Scalars.descriptor_scalars()
_SERIES_NAMES = rr.SeriesLines.descriptor_names()
_SERIES_COLORS = rr.SeriesLines.descriptor_colors()
_STRIPS = rr.LineStrips3D.descriptor_strips()
_VEC3 = pa.list_(pa.field("item", pa.float32(), nullable=False), 3)  # rr.components.LineStrip3DBatch's types
_STRIP = pa.list_(pa.field("item", _VEC3, nullable=False))


def _rgba_u32(rgb: tuple[int, int, int]) -> int:
    """Rerun's packed colour: 0xRRGGBBAA, opaque."""
    r, g, b = rgb
    return (r << 24) | (g << 16) | (b << 8) | 0xFF


def _series_values(trace: Trace, joint: str, s, nominal) -> np.ndarray:
    col = trace.col
    if s.derive == "spool_u":
        return col(joint, "x0") + col(joint, "u") / col(joint, "g")
    if s.derive == "d_true":
        J, B = nominal
        return J * col(joint, "qdd") + B * col(joint, "qd") - col(joint, "u")
    return np.asarray(col(joint, s.column), dtype=np.float64) * s.scale


def _merge_identical(names: list[str], colors: list, values: list[np.ndarray]):
    """One line for series with bit-identical values (e.g. y = q without sensor effects, u = applied below the
    torque limit), named ``"a = b"``: the same picture, and no data logged twice."""
    out_names, out_colors, out_values, seen = [], [], [], []
    for name, color, v in zip(names, colors, values, strict=True):
        key = np.asarray(v, dtype=np.float64).tobytes()
        if key in seen:
            i = seen.index(key)
            out_names[i] = f"{out_names[i]} = {name.split(': ', 1)[-1]}"
            continue
        seen.append(key)
        out_names.append(name)
        out_colors.append(color)
        out_values.append(v)
    return out_names, out_colors, out_values


def _send_series(rec, path: str, names: list[str], colors: list, values: list[np.ndarray], t, times, n: int,
                 series_lines: bool, thin: bool = True) -> None:
    k = len(names)
    block = np.column_stack(values).astype(np.float64, copy=False) if n else None
    keep = (changing_rows(block) if thin else np.ones(n, dtype=bool)) if n else None
    m = int(np.count_nonzero(keep)) if n else 0
    if series_lines:
        batches = [_ArrowBatch(_SERIES_NAMES, pa.array(names, pa.utf8())),
                   _ArrowBatch(_SERIES_COLORS, pa.array([_rgba_u32(c) for c in colors], pa.uint32()))]
        if m < n:
            # rows were thinned: the viewer's default aggregation (averaging the points that share a pixel
            # column) would turn a step into a ramp across the thinned gap
            batches += list(rr.SeriesLines(aggregation_policy="Off").as_component_batches())
        rec.log(path, batches, static=True)
    if n:
        flat = block[keep].reshape(-1) if m < n else block.reshape(-1)
        rec.send_columns(path, indexes=[times if m == n else _time_column(t[keep])], columns=[rr.ComponentColumn(
            _SCALARS, _ArrowBatch(_SCALARS, pa.array(flat, pa.float64())), offsets=np.arange(0, m * k + 1, k,
                                                                                             dtype=np.int32))])


def changing_rows(block: np.ndarray) -> np.ndarray:
    """The rows to keep of (n, k) values drawn as lines: the first and last, and every row that differs from the
    row before or after it. The rows dropped lie inside runs of equal rows, which the kept ends of the run
    draw as the same flat line (held values, flags, constant inputs)."""
    n = len(block)
    keep = np.ones(n, dtype=bool)
    if n > 2:
        same = np.all((block[1:] == block[:-1]) | (np.isnan(block[1:]) & np.isnan(block[:-1])), axis=1)
        keep[1:-1] = ~(same[:-1] & same[1:])
    return keep


def _nominal(scenario, joint: str):
    if scenario is None:
        return None
    try:
        return scenario.joint(joint).nominal_plant
    except (KeyError, AttributeError):
        return None


def _constant(col: np.ndarray) -> bool:
    return len(col) > 0 and bool(np.all(col == col[0]))


def pose_rows(t: np.ndarray) -> slice:
    """The rows of the 3D view's poses: every k-th sample, k the largest with k*dt <= POSE_PERIOD_S."""
    if len(t) < 2:
        return slice(None)
    dt = float(t[1] - t[0])
    return slice(None, None, max(1, int(POSE_PERIOD_S / dt + 1e-9)) if dt > 0 else 1)


def log_trace(
    rec: rr.RecordingStream, trace: Trace, prefix: str = "", *, static_geometry: bool = True, run_index: int = 0,
    series_lines: bool = True, compare: bool = False, shared: Iterable[str] = (), scenario=None,
    events: bool = True, flags_constant: Mapping[str, Sequence[str]] | None = None, live: bool = False,
    legend_label: str | None = None,
) -> None:
    """Log ``trace`` into ``rec`` under ``/<prefix>`` (``/run`` when empty): its plots' series, the other
    columns, the 3D arm, cylinders and events (see the module docstring).

    ``compare``: a run of a comparison (legend names ``"<prefix>: <series>"``, the run's colour, a ghosted arm
    after the first run); ``shared``: the columns ``"<joint>/<signal>"`` of inputs that are bit-identical in
    every run of the comparison (named without the prefix, grey). Calling it again with later rows of the same
    run appends to the timeline (pass ``static_geometry=False``, ``series_lines=False`` and ``events=False``
    after the first chunk, and ``live=True`` for every chunk: no row thinning, no merging of identical series).
    """
    n = len(trace)
    label = legend_label or entity_root(prefix).lstrip("/").replace("\\", "")
    shared = set(shared)
    times = _time_column(trace.t) if n else None
    base = run_color(run_index)
    if flags_constant is None:  # a chunk of a live run: every flag is drawn
        flags_constant = {}
    for joint in groups(trace):
        signals = trace.signals(joint)
        nominal = _nominal(scenario, joint) if joint != CIRCUIT else None
        plots = joint_plots(joint, signals, nominal, constant=flags_constant.get(joint, ()))
        for plot in plots:
            series_all = [s for s in plot.series if s.primary or not compare]
            # a single run: its inputs in the plot's entity (one time index fewer); a comparison: apart, so
            # that an input the same in every run is shown once
            own = [s for s in series_all if not (compare and s.given)]
            given = [s for s in series_all if compare and s.given]
            for part, series in (("", own), ("/given", given)):
                if not series:
                    continue
                names, colors = [], []
                for k, s in enumerate(series):
                    common = s.given and f"{joint}/{s.column}" in shared
                    names.append(s.name if not compare or common else f"{label}: {s.name}")
                    if s.given:
                        colors.append(_GIVEN[k % 2] if (common or not compare) else _tint(base, 2 + k))
                    else:
                        colors.append(_tint(base, k) if compare else _PALETTE[k % len(_PALETTE)])
                values = [_series_values(trace, joint, s, nominal) for s in series] if n else []
                if n and not live:  # a live chunk keeps every series (later chunks must match the first)
                    names, colors, values = _merge_identical(names, colors, values)
                _send_series(rec, joint_entity(joint, plot.key, prefix) + part, names, colors, values, trace.t, times,
                             n, series_lines, thin=not live)

    ghost = run_color(run_index) if compare and run_index > 0 else None
    if static_geometry and (trace.geometry or trace.body_names):
        _log_geometry(rec, trace, prefix, ghost_rgb=ghost, floor=run_index == 0)

    nbody = len(trace.body_names)
    rows = pose_rows(trace.t)
    ptimes = _time_column(trace.t[rows]) if n else None
    if nbody and n:
        pos = np.asarray(trace.body_pos, dtype=np.float64)
        quat = np.asarray(trace.body_quat, dtype=np.float64)
        if pos.shape != (n, nbody, 3) or quat.shape != (n, nbody, 4):
            raise ValueError(f"body_pos {pos.shape} / body_quat {quat.shape} do not match {n} rows x {nbody} bodies")
        arm = _arm_entity(prefix)
        xyzw = _xyzw(quat[rows])
        for b, body in enumerate(trace.body_names):
            if body == "world":
                continue
            rec.send_columns(f"{arm}/{_part(body)}", indexes=[ptimes],
                             columns=rr.Transform3D.columns(translation=pos[rows, b, :], quaternion=xyzw[:, b, :]))
    if n:
        _log_cylinders(rec, trace, prefix, rows, ptimes, ghost_rgb=ghost)
    if events:
        _log_events(rec, trace, prefix, scenario)


def _hydraulics(scenario) -> dict:
    out = {}
    for j in getattr(scenario, "joints", ()):
        params = getattr(j.actuator, "params", None)
        if isinstance(params, Mapping) and "hydraulics" in params:
            out[j.name] = params["hydraulics"]
    return out


def _log_events(rec, trace: Trace, prefix: str, scenario=None, extra: Sequence[tuple[float, str, str]] = ()):
    events = [(e.t, e.level, e.text) for e in trace_events(trace, _hydraulics(scenario))] + list(extra)
    if not events:
        return
    events.sort(key=lambda e: e[0])
    label = entity_root(prefix).lstrip("/").replace("\\", "")
    rec.send_columns(f"{entity_root(prefix)}/events", indexes=[_time_column(np.array([e[0] for e in events]))],
                     columns=rr.TextLog.columns(text=[f"{label}: {e[2]}" for e in events],
                                                level=[e[1] for e in events]))


# --------------------------------------------------------------------------------------- blueprint
def _joint_signals(traces: Iterable[Trace]) -> dict[str, list[str]]:
    """joint -> signals (union over the traces, in first-seen order); joints in model order."""
    out: dict[str, list[str]] = {}
    for tr in traces:
        for j in tr.joints:
            out.setdefault(j, [])
        for name in tr.columns:
            joint, signal = _split_column(name)
            sigs = out.setdefault(joint, [])
            if signal not in sigs:
                sigs.append(signal)
    return out


def shared_inputs(traces: Mapping[str, Trace]) -> set[str]:
    """The input columns (ref, disturbance) that are bit-identical in every run."""
    trs = list(traces.values())
    out = set()
    for name in trs[0].columns:
        if name.rpartition("/")[2] not in ("ref", "disturbance"):
            continue
        first = np.asarray(trs[0].columns[name]).tobytes()
        if all(name in tr.columns and np.asarray(tr.columns[name]).tobytes() == first for tr in trs[1:]):
            out.add(name)
    return out


def _as_mapping(traces: Trace | Mapping[str, Trace]) -> dict[str, Trace]:
    if isinstance(traces, Trace):
        return {"": traces}
    if not isinstance(traces, Mapping) or not traces:
        raise TypeError("traces must be a Trace or a non-empty Mapping prefix -> Trace")
    out = {}
    for prefix, tr in traces.items():
        if not isinstance(tr, Trace):
            raise TypeError(f"traces[{prefix!r}] is not a Trace")
        out[str(prefix)] = tr
    return out


def _scenario_for(scenarios, prefix: str):
    if scenarios is None or not isinstance(scenarios, Mapping):
        return scenarios
    return scenarios.get(prefix)


def _tab_name(joint: str, mapping: Mapping[str, Trace], held: bool) -> str:
    ctrls = list(dict.fromkeys(tr.controllers.get(joint, "?") for tr in mapping.values() if joint in tr.joints))
    text = f"{joint}: {' vs '.join(ctrls)}" if len(ctrls) <= 3 else f"{joint}: {len(ctrls)} controllers"
    return f"{text} (held)" if held else text


def _layout(mapping: dict[str, Trace], focus: str | None, scenarios=None) -> list[tuple[str, str, list[Plot]]]:
    """(joint, tab name, plots) in tab order."""
    signals = _joint_signals(mapping.values())
    out = []
    for joint in joint_order(mapping, focus):
        nominal = next((_nominal(_scenario_for(scenarios, p), joint) for p in mapping
                        if _nominal(_scenario_for(scenarios, p), joint) is not None), None)
        plots = joint_plots(joint, signals.get(joint, []), nominal,
                            constant=constant_flags(list(mapping.values()), joint))
        held = all(is_held(tr, joint) for tr in mapping.values() if joint in tr.joints)
        out.append((joint, _tab_name(joint, mapping, held), plots))
    return out


def blueprint(trace: Trace | Mapping[str, Trace], prefixes: Sequence[str] = ("",), *, focus: str | None = None,
              scenarios=None) -> rrb.Blueprint:
    """The default layout: the 3D arm over the events, beside one tab per joint, each a grid of plots.

    Tabs: the joint the recording is about first (``focus``, else a faulted one, else the first driven one:
    :func:`hydrosim.outputs.layout.focus_joint`), the joints held still last. Each plot overlays every run,
    one colour per run; an input bit-identical in every run (ref, disturbance) is shown once. ``trace`` may be
    a Mapping prefix -> Trace (as given to :func:`write_recording`); its keys are then the prefixes.
    """
    if isinstance(trace, Mapping):
        mapping = _as_mapping(trace)
    else:
        mapping = {p: trace for p in (list(prefixes) or [""])}
    labels = list(mapping)
    shared = shared_inputs(mapping) if len(mapping) > 1 else set()
    twins = {b for _, b in identical_runs(mapping)} if len(mapping) > 1 else set()
    drawn = [p for p in labels if p not in twins]  # a run bit-identical to an earlier one: its lines are that one's
    tabs = []
    for joint, name, plots in _layout(mapping, focus, scenarios):
        views = []
        for plot in plots:
            contents = []
            for p in drawn:
                if len(labels) == 1 or any(not s.given for s in plot.series):
                    contents.append(f"+ {joint_entity(joint, plot.key, p)}")
            for i, p in enumerate(drawn if len(labels) > 1 else []):
                given = [s for s in plot.series if s.given]
                if given and (i == 0 or not all(f"{joint}/{s.column}" in shared for s in given)):
                    contents.append(f"+ {joint_entity(joint, plot.key, p)}/given")
            lines = len(contents) if len(labels) > 1 else len(plot.series)
            # a legend at the top right, out of the start-up transients; none for one line (the title names it)
            legend = rrb.PlotLegend(corner=rrb.Corner2D.RightTop, visible=True) if lines > 1 else None
            views.append(rrb.TimeSeriesView(name=plot.title, origin="/", contents=contents, plot_legend=legend))
        if views:
            columns = 2 if len(views) <= 4 else 3 if len(views) <= 9 else 4  # at most three rows: readable axes
            tabs.append(rrb.Grid(*views, grid_columns=columns, name=name))
    first = next(iter(mapping.values()))
    eye = _camera_eye(first)
    if len(labels) > 1:
        arm_name = f"arm: {labels[0]} solid; " + ", ".join(f"{p} ghost" for p in drawn[1:])
    else:
        arm_name = "arm (overview camera)"
    arm = rrb.Spatial3DView(name=arm_name, origin="/", contents=[f"+ {entity_root(p)}/world/**" for p in drawn],
                            eye_controls=eye)
    log = rrb.TextLogView(name="events", origin="/", contents=[f"+ {entity_root(p)}/events" for p in labels])
    left = rrb.Vertical(arm, log, row_shares=[3, 1])
    if len(tabs) > 1:
        layout = rrb.Horizontal(left, rrb.Tabs(*tabs, active_tab=0), column_shares=[1, 2])
    else:  # one joint: its grid (the plots' titles name the joint)
        layout = rrb.Horizontal(left, *tabs, column_shares=[1, 2]) if tabs else left
    return rrb.Blueprint(layout, rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(state="collapsed", timeline=TIMELINE))


def layout_application_id(mapping: Mapping[str, Trace], focus: str | None = None, scenarios=None) -> str:
    """``hydrosim-<scenario>-<digest>``: the digest of the entity paths and views (the viewer's layout key)."""
    mapping = _as_mapping(mapping)
    parts = [repr(list(mapping))]
    for joint, name, plots in _layout(mapping, focus, scenarios):
        parts.append(repr((joint, name, [(p.key, p.title, [s.name for s in p.series]) for p in plots])))
    digest = hashlib.sha1("\n".join(parts).encode()).hexdigest()[:10]
    scen = next(iter(mapping.values())).scenario or "run"
    return f"hydrosim-{scen}-{digest}"


def recording_name(mapping: Mapping[str, Trace], focus: str | None = None) -> str:
    """``<scenario>: <joint> <controller>, ...`` for a run; ``<scenario>: <joint> <a> vs <b> ...`` for a
    comparison."""
    mapping = _as_mapping(mapping)
    first = next(iter(mapping.values()))
    if len(mapping) == 1:
        order = joint_order(mapping, focus)
        return f"{first.scenario}: " + ", ".join(f"{j} {first.controllers.get(j, '?')}" for j in order)
    joint = focus_joint(mapping, focus)
    return f"{first.scenario}: {joint} " + " vs ".join(mapping)


def _facts(mapping: dict[str, Trace], focus: str | None, scenarios) -> dict:
    first = next(iter(mapping.values()))
    facts = {"name": first.scenario, "recording": recording_name(mapping, focus),
             "focus_joint": focus_joint(mapping, focus) or "", "joints": list(first.joints),
             "runs": [p or SINGLE_LABEL for p in mapping], "samples": len(first)}
    if len(first) >= 2:
        facts["sample_period_s"] = float(first.t[1] - first.t[0])
        facts["duration_s"] = float(first.t[-1] - first.t[0] + facts["sample_period_s"])
    sc = _scenario_for(scenarios, next(iter(mapping)))
    if sc is not None:
        facts.update(physics_dt_s=float(sc.physics_dt), requested_duration_s=float(sc.duration), seed=int(sc.seed),
                     integrator=str(sc.integrator), plant=str(getattr(sc.plant, "name", "")))
        for j in sc.joints:
            facts[f"{j.name}.control_dt_s"] = float(j.control_dt)
            facts[f"{j.name}.actuator"] = str(getattr(j.actuator, "kind", ""))
            if j.faults:
                facts[f"{j.name}.faults"] = [f"{f.kind}" for f in j.faults]
    if focus:
        facts["compared_joint"] = focus
    return facts


def _run_facts(tr: Trace, identical_to: list[str]) -> dict:
    out = {"status": tr.status}
    if tr.message:
        out["message"] = tr.message
    for j in tr.joints:
        out[f"{j}.controller"] = tr.controllers.get(j, "")
        for flag in constant_flags([tr], j):
            out[f"{j}.{flag} (constant)"] = float(tr.col(j, flag)[0])
        for c in CONSTANTS:
            col = tr.columns.get(f"{j}/{c}")
            if col is not None and _constant(col):
                out[f"{j}.{c}"] = float(col[0])
    if identical_to:
        out["identical_to"] = identical_to
    return out


def _send_properties(rec, mapping, focus, scenarios, pairs) -> None:
    rec.send_property("scenario", rr.AnyValues(**_facts(mapping, focus, scenarios)))
    for prefix, tr in mapping.items():
        label = prefix or SINGLE_LABEL
        twins = [a if b == prefix else b for a, b in pairs if prefix in (a, b)]
        rec.send_property(f"runs/{label}", rr.AnyValues(**_run_facts(tr, twins)))
    if pairs:
        rec.send_property("identical_runs", rr.AnyValues(pairs=[f"{a} = {b}" for a, b in pairs]))


# ------------------------------------------------------------------------------------------- files
def write_recording(
    path: str | os.PathLike[str], traces: Trace | Mapping[str, Trace], *, application_id: str | None = None,
    scenarios=None, focus: str | None = None,
) -> str:
    """Write the trace(s) as one .rrd file at ``path`` and return its (fresh, uuid4) recording id.

    A Mapping is prefix -> Trace, all overlaid in the one recording. ``scenarios``: the Scenario (or prefix ->
    Scenario) of the run(s), for the facts and the observer's nominal plant (D_true); ``focus``: the joint the
    recording is about (e.g. the compared joint). ``application_id``: default :func:`application_id`. The
    default blueprint is stored in the file. The file is written to a temporary file in the same directory,
    finalised, then moved onto ``path`` with ``os.replace``; on any error the temporary file is removed and
    ``path`` is untouched. (No fsync, which cost ~9 ms a file: a run can be repeated from its scenario.toml.)
    """
    mapping = _as_mapping(traces)
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    bp = blueprint(mapping, focus=focus, scenarios=scenarios)
    app = application_id or layout_application_id(mapping, focus, scenarios)
    recording_id = str(uuid4())
    compare = len(mapping) > 1
    pairs = identical_runs(mapping) if compare else []
    shared = shared_inputs(mapping) if compare else set()
    flags_constant = {j: constant_flags(list(mapping.values()), j) for j in _joint_signals(mapping.values())}

    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=directory)
    os.close(fd)
    tmp = Path(tmp_name)
    rec = None
    try:
        rec = rr.RecordingStream(app, recording_id=recording_id)
        rec.save(tmp, default_blueprint=bp)
        rec.send_recording_name(recording_name(mapping, focus))
        _send_properties(rec, mapping, focus, scenarios, pairs)
        rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        for run_index, (prefix, tr) in enumerate(mapping.items()):
            sc = _scenario_for(scenarios, prefix)
            same = [b for a, b in pairs if a == prefix]  # later runs bit-identical to this one: drawn as one
            log_trace(rec, tr, prefix, run_index=run_index, compare=compare, shared=shared, scenario=sc,
                      events=False, flags_constant=flags_constant,
                      legend_label=" = ".join([prefix, *same]) if same else None)
            twins = [a for a, b in pairs if b == prefix]
            extra = [(float(tr.t[0]) if len(tr) else 0.0, "WARN",
                      f"bit-identical to {a}: every column is the same, the lines coincide") for a in twins]
            _log_events(rec, tr, prefix, sc, extra)
        rec.disconnect()  # flushes and writes the footer
        rec = None
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp made it 0600
        os.replace(tmp, path)
    except BaseException:
        if rec is not None:
            try:
                rec.disconnect()
            except Exception:  # the original error matters more
                pass
        tmp.unlink(missing_ok=True)
        raise
    return recording_id


# -------------------------------------------------------------------------------------------- live
def _grpc_url(address: str) -> str:
    """``host:port`` or a full ``rerun+http://host:port/proxy`` URL, as the URL."""
    if "://" in address:
        return address
    return f"rerun+http://{address}/proxy"


class LiveViewer:
    """Streams a run to a Rerun viewer in chunks of rows, through the same batched path as the files.

    ``template``: a Trace with the run's columns (e.g. the first chunk, or ``trace.rows(0, 0)``); only its
    structure is used, for the blueprint. ``address``: ``None`` spawns a local viewer; otherwise a gRPC
    proxy to connect to (``"host:port"`` or ``"rerun+http://host:port/proxy"``). ``stream``: an already
    configured RecordingStream to use instead (e.g. one saving to a file); the blueprint is then sent
    with ``send_blueprint``. The simulation calls :meth:`send` between chunks of steps, never in the
    step loop. Events are not streamed (they need the whole run: they are in the run's recording.rrd).
    """

    def __init__(
        self,
        template: Trace,
        *,
        address: str | None = None,
        application_id: str | None = None,
        prefix: str = "",
        stream: rr.RecordingStream | None = None,
    ) -> None:
        self.prefix = prefix
        mapping = {prefix: template}
        self.blueprint = blueprint(mapping)
        app = application_id or layout_application_id(mapping)
        if stream is not None:
            self._rec = stream
            self.recording_id = str(stream.get_recording_id())
            stream.send_blueprint(self.blueprint, make_active=True, make_default=True)
        else:
            self.recording_id = str(uuid4())
            self._rec = rr.RecordingStream(app, recording_id=self.recording_id)
            if address is None:
                self._rec.spawn(default_blueprint=self.blueprint)
            else:
                self._rec.connect_grpc(_grpc_url(address), default_blueprint=self.blueprint)
        self._rec.send_recording_name(recording_name(mapping) + " (live)")
        self._rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._static_sent = False
        self._closed = False

    def send(self, rows: Trace) -> None:
        """Log a chunk of rows (static geometry only with the first chunk)."""
        if self._closed:
            raise RuntimeError("LiveViewer is closed")
        first = not self._static_sent
        log_trace(self._rec, rows, self.prefix, static_geometry=first, series_lines=first, events=False, live=True)
        self._static_sent = True

    def close(self) -> None:
        """Flush everything sent and close the connection. Idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            self._rec.flush()
        finally:
            self._rec.disconnect()

    def __enter__(self) -> LiveViewer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
