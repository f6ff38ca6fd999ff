"""Controllers shared by the tests (importable as ``tests_support``; pytest puts tests/ on sys.path)."""

from __future__ import annotations

import contextlib
import os
import re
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


def env_episode(env, seed, actions, info_keys=("error",)):
    """(observations, rewards, the infos' ``info_keys`` per step) of a Gymnasium episode from ``reset(seed=)``
    under a fixed action sequence (until it ends or the actions do)."""
    import numpy as np

    obs, _ = env.reset(seed=seed)
    out, rewards, infos = [obs], [], []
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append(obs)
        rewards.append(r)
        infos.append(tuple(info[k] for k in info_keys) if len(info_keys) > 1 else info[info_keys[0]])
        if term or trunc:
            break
    return np.array(out), np.array(rewards), np.array(infos)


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
        def listening() -> bool:
            if proc.poll() is not None:
                raise RuntimeError(f"rerun server exited: {proc.stderr.read()}")
            with socket.socket() as s:
                return s.connect_ex(("127.0.0.1", port)) == 0

        wait_until(listening, timeout, "the rerun server listening")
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


class MountUnavailable(OSError):
    """Mounting a file system is not possible here (not root, no CAP_SYS_ADMIN, no tmpfs)."""


@contextlib.contextmanager
def tmpfs(path, size: str | int, readonly: bool = False):
    """A tmpfs of ``size`` (bytes, or a mount size such as ``"300k"``) mounted on the directory ``path``
    (created if missing), read-only if ``readonly``; unmounted (lazily, if still busy) afterwards. Yields
    the path. Raises :class:`MountUnavailable` (with the reason) when ``mount`` fails."""
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    opts = f"size={size}" + (",ro" if readonly else "")
    mount = shutil.which("mount")
    if mount is None:
        raise MountUnavailable("no mount command")
    res = subprocess.run([mount, "-t", "tmpfs", "-o", opts, "tmpfs", str(path)], capture_output=True, text=True)
    if res.returncode != 0:
        raise MountUnavailable(f"mount -t tmpfs -o {opts}: {res.stderr.strip() or res.returncode}")
    try:
        yield path
    finally:
        if subprocess.run(["umount", str(path)], capture_output=True).returncode != 0:
            subprocess.run(["umount", "-l", str(path)], capture_output=True)


def fill_disk(directory) -> int:
    """Fill the file system of ``directory`` with a file ``.filler`` until it refuses (ENOSPC); the bytes
    written."""
    n = 0
    with open(Path(directory) / ".filler", "wb", buffering=0) as f:
        for chunk in (1 << 16, 4096, 1):
            while True:
                try:
                    n += f.write(b"\0" * chunk)
                except OSError:
                    break
    return n


def descendants(pid: int) -> list[int]:
    """Every process under ``pid`` (children, their children, ...), from /proc."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        try:
            tids = os.listdir(f"/proc/{p}/task")
        except FileNotFoundError:
            continue
        for tid in tids:
            try:
                kids = Path(f"/proc/{p}/task/{tid}/children").read_text().split()
            except FileNotFoundError:
                continue
            for k in map(int, kids):
                if k not in out:
                    out.append(k)
                    todo.append(k)
    return out


def wait_exits(pidfds: dict[int, int], timeout: float) -> list[int]:
    """Wait (``select`` on pidfds, ``os.pidfd_open``) until every process of ``pidfds`` (pid -> pidfd) has
    exited or ``timeout`` s have passed; the pids still running. The pidfds are closed."""
    import select

    left = dict(pidfds)
    deadline = time.monotonic() + timeout
    try:
        while left and (remaining := deadline - time.monotonic()) > 0:
            ready, _, _ = select.select(list(left.values()), [], [], remaining)
            for fd in ready:
                pid = next(p for p, f in left.items() if f == fd)
                os.close(left.pop(pid))
        return sorted(left)
    finally:
        for fd in left.values():
            os.close(fd)


class StderrWatch:
    """The stderr of a process (a pipe, binary, unbuffered), read without sleeping: :meth:`wait_for` reads
    until a pattern matches (``select`` with a deadline); :meth:`drain` reads the rest in a thread."""

    def __init__(self, stream):
        self.stream, self.text = stream, ""

    def wait_for(self, pattern, timeout: float) -> re.Match | None:
        import select

        deadline = time.monotonic() + timeout
        fd = self.stream.fileno()
        while (m := re.search(pattern, self.text)) is None:
            remaining = deadline - time.monotonic()
            if remaining <= 0 or not select.select([fd], [], [], remaining)[0]:
                return None
            data = os.read(fd, 65536)
            if not data:
                return re.search(pattern, self.text)
            self.text += data.decode(errors="replace")
        return m

    def drain(self) -> threading.Thread:
        def read():
            for data in iter(lambda: os.read(self.stream.fileno(), 65536), b""):
                self.text += data.decode(errors="replace")

        t = threading.Thread(target=read, daemon=True)
        t.start()
        return t
