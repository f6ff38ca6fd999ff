"""Entity paths, the ``sim_time`` timeline, colours and the batched logging of line series (one
``send_columns`` per entity, with prebuilt Arrow arrays).

Rerun 0.46 notes (checked by running it): times are handed over as int64 nanoseconds (rounded here); scalars are
stored as float64; the viewer's default aggregation of a line plot averages the points that share a pixel
column, so an entity whose rows were thinned has it switched off; a NaN scalar is a gap in its line.
"""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import rerun as rr

__all__ = ["SINGLE_LABEL", "TIMELINE", "ArrowBatch", "changing_rows", "entity_root", "joint_entity", "part",
           "run_color", "send_series", "sim_time_ns", "time_column", "tint"]

TIMELINE = "sim_time"
SINGLE_LABEL = "run"  # the label of a single run: a comparison of one


def part(name: str) -> str:
    return rr.escape_entity_path_part(str(name))


def entity_root(prefix: str = "") -> str:
    """``"/<prefix>"`` (escaped; a prefix may hold ``/`` separators), ``"/run"`` for no prefix."""
    parts = [p for p in str(prefix).split("/") if p] or [SINGLE_LABEL]
    return "".join("/" + part(p) for p in parts)


def run_label(prefix: str) -> str:
    """The label a run is named by in legends and events (its prefix, ``run`` for a single run)."""
    return entity_root(prefix).lstrip("/").replace("\\", "")


def joint_entity(joint: str, plot: str, prefix: str = "") -> str:
    """The entity path of a joint's plot (``<plot>/given``: a comparison's inputs of it; ``<plot>/limits``: its
    limit lines; ``<plot>/faults``: its fault windows)."""
    return f"{entity_root(prefix)}/joints/{part(joint)}/{part(plot)}"


def sim_time_ns(t: np.ndarray) -> np.ndarray:
    """Sample times (s) as int64 nanoseconds, rounded to nearest (what the ``sim_time`` index holds)."""
    return np.rint(np.asarray(t, dtype=np.float64) * 1e9).astype(np.int64)


def time_column(t: np.ndarray) -> rr.TimeColumn:
    return rr.TimeColumn(TIMELINE, duration=sim_time_ns(t).astype("timedelta64[ns]"))


# tab10 without its grey: one colour per run (and per series within a plot of a single run)
PALETTE = ((31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75),
           (227, 119, 194), (188, 189, 34), (23, 190, 207))
GIVEN = ((150, 150, 150), (110, 110, 110))  # inputs (ref, disturbance): greys, drawn thin
LIMIT = (120, 120, 120)  # limit lines
FAULT = (230, 30, 30)  # fault windows: a wide red band under the line
#: line widths (pt): outputs at the viewer's default (not stored), inputs and limits thinner, fault windows wide
OUTPUT_WIDTH, GIVEN_WIDTH, LIMIT_WIDTH, FAULT_WIDTH = 0.75, 0.5, 0.5, 4.0


def tint(rgb, k: int) -> tuple[int, int, int]:
    """The k-th shade of a run's colour: itself, lighter, darker, ..."""
    f = (0.0, 0.5, -0.4, 0.75, -0.6)[k % 5]
    if f >= 0:
        return tuple(int(c + (255 - c) * f) for c in rgb)
    return tuple(int(c * (1 + f)) for c in rgb)


def run_color(run_index: int) -> tuple[int, int, int]:
    return PALETTE[run_index % len(PALETTE)]


class ArrowBatch:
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


SCALARS = rr.Scalars.descriptor_scalars()
SERIES_NAMES = rr.SeriesLines.descriptor_names()
SERIES_COLORS = rr.SeriesLines.descriptor_colors()
SERIES_WIDTHS = rr.SeriesLines.descriptor_widths()


def rgba_u32(rgb) -> int:
    """Rerun's packed colour: 0xRRGGBBAA (opaque unless a fourth value is given)."""
    r, g, b, *a = rgb
    return (r << 24) | (g << 16) | (b << 8) | (a[0] if a else 0xFF)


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


def send_series(rec, path: str, names: list[str], colors: list, values: list[np.ndarray], t, times, n: int,
                series_lines: bool, thin: bool = True, widths: list[float] | None = None) -> None:
    """One entity of ``len(names)`` lines: the static ``SeriesLines`` (names, colours, widths) once, the values
    in one ``send_columns`` (rows inside runs of equal rows left out when ``thin``)."""
    k = len(names)
    block = np.column_stack(values).astype(np.float64, copy=False) if n else None
    keep = (changing_rows(block) if thin else np.ones(n, dtype=bool)) if n else None
    m = int(np.count_nonzero(keep)) if n else 0
    if series_lines:
        batches = [ArrowBatch(SERIES_NAMES, pa.array(names, pa.utf8())),
                   ArrowBatch(SERIES_COLORS, pa.array([rgba_u32(c) for c in colors], pa.uint32()))]
        if widths is not None:
            batches.append(ArrowBatch(SERIES_WIDTHS, pa.array(widths, pa.float32())))
        if m < n:
            # rows were thinned: the viewer's default aggregation (averaging the points that share a pixel
            # column) would turn a step into a ramp across the thinned gap
            batches += list(rr.SeriesLines(aggregation_policy="Off").as_component_batches())
        rec.log(path, batches, static=True)
    if n:
        flat = block[keep].reshape(-1) if m < n else block.reshape(-1)
        rec.send_columns(path, indexes=[times if m == n else time_column(t[keep])], columns=[rr.ComponentColumn(
            SCALARS, ArrowBatch(SCALARS, pa.array(flat, pa.float64())), offsets=np.arange(0, m * k + 1, k,
                                                                                           dtype=np.int32))])
