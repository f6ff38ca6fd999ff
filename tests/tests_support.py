"""Controllers shared by the tests (importable as ``tests_support``; pytest puts tests/ on sys.path)."""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from controllers.base import Controller

ROOT = Path(__file__).resolve().parents[1]
ELBOW_STEP = str(ROOT / "scenarios" / "elbow_step.toml")


@dataclass(frozen=True)
class NoGains:
    """No gains."""


class RaisingController(Controller):
    """Zero torque until ``at`` s, then raises RuntimeError."""

    name = "raising"
    Gains = NoGains

    def __init__(self, gains=None, dt=0.0, at=0.3):
        super().__init__()
        self.at = at

    def reset(self, t0, y0, y_dot0=0.0):
        pass

    def update(self, t, y, xd, xd_dot, xd_ddot, y_dot=0.0):
        if t >= self.at - 1e-12:
            raise RuntimeError("deliberate failure")
        return 0.0


class ConstantTorque(Controller):
    """A constant torque command ``u`` N m."""

    name = "constant_torque"
    Gains = NoGains

    def __init__(self, u=0.0, dt=0.0):
        super().__init__()
        self.u = float(u)

    def reset(self, t0, y0, y_dot0=0.0):
        pass

    def update(self, t, y, xd, xd_dot, xd_ddot, y_dot=0.0):
        return self.u


RERUN_CLI = Path(sys.executable).with_name("rerun")


def rerun_cli() -> str | None:
    """The rerun command next to this Python, or on PATH (None if neither)."""
    return str(RERUN_CLI) if RERUN_CLI.exists() else shutil.which("rerun")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def rerun_server(out: Path, timeout: float = 15.0):
    """``rerun --save OUT`` listening on a loopback port: a gRPC proxy that writes what it receives to OUT.

    Yields ``"127.0.0.1:<port>"``. The server runs in its own session (the ``rerun`` wrapper starts the
    real binary as a child) and the whole group is stopped afterwards.
    """
    port = free_port()
    proc = subprocess.Popen([rerun_cli(), "--save", str(out), "--bind", "127.0.0.1", "--port", str(port)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + timeout
        while True:
            if proc.poll() is not None:
                raise RuntimeError(f"rerun server exited: {proc.stderr.read()}")
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    break
            if time.monotonic() > deadline:
                raise RuntimeError("rerun server did not listen")
            time.sleep(0.05)
        yield f"127.0.0.1:{port}"
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def key_paths(node, prefix=()):
    """Every key path (a tuple of keys) of a nested dict, tables included."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield prefix + (k,)
            yield from key_paths(v, prefix + (k,))


def recording_content(path) -> dict:
    """A .rrd's data whatever its chunking: ``(entity, component) -> sorted [(sim_time ns, value)]`` for
    temporal data and ``(entity, component, "static") -> value`` (the last logged) for static data.
    The recording's properties (its start time) are left out; so are row ids."""
    import warnings

    import pyarrow as pa
    from rerun.chunk import RrdReader

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reader = RrdReader(path)
    temporal: dict = {}
    static: dict = {}
    for ch in reader.stream():
        if ch.entity_path.startswith("/__properties"):
            continue
        batch = ch.to_record_batch()
        names = [n for n in batch.schema.names if n != "rerun.controls.RowId" and n != "sim_time"]
        if ch.is_static:
            for n in names:
                static[(ch.entity_path, n, "static")] = batch.column(n).to_pylist()[-1]
            continue
        times = batch.column("sim_time").cast(pa.int64()).to_pylist()
        for n in names:
            temporal.setdefault((ch.entity_path, n), []).extend(zip(times, batch.column(n).to_pylist(), strict=True))
    for rows in temporal.values():
        rows.sort(key=lambda r: r[0])
    return {**temporal, **static}


def _bits_equal(a, b) -> bool:
    """Bit for bit (so a NaN equals the same NaN)."""
    import numpy as np

    a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a.view(np.uint8), b.view(np.uint8))


def sent_rows_match(sent: list, trace) -> bool:
    """Whether the chunks ``sent`` (Traces, e.g. what a live sink received) are, in order, exactly (bit for
    bit: every column, time and body pose) the first rows of ``trace``."""
    import numpy as np

    n = sum(len(c) for c in sent)
    names = list(trace.columns)
    if n > len(trace) or any(list(c.columns) != names or c.body_names != trace.body_names
                             or c.geometry != trace.geometry for c in sent):
        return False
    if not sent:
        return True

    def joined(get):
        return np.concatenate([get(c) for c in sent])

    return (_bits_equal(joined(lambda c: c.t), trace.t[:n])
            and _bits_equal(joined(lambda c: c.body_pos), trace.body_pos[:n])
            and _bits_equal(joined(lambda c: c.body_quat), trace.body_quat[:n])
            and all(_bits_equal(joined(lambda c, k=k: c.columns[k]), trace.columns[k][:n]) for k in names))


def wait_until(condition, timeout: float, what: str = "the condition") -> None:
    """Wait for ``condition()`` to hold: checked again whenever 20 ms pass (a file another process writes,
    a port it opens), failing after ``timeout`` s. Never a fixed sleep standing in for the event."""
    deadline = time.monotonic() + timeout
    event = threading.Event()
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"{what} did not happen within {timeout} s")
        event.wait(0.02)
