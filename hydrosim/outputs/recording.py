"""Rerun output: a Trace as a Rerun recording (.rrd file or live viewer).

Everything here is a pure function of a :class:`~hydrosim.outputs.trace.Trace` and is never called inside the
simulation step loop. All temporal data is logged in batches with ``send_columns`` (one call per
entity per trace or chunk), never per sample.

Entity paths (``{root}`` is ``/<prefix>`` with a prefix, empty at the root):

- ``{root}/joints/<joint>/<signal>``: ``rr.Scalars`` on the ``sim_time`` timeline (a duration, from
  ``trace.t``), one per trace column ``"<joint>/<signal>"``, with a static ``rr.SeriesLines`` naming it.
- ``{root}/world/arm``: the 3D scene (static ``ViewCoordinates``, z up as in MuJoCo).
- ``{root}/world/arm/<body>``: a per-sample ``rr.Transform3D`` (world pose of each moving body).
- ``{root}/world/arm/<body>/<geom>``: the body's static geoms, in the body frame (``<geom>`` is the geom
  name, or ``geom_<index in trace.geometry>`` when unnamed). Geoms of the ``world`` body sit under
  ``{root}/world/arm/world`` with no transform.

Rerun 0.41 notes (checked by running it): quaternions are x, y, z, w (MuJoCo's are w, x, y, z);
transforms and geometry are stored as float32, scalars as float64; ``rr.TimeColumn(duration=float
seconds)`` truncates ``t * 1e9`` towards zero (0.003 s becomes 2,999,999 ns), so the times are rounded
to integer nanoseconds here before they are handed over; ``rec.save(path, default_blueprint=bp)`` is
what stores the blueprint in the file, and ``rec.disconnect()`` writes the footer.
"""

from __future__ import annotations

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

from hydrosim.outputs.trace import GeomSpec, Trace

__all__ = [
    "TIMELINE",
    "LiveViewer",
    "blueprint",
    "entity_root",
    "joint_entity",
    "log_trace",
    "sim_time_ns",
    "write_recording",
]

TIMELINE = "sim_time"

# Signals shown in the fixed views; every other signal of a joint goes to its "controller" view.
_VIEWS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("angle", ("q", "ref")),
    ("error", ("error",)),
    ("torque", ("u", "applied", "disturbance")),
)
# The standard columns of a Trace (see hydrosim.outputs.trace); everything else is a controller internal.
_STANDARD = frozenset({"q", "qd", "ref", "ref_d", "ref_dd", "error", "u", "applied", "disturbance", "y"})
_PLANE_HALF_SIZE = 2.0  # m, drawn half-size of an infinite MuJoCo plane (size 0)


# --------------------------------------------------------------------------------------------- paths
def _part(name: str) -> str:
    return rr.escape_entity_path_part(str(name))


def entity_root(prefix: str = "") -> str:
    """``"/<prefix>"`` (escaped) or ``""`` for no prefix. A prefix may itself hold ``/`` separators."""
    parts = [p for p in str(prefix).split("/") if p]
    return "".join("/" + _part(p) for p in parts)


def joint_entity(joint: str, signal: str, prefix: str = "") -> str:
    """The entity path of the column ``"<joint>/<signal>"``."""
    return f"{entity_root(prefix)}/joints/{_part(joint)}/{_part(signal)}"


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
    """Rotate the vector ``v`` by the unit quaternion (w, x, y, z)."""
    w, x, y, z = np.asarray(quat_wxyz, dtype=np.float64)
    u = np.array([x, y, z])
    v = np.asarray(v, dtype=np.float64)
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


def _normalized(quat_wxyz) -> np.ndarray:
    q = np.asarray(quat_wxyz, dtype=np.float64)
    n = np.linalg.norm(q)
    return q / n if n > 0 else np.array([1.0, 0.0, 0.0, 0.0])


def _geom_archetype(g: GeomSpec):
    """The Rerun archetype drawing one MuJoCo geom in its body frame, or None for unsupported types."""
    size = np.asarray(g.size, dtype=np.float64)
    pos = np.asarray(g.pos, dtype=np.float64)
    quat = _normalized(g.quat)
    common = dict(quaternions=[_xyzw(quat)], colors=[np.asarray(g.rgba, dtype=np.float32)])
    solid = rr.components.FillMode.Solid
    if g.type == "box":
        return rr.Boxes3D(half_sizes=[size], centers=[pos], fill_mode=solid, **common)
    if g.type == "sphere":
        return rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], centers=[pos], fill_mode=solid, **common)
    if g.type == "ellipsoid":
        return rr.Ellipsoids3D(half_sizes=[size], centers=[pos], fill_mode=solid, **common)
    if g.type == "cylinder":
        # MuJoCo: radius, half-length along local z, centred. Rerun: total length, centred on z.
        return rr.Cylinders3D(
            lengths=[2.0 * size[1]], radii=[size[0]], centers=[pos], fill_mode=solid, **common
        )
    if g.type == "capsule":
        # Rerun's capsule runs from its origin to (0, 0, length): shift the centred MuJoCo capsule down
        # its own axis by the half-length.
        base = pos - _rotate(quat, [0.0, 0.0, size[1]])
        return rr.Capsules3D(
            lengths=[2.0 * size[1]], radii=[size[0]], translations=[base], fill_mode=solid, **common
        )
    if g.type == "plane":
        # A flat box; MuJoCo's size 0 means an infinite plane.
        hx = size[0] if size[0] > 0 else _PLANE_HALF_SIZE
        hy = size[1] if size[1] > 0 else _PLANE_HALF_SIZE
        common["colors"] = [np.asarray(_PLANE_RGBA, dtype=np.float32)]
        return rr.Boxes3D(half_sizes=[[hx, hy, 0.0]], centers=[pos], fill_mode=solid, **common)
    return None


def _log_geometry(rec: rr.RecordingStream, trace: Trace, prefix: str) -> None:
    arm = _arm_entity(prefix)
    rec.log(arm, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    known = set(trace.body_names) | {"world"}
    skipped = []
    for i, g in enumerate(trace.geometry):
        if g.body not in known:
            skipped.append(g.name or f"geom_{i}")
            continue
        archetype = _geom_archetype(g)
        if archetype is None:
            skipped.append(g.name or f"geom_{i}")
            continue
        rec.log(f"{arm}/{_part(g.body)}/{_part(g.name or f'geom_{i}')}", archetype, static=True)
    if skipped:
        warnings.warn(
            f"geoms not drawn (unsupported type, or on a body with no pose in the trace): {skipped}",
            stacklevel=3,
        )


# --------------------------------------------------------------------------------------------- log
# tab10: neighbouring signals of a view (q/ref, u/applied/disturbance) and overlaid runs get distinct colours
_PALETTE = ((31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75),
            (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207))
_PLANE_RGBA = (0.22, 0.24, 0.27, 1.0)  # a dark floor, so that the arm stands out


def _series_color(signal_index: int, run_index: int) -> tuple[int, int, int]:
    return _PALETTE[(signal_index + 3 * run_index) % len(_PALETTE)]


class _ArrowBatch:
    """A prebuilt Arrow array with its descriptor: Rerun's public ``ComponentBatchLike`` interface.

    Logging through it skips the archetype constructors and their per-call conversions, which cost
    ~0.3 ms per entity (more than the data itself for a few thousand rows); the arrays built here have
    exactly the Arrow types the archetypes produce (checked in tests/test_recording.py).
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


def _rgba_u32(rgb: tuple[int, int, int]) -> int:
    """Rerun's packed colour: 0xRRGGBBAA, opaque."""
    r, g, b = rgb
    return (r << 24) | (g << 16) | (b << 8) | 0xFF


def log_trace(
    rec: rr.RecordingStream, trace: Trace, prefix: str = "", *, static_geometry: bool = True, run_index: int = 0,
    series_lines: bool = True,
) -> None:
    """Log ``trace`` into the stream ``rec`` under ``/<prefix>`` (at the root when prefix is empty).

    Every column as ``rr.Scalars`` via ``send_columns`` on the ``sim_time`` duration timeline, with a
    static ``rr.SeriesLines`` naming it (the signal, or ``"<prefix>: <signal>"`` with a prefix); every
    moving body's pose as a batched ``rr.Transform3D``; and, when ``static_geometry``, the model's static
    geoms under their bodies. Calling it again with later rows of the same run appends to the timeline
    (pass ``static_geometry=False`` and ``series_lines=False`` after the first chunk).
    """
    n = len(trace)
    label = entity_root(prefix).lstrip("/").replace("\\", "")
    times = _time_column(trace.t) if n else None
    offsets = np.arange(n + 1, dtype=np.int32)  # one scalar per row, shared by every column
    position: dict[str, int] = {}
    for name, col in trace.columns.items():
        joint, signal = _split_column(name)
        path = joint_entity(joint, signal, prefix)
        index = position[joint] = position.get(joint, -1) + 1
        if series_lines:
            series = f"{label}: {signal}" if label else signal
            rec.log(path, [_ArrowBatch(_SERIES_NAMES, pa.array([series], pa.utf8())),
                           _ArrowBatch(_SERIES_COLORS, pa.array([_rgba_u32(_series_color(index, run_index))],
                                                                 pa.uint32()))], static=True)
        if n:
            values = pa.array(np.asarray(col, dtype=np.float64), pa.float64())
            rec.send_columns(path, indexes=[times],
                             columns=[rr.ComponentColumn(_SCALARS, _ArrowBatch(_SCALARS, values), offsets=offsets)])

    if static_geometry and (trace.geometry or trace.body_names):
        _log_geometry(rec, trace, prefix)

    nbody = len(trace.body_names)
    if nbody and n:
        pos = np.asarray(trace.body_pos, dtype=np.float64)
        quat = np.asarray(trace.body_quat, dtype=np.float64)
        if pos.shape != (n, nbody, 3) or quat.shape != (n, nbody, 4):
            raise ValueError(
                f"body_pos {pos.shape} / body_quat {quat.shape} do not match {n} rows x {nbody} bodies"
            )
        arm = _arm_entity(prefix)
        xyzw = _xyzw(quat)
        for b, body in enumerate(trace.body_names):
            if body == "world":
                continue
            rec.send_columns(
                f"{arm}/{_part(body)}",
                indexes=[times],
                columns=rr.Transform3D.columns(translation=pos[:, b, :], quaternion=xyzw[:, b, :]),
            )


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


def _is_fault_signal(name: str) -> bool:
    """The columns of injected faults (hydrosim.core.faults): ``fault_<i>_<kind>`` and ``faults_active``."""
    return name == "faults_active" or name.startswith("fault_")


def blueprint(trace: Trace | Mapping[str, Trace], prefixes: Sequence[str] = ("",)) -> rrb.Blueprint:
    """The default layout: the 3D arm (first prefix) beside one tab per joint of time-series views.

    Per joint, stacked: "angle" (q, ref), "error", "torque" (u, applied, disturbance) and "controller"
    (the joint's other, controller-specific signals; left out when there are none), then "faults" (the
    injected faults' columns, hydrosim.core.faults; left out when there are none). With several
    prefixes each view overlays the same signals of every prefix. ``trace`` may be a Mapping prefix ->
    Trace (as given to :func:`write_recording`); its keys are then the prefixes, and the signals of
    every trace are taken into account.
    """
    if isinstance(trace, Mapping):
        if not trace:
            raise ValueError("no traces")
        prefixes = list(trace.keys())
        traces = list(trace.values())
    else:
        traces = [trace]
        prefixes = list(prefixes) or [""]
    signals = _joint_signals(traces)

    tabs = []
    for joint, sigs in signals.items():
        views = []
        for view, wanted in _VIEWS:
            present = [s for s in wanted if s in sigs]
            if present:
                contents = [f"+ {joint_entity(joint, s, p)}" for p in prefixes for s in present]
                views.append(rrb.TimeSeriesView(name=f"{joint} {view}", origin="/", contents=contents))
        faults = [s for s in sigs if _is_fault_signal(s)]
        extra = [s for s in sigs if s not in _STANDARD and not _is_fault_signal(s)]
        if extra:
            contents = [f"+ {joint_entity(joint, s, p)}" for p in prefixes for s in extra]
            views.append(rrb.TimeSeriesView(name=f"{joint} controller", origin="/", contents=contents))
        if faults:
            contents = [f"+ {joint_entity(joint, s, p)}" for p in prefixes for s in faults]
            views.append(rrb.TimeSeriesView(name=f"{joint} faults", origin="/", contents=contents))
        if views:
            tabs.append(rrb.Vertical(*views, name=joint))

    arm = rrb.Spatial3DView(name="arm", origin=_arm_entity(prefixes[0]))
    layout = rrb.Horizontal(arm, rrb.Tabs(*tabs), column_shares=[1, 1]) if tabs else rrb.Horizontal(arm)
    return rrb.Blueprint(layout, rrb.TimePanel(timeline=TIMELINE), collapse_panels=False)


# ------------------------------------------------------------------------------------------- files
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


def write_recording(
    path: str | os.PathLike[str], traces: Trace | Mapping[str, Trace], *, application_id: str = "hydrosim"
) -> str:
    """Write the trace(s) as one .rrd file at ``path`` and return its (fresh, uuid4) recording id.

    A Mapping is prefix -> Trace, all overlaid in the one recording. The default blueprint is stored in
    the file. The file is written to a temporary file in the same directory, finalised, then moved onto
    ``path`` with ``os.replace``; on any error the temporary file is removed and ``path`` is untouched.
    (The rename makes it safe against a crash of the process; there is no fsync, which cost ~9 ms a file,
    so a power cut may leave an empty file: a run can be repeated exactly from its scenario.toml.)
    """
    mapping = _as_mapping(traces)
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    bp = blueprint(mapping)
    recording_id = str(uuid4())

    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=directory)
    os.close(fd)
    tmp = Path(tmp_name)
    rec = None
    try:
        rec = rr.RecordingStream(application_id, recording_id=recording_id)
        rec.save(tmp, default_blueprint=bp)
        for run_index, (prefix, tr) in enumerate(mapping.items()):
            log_trace(rec, tr, prefix, run_index=run_index)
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
    step loop.
    """

    def __init__(
        self,
        template: Trace,
        *,
        address: str | None = None,
        application_id: str = "hydrosim",
        prefix: str = "",
        stream: rr.RecordingStream | None = None,
    ) -> None:
        self.prefix = prefix
        self.blueprint = blueprint({prefix: template}) if prefix else blueprint(template)
        if stream is not None:
            self._rec = stream
            self.recording_id = str(stream.get_recording_id())
            stream.send_blueprint(self.blueprint, make_active=True, make_default=True)
        else:
            self.recording_id = str(uuid4())
            self._rec = rr.RecordingStream(application_id, recording_id=self.recording_id)
            if address is None:
                self._rec.spawn(default_blueprint=self.blueprint)
            else:
                self._rec.connect_grpc(_grpc_url(address), default_blueprint=self.blueprint)
        self._static_sent = False
        self._closed = False

    def send(self, rows: Trace) -> None:
        """Log a chunk of rows (static geometry only with the first chunk)."""
        if self._closed:
            raise RuntimeError("LiveViewer is closed")
        first = not self._static_sent
        log_trace(self._rec, rows, self.prefix, static_geometry=first, series_lines=first)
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
