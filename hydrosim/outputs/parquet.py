"""trace.parquet: a Trace as an Arrow table (a pure function of it), written and read back.

pyarrow is imported on first use, so that a process that writes no table does not pay for it
(importing it takes ~0.15 s).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hydrosim.core.trace import Trace

__all__ = ["read_parquet", "trace_table", "write_parquet"]


def trace_table(trace: Trace):
    """The trace as a ``pyarrow.Table``: column ``t`` (s) then ``<joint>/<signal>`` (float64), with the
    scenario name, status and controllers in the schema metadata."""
    import pyarrow as pa

    arrays = {"t": pa.array(trace.t, pa.float64())}
    for name, col in trace.columns.items():
        arrays[name] = pa.array(np.asarray(col, dtype=np.float64), pa.float64())
    meta = {b"scenario": trace.scenario.encode(), b"status": trace.status.encode(),
            b"controllers": json.dumps(trace.controllers).encode()}
    return pa.table(arrays).replace_schema_metadata(meta)


def write_parquet(trace: Trace, path: str | Path) -> None:
    """Write :func:`trace_table` to ``path`` (snappy; no dictionary pages: for float columns they made the
    file larger and the writing 3x slower, ``benchmarks/bench_outputs.py``)."""
    import pyarrow.parquet as pq

    pq.write_table(trace_table(trace), str(path), use_dictionary=False)


def read_parquet(path: str | Path) -> dict[str, np.ndarray]:
    """A trace.parquet read back as ``{column: numpy array}``."""
    import pyarrow.parquet as pq

    table = pq.read_table(str(path))
    return {name: table.column(name).to_numpy() for name in table.column_names}
