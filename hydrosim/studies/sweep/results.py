"""The results table: ``results.parquet`` (a row per case, its schema metadata the sweep), written
atomically, and read back; the statuses a case may end with.

Outputs in DIR (default ``runs/<name>_sweep/``), each written atomically (temporary file + rename):

- ``results.parquet``: a row per case, sorted by ``case``: ``case`` (index), ``case_id``, ``controller``
  (the label), ``law`` (the controller that ran), ``grid_point`` (with grid axes), ``draw`` (with draws),
  a column per axis named by its key path (``seed`` with reseed), ``status``, ``error``, ``warnings``,
  ``t_end`` (simulated time reached, s) and every metric of the joint (metrics.json's, nested ones
  flattened as ``perturbation.D_hat_rms_error``, ``actuator_events.<event>``; float64, null where a metric
  does not apply). No wall times: the table depends only on the sweep file, so it is identical whatever
  the number of workers and the executor. The schema metadata ``hydrosim.studies.sweep`` holds the sweep (JSON).
- ``sweep.toml`` and ``base_scenario.toml``: copies of the sweep file and of the base scenario as read.

(``summary.md`` and ``plots/``: :mod:`hydrosim.studies.sweep.report`.)
"""

from __future__ import annotations

import contextlib
import json
import os
import re
from collections.abc import Iterator, Mapping
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from hydrosim.errors import InputError
from hydrosim.outputs.metrics import METRIC_KEYS
from hydrosim.studies.sweep.cases import Case
from hydrosim.studies.sweep.spec import SweepSpec

#: statuses of a case; every one but ``lost`` is final (skipped by --resume)
STATUSES = ("complete", "failed", "diverged", "invalid", "error", "crashed", "lost")
RESULTS = "results.parquet"
META_KEY = b"hydrosim.studies.sweep"


class WriteError(InputError):
    """An output that cannot be written (a read-only directory, a full disk): the one line
    ``<path>: cannot write (<reason>)[; <note>]``; the command line prints it as ``error: ...`` and exits 2.
    ``path`` is the output meant (not its temporary file), ``reason`` the system's."""

    def __init__(self, path, reason: str, note: str = ""):
        self.path, self.reason, self.note = Path(path), reason, note
        super().__init__(str(path), "", f"cannot write ({reason})" + (f"; {note}" if note else ""))


def _reason(exc: OSError) -> str:
    if exc.errno:  # pyarrow's strerror is "Error writing bytes to file. Detail: [errno 28] No space left ..."
        return os.strerror(exc.errno)
    text = str(exc)
    m = re.search(r"\[errno (\d+)\]", text, re.IGNORECASE)
    return os.strerror(int(m.group(1))) if m else text or type(exc).__name__


@contextlib.contextmanager
def writing(path) -> Iterator[None]:
    """An OSError in the block is a :class:`WriteError` for ``path`` (or the file the error names, if it is
    not one of our temporary files)."""
    try:
        yield
    except OSError as exc:
        named = exc.filename if isinstance(exc.filename, str) and ".tmp" not in Path(exc.filename).name else None
        raise WriteError(named or path, _reason(exc)) from None


def results_table(spec: SweepSpec, cases: list[Case], rows: Mapping[str, dict]) -> pa.Table:
    """The results table of the finished cases: sorted by case index, columns fixed by the rows' contents."""
    recs = sorted(rows.values(), key=lambda r: r["case"])
    other = sorted({k for r in recs for k, v in r["metrics"].items() if v is not None} - set(METRIC_KEYS))
    metric_names = [*METRIC_KEYS, *other]
    cols: dict[str, pa.Array] = {
        "case": pa.array([r["case"] for r in recs], pa.int64()),
        "case_id": pa.array([r["case_id"] for r in recs], pa.string()),
        "controller": pa.array([r["controller"] for r in recs], pa.string()),
        "law": pa.array([r["law"] for r in recs], pa.string()),
    }
    if spec.grid:
        cols["grid_point"] = pa.array([r["grid_point"] for r in recs], pa.int64())
    if spec.samples:
        cols["draw"] = pa.array([r["draw"] for r in recs], pa.int64())
    types = {"int": pa.int64(), "float": pa.float64(), "bool": pa.bool_(), "string": pa.string()}
    for key in spec.axes:
        typ = types[spec.grid_types[key]] if key in spec.grid else (pa.int64() if key == "seed" and key not in
                                                                    spec.mc else pa.float64())
        cols[key] = pa.array([r[key] for r in recs], typ)
    cols["status"] = pa.array([r["status"] for r in recs], pa.string())
    cols["error"] = pa.array([r["error"] for r in recs], pa.string())
    cols["warnings"] = pa.array([r["warnings"] for r in recs], pa.string())
    cols["t_end"] = pa.array([r["t_end"] for r in recs], pa.float64())
    for name in metric_names:
        values = [r["metrics"].get(name) for r in recs]
        if any(isinstance(v, str) for v in values):
            cols[name] = pa.array([None if v is None else str(v) for v in values], pa.string())
        else:
            cols[name] = pa.array(values, pa.float64())
    meta = {META_KEY: json.dumps(spec.metadata(), default=str).encode()}  # axis order kept
    return pa.table(cols).replace_schema_metadata(meta)


def write_results(path: Path, spec: SweepSpec, cases: list[Case], rows: Mapping[str, dict]) -> None:
    """Write results.parquet atomically (a temporary file, flushed to disk, then renamed over it): on any
    failure the previous results.parquet is left as it was. Raises :class:`WriteError`."""
    table = results_table(spec, cases, rows)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with writing(path):
        try:
            pq.write_table(table, str(tmp))
            _fsync(tmp)
            os.replace(tmp, path)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def read_results(path: str | Path) -> tuple[pa.Table, dict]:
    """results.parquet and its sweep metadata."""
    table = pq.read_table(str(path))
    meta = json.loads((table.schema.metadata or {}).get(META_KEY, b"{}"))
    return table, meta


def write_text_whole(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with writing(path):
        try:
            tmp.write_text(text, encoding="utf-8")
            os.replace(tmp, path)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
