"""A run directory written while the run goes on: trace.parquet and recording.rrd by a helper process.

Writing a Rerun recording costs about 70 ns per value plus ~0.1 ms per entity and call (Rerun's per-row
chunk handling and encoding; ``benchmarks/bench_outputs.py``), and importing Rerun and pyarrow ~0.6 s;
the fast scenarios simulate a value in 200-400 ns. Written after the run, in the run's process, the
outputs added 30-160 % to a run's wall time. :class:`RunWriter` instead streams the trace's rows, chunk
by chunk as :meth:`hydrosim.simulation.Simulation.run` hands them over (``on_chunk``, between steps,
never inside the step loop), to a helper process that logs them into ``recording.rrd`` on the other
core, batched (:data:`BATCH_VALUES`). When the run ends it logs the last rows, writes ``trace.parquet``
and the recording's footer, while this process writes ``scenario.toml`` and ``metrics.json``; the
directory then replaces ``run_dir`` atomically (:func:`hydrosim.outputs.atomic_directory`).

The outputs stay a pure function of the final trace: at the end the rows sent are compared, bit for
bit, with the final trace (every column, time and body pose); on any difference the helper writes both
files from the final trace instead. If the helper cannot start, dies or fails, both files are written
in this process (:func:`hydrosim.parquet.write_parquet`, :func:`hydrosim.recording.write_recording`),
so the outputs never depend on it; the same functions write them in the helper, so the files are the
same either way (tests/test_writer.py). ``HYDROSIM_WRITER=inline`` turns the helper off.

The parent keeps a copy of the rows sent until the end (for the check), as does the helper (for the
table): a run's trace is held three times meanwhile.

The helper is one Python process per parent process, started on first use (or early by
:func:`prestart`, as ``hydrosim run`` does, so that importing Rerun overlaps the parent's own imports)
and reused by later runs: :data:`RUNS_PER_HELPER` of them, because Rerun 0.41 never frees a recording
stream (rerun-io/rerun#2116; each leaves 4 threads and ~5 MB, and a process slows down as they pile up).
Its successor is started :data:`SUCCESSOR_AHEAD` runs before, so that it has imported Rerun when needed.
A helper runs in its own session (a Ctrl-C in the terminal does not reach it), ignores SIGINT, exits
when its stdin closes, and loads only numpy, pyarrow and Rerun (not MuJoCo). Messages are pickles over
its stdin and stdout.
"""

from __future__ import annotations

import atexit
import contextlib
import dataclasses
import os
import pickle
import select
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path

import numpy as np

from .trace import Trace

__all__ = ["BATCH_VALUES", "RUNS_PER_HELPER", "RunWriter", "prestart", "sent_rows_match", "serve"]

ENV = "HYDROSIM_WRITER"
BATCH_VALUES = 100_000  # the helper logs once this many values (rows x columns) are waiting
# Rerun 0.41 never frees a RecordingStream (rerun-io/rerun#2116): each recording leaves 4 threads and ~5 MB
# behind, and the process slows down as they pile up; so a helper writes this many runs, then is replaced
# by a successor started SUCCESSOR_AHEAD runs before (so that it has imported Rerun by then).
RUNS_PER_HELPER = 16
SUCCESSOR_AHEAD = 4
_PROTOCOL = pickle.HIGHEST_PROTOCOL


def inline() -> bool:
    """Whether the helper is off: ``HYDROSIM_WRITER=inline``, or Windows (no ``select`` on pipes)."""
    return os.name == "nt" or os.environ.get(ENV, "").strip().lower() == "inline"


# ------------------------------------------------------------------------------------ parent side
class _HelperError(RuntimeError):
    """The helper process is gone or does not answer."""


def _widen_pipe(pipe) -> None:
    """Give the pipe to the helper a 1 MiB buffer (Linux; 64 KiB by default), so that sending a chunk
    does not wait for the helper to read it."""
    try:
        import fcntl

        fcntl.fcntl(pipe.fileno(), fcntl.F_SETPIPE_SZ, 1 << 20)
    except (ImportError, AttributeError, OSError):  # not Linux, or above /proc/sys/fs/pipe-max-size
        pass


class _Helper:
    """The helper process, seen from the parent."""

    def __init__(self) -> None:
        root = str(Path(__file__).resolve().parents[1])
        env = dict(os.environ)
        env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        self.proc = subprocess.Popen(
            [sys.executable, "-c", "from hydrosim.writer import helper_main; helper_main()"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=env,
            start_new_session=True, close_fds=True,
        )
        self.pid = os.getpid()  # a forked child must not use its parent's pipes
        self.busy = False
        self.runs = 0  # runs given to it; at RUNS_PER_HELPER it exits after the run
        _widen_pipe(self.proc.stdin)

    def alive(self) -> bool:
        return self.pid == os.getpid() and self.proc.poll() is None

    def send(self, message: tuple) -> None:
        try:
            pickle.dump(message, self.proc.stdin, protocol=_PROTOCOL)
            self.proc.stdin.flush()
        except (OSError, ValueError) as exc:  # a closed pipe: the helper died
            raise _HelperError(f"the helper process is gone ({exc})") from exc

    def receive(self) -> tuple:
        out = self.proc.stdout
        while True:
            ready, _, _ = select.select([out], [], [], 0.5)
            if ready:
                try:
                    return pickle.load(out)
                except (EOFError, OSError, pickle.UnpicklingError) as exc:
                    raise _HelperError(f"the helper process is gone ({exc!r})") from exc
            if self.proc.poll() is not None:
                raise _HelperError(f"the helper process exited with status {self.proc.returncode}")

    def close(self) -> None:
        """Close its stdin: it then exits by itself (after its imports, if it is still starting)."""
        if self.pid == os.getpid():
            with contextlib.suppress(OSError, ValueError):
                self.proc.stdin.close()


_lock = threading.Lock()
_helper: _Helper | None = None  # the helper runs are given to
_next: _Helper | None = None  # its successor, started during its last run


def _new() -> _Helper | None:
    try:
        return _Helper()
    except OSError:
        return None


def _start() -> _Helper | None:
    """The shared helper (started if need be), or None when turned off or it cannot start."""
    global _helper, _next
    if inline():
        return None
    with _lock:
        if _helper is not None and not _helper.alive():
            _helper.close()
            _helper = None
        if _helper is None:
            if _next is not None and _next.alive():
                _helper, _next = _next, None
            else:
                _helper = _new()
        return _helper


def prestart() -> None:
    """Start the helper now (it takes ~0.5 s to import Rerun), so that it is ready when a run ends."""
    _start()


def _acquire() -> tuple[_Helper | None, bool]:
    """The helper for one run, or None (off, failing, or busy with another run in this process); and
    whether this is the helper's last run (its successor is started a few runs before)."""
    global _next
    helper = _start()
    with _lock:
        if helper is None or helper.busy:
            return None, False
        helper.busy = True
        helper.runs += 1
        last = helper.runs >= RUNS_PER_HELPER
        if helper.runs >= RUNS_PER_HELPER - SUCCESSOR_AHEAD and (_next is None or not _next.alive()):
            _next = _new()  # it imports Rerun while the last runs go on
        return helper, last


def _release(helper: _Helper, *, retire: bool = False) -> None:
    """The run is done with ``helper``; ``retire``: this was its last run (it exits by itself)."""
    global _helper
    with _lock:
        helper.busy = False
        if retire and _helper is helper:
            _helper = None
    if retire:
        helper.close()


@atexit.register
def _shutdown() -> None:
    global _helper, _next
    for h in (_helper, _next):
        if h is not None:
            h.close()
    _helper = _next = None


def _snapshot(rows: Trace) -> Trace:
    """``rows`` with its own copies of every array (the run's buffers may change later)."""
    return dataclasses.replace(rows, t=np.array(rows.t), columns={k: np.array(v) for k, v in rows.columns.items()},
                               body_pos=np.array(rows.body_pos), body_quat=np.array(rows.body_quat))


def _bits_equal(a: np.ndarray, b: np.ndarray) -> bool:
    """Bit for bit (so a NaN equals the same NaN), cheaper than ``array_equal(equal_nan=True)``."""
    a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a.view(np.uint8), b.view(np.uint8))


def _joined(chunks: list[Trace], get) -> np.ndarray:
    return np.concatenate([get(c) for c in chunks]) if len(chunks) > 1 else get(chunks[0])


def sent_rows_match(sent: list[Trace], trace: Trace) -> bool:
    """Whether the chunks ``sent`` are, in order, exactly (bit for bit) the first rows of ``trace``."""
    n = sum(len(c) for c in sent)
    names = list(trace.columns)
    if n > len(trace) or any(list(c.columns) != names or c.body_names != trace.body_names
                             or c.geometry != trace.geometry for c in sent):
        return False
    if not sent:
        return True
    return (_bits_equal(_joined(sent, lambda c: c.t), trace.t[:n])
            and _bits_equal(_joined(sent, lambda c: c.body_pos), trace.body_pos[:n])
            and _bits_equal(_joined(sent, lambda c: c.body_quat), trace.body_quat[:n])
            and all(_bits_equal(_joined(sent, lambda c, k=k: c.columns[k]), trace.columns[k][:n]) for k in names))


class RunWriter:
    """Writes one run directory: rows streamed during the run (:meth:`send`), the rest at :meth:`finish`.

    ``run_dir`` is replaced whole when :meth:`finish` returns; until then the files are in a hidden
    temporary directory beside it, removed by :meth:`abort` (and on any error in :meth:`finish`).
    Pass :meth:`send` as the simulation's ``on_chunk``. ``record``: write ``recording.rrd`` (without
    it there is nothing worth a helper: trace.parquet is written at :meth:`finish`, here).
    """

    def __init__(self, run_dir: str | os.PathLike[str], *, record: bool = True) -> None:
        from .outputs import atomic_directory

        self.run_dir = Path(run_dir)
        self.record = record
        self._stack = contextlib.ExitStack()
        self.tmp = self._stack.enter_context(atomic_directory(self.run_dir))
        self._sent: list[Trace] = []
        self._helper, self._last = _acquire() if record else (None, False)  # _last: the helper exits after it
        self.fallback_reason: str | None = None  # why the files were written in this process, if they were
        self.rewritten = False  # whether the streamed rows differed from the final trace
        self.helper_timings: dict = {}  # the helper's own: logs, log_s, close_log_s, close_files_s (s)
        if self._helper is not None:
            self._call(("open", str(self.tmp), "hydrosim", self._last))

    @property
    def streaming(self) -> bool:
        """Whether rows sent now go to the helper (else everything is written at :meth:`finish`)."""
        return self._helper is not None

    def _call(self, message: tuple) -> None:
        try:
            self._helper.send(message)
        except _HelperError as exc:
            self._drop(str(exc))

    def _drop(self, reason: str) -> None:
        """Stop using the helper for this run; the files are then written here."""
        self.fallback_reason = reason
        helper, self._helper = self._helper, None
        if helper is not None:
            _release(helper, retire=self._last)

    def send(self, rows: Trace) -> None:
        """Stream a chunk of rows (the next rows of the run) to the helper."""
        if self._helper is None:
            return
        rows = _snapshot(rows)
        self._sent.append(rows)
        self._call(("rows", rows))

    def finish(self, scenario, trace: Trace, metrics: dict) -> Path:
        """Write the outputs of the final ``trace`` and move the directory onto ``run_dir``."""
        from . import outputs

        try:
            recording_id = None
            if self._helper is not None:
                n = sum(len(c) for c in self._sent)
                if n < len(trace) or not self._sent:  # the rest: the helper logs it during the check
                    self._call(("rows", trace.rows(n, len(trace))))
                if self._helper is not None:
                    self.rewritten = not sent_rows_match(self._sent, trace)
                    # the header carries the final status; with rows that differ, the final trace itself
                    self._call(("close", trace.rows(0, 0), trace if self.rewritten else None))
            if self._helper is not None:
                (self.tmp / "scenario.toml").write_text(scenario.document, encoding="utf-8")  # meanwhile
                try:
                    reply = self._helper.receive()
                except _HelperError as exc:
                    self._drop(str(exc))
                else:
                    if reply[0] == "ok":
                        recording_id, self.helper_timings = reply[1], reply[2]
                        helper, self._helper = self._helper, None
                        _release(helper, retire=self._last)
                    else:
                        self._drop(f"the helper process failed: {reply[1]}")
            if recording_id is None:  # no helper, or it failed: everything here, the plain way
                if self.fallback_reason is not None:
                    warnings.warn(f"outputs written in-process: {self.fallback_reason}", RuntimeWarning,
                                  stacklevel=2)
                outputs.write_run_files(self.tmp, scenario, trace, metrics, record=self.record)
            else:
                outputs.write_json(self.tmp / "metrics.json", dict(metrics, recording_id=recording_id))
        except BaseException:
            self.abort()
            raise
        self._stack.close()  # replaces run_dir
        return self.run_dir

    def abort(self) -> None:
        """Discard everything written so far (``run_dir`` is left as it was)."""
        if self._helper is not None:
            helper = self._helper
            self._call(("abort",))
            if self._helper is not None:
                with contextlib.suppress(_HelperError):
                    helper.receive()  # the helper has closed its files before the directory goes
                self._drop("aborted")
        self._stack.__exit__(RuntimeError, RuntimeError("aborted"), None)  # removes the directory


# ------------------------------------------------------------------------------------ helper side
def _concat(chunks: list[Trace], header: Trace | None = None) -> Trace:
    """The chunks as one Trace (its other fields, e.g. the final status, from ``header`` when given)."""
    if len(chunks) == 1 and header is None:
        return chunks[0]
    return dataclasses.replace(
        header if header is not None else chunks[0], t=_joined(chunks, lambda c: c.t),
        columns={k: _joined(chunks, lambda c, k=k: c.columns[k]) for k in chunks[0].columns},
        body_pos=_joined(chunks, lambda c: c.body_pos), body_quat=_joined(chunks, lambda c: c.body_quat),
    )


class _Background(threading.Thread):
    """``fn(*args)`` on a thread; :meth:`join` re-raises its exception."""

    def __init__(self, fn, *args) -> None:
        super().__init__(daemon=True)
        self._call, self._error = (fn, args), None
        self.start()

    def run(self) -> None:
        fn, args = self._call
        try:
            fn(*args)
        except BaseException as exc:  # re-raised in the caller's thread
            self._error = exc

    def join(self, timeout=None) -> None:
        super().join(timeout)
        if self._error is not None:
            raise self._error


class _Job:
    """One run's files being written by the helper."""

    def __init__(self, directory: str, application_id: str) -> None:
        from uuid import uuid4

        self.directory = Path(directory)
        self.application_id = application_id
        self.recording_id = str(uuid4())
        self.rec = None
        self.error: str | None = None
        self.chunks: list[Trace] = []  # every row received, for trace.parquet
        self.waiting: list[Trace] = []  # rows not logged to the recording yet
        self.timings = {"logs": 0, "log_s": 0.0, "close_log_s": 0.0, "close_files_s": 0.0}  # for benchmarks

    @property
    def rrd(self) -> Path:
        return self.directory / "recording.rrd"

    def add(self, chunks: list[Trace]) -> None:
        self.chunks.extend(chunks)
        self.waiting.extend(chunks)
        values = sum(len(c) * max(1, len(c.columns)) for c in self.waiting)
        if values >= BATCH_VALUES:
            self._log_waiting()

    def _log_waiting(self) -> None:
        if self.waiting:
            rows, self.waiting = _concat(self.waiting), []
            self._log(rows)

    def _log(self, rows: Trace) -> None:
        if self.error is not None:
            return
        from .recording import blueprint, log_trace

        t0 = time.perf_counter()
        self.timings["logs"] += 1
        try:
            first = self.rec is None
            if first:
                import rerun as rr

                self.rec = rr.RecordingStream(self.application_id, recording_id=self.recording_id)
                self.rec.save(self.rrd, default_blueprint=blueprint(rows))
            log_trace(self.rec, rows, static_geometry=first, series_lines=first)
        except Exception as exc:  # reported at close; the parent then writes the files itself
            self.error = f"{type(exc).__name__}: {exc}"
        self.timings["log_s"] += time.perf_counter() - t0

    def discard(self) -> None:
        if self.rec is not None:
            with contextlib.suppress(Exception):
                self.rec.disconnect()
            self.rec = None
        self.rrd.unlink(missing_ok=True)
        (self.directory / "trace.parquet").unlink(missing_ok=True)

    def close(self, header: Trace, full: Trace | None) -> tuple:
        """Finish both files from the rows received (with ``header``'s status), or from ``full``."""
        from .parquet import write_parquet

        if full is not None:
            self.discard()
            self.error, self.chunks, self.waiting = None, [full], [full]
        t0 = time.perf_counter()
        self._log_waiting()  # Rerun encodes it on its own threads while the table is written
        t1 = time.perf_counter()
        if self.error is None and self.rec is None:
            self.error = "no rows were sent"
        try:
            if self.error is None:
                trace = full if full is not None else _concat(self.chunks, header)
                # the table is written on a thread while Rerun flushes (both mostly outside the GIL)
                table = _Background(write_parquet, trace, self.directory / "trace.parquet")
                try:
                    self.rec.disconnect()  # flushes and writes the footer
                    self.rec = None
                finally:
                    table.join()
                umask = os.umask(0)
                os.umask(umask)
                os.chmod(self.rrd, 0o666 & ~umask)
        except Exception as exc:
            self.error = f"{type(exc).__name__}: {exc}"
        if self.error is not None:
            self.discard()
            return ("error", self.error)
        self.timings.update(close_log_s=t1 - t0, close_files_s=time.perf_counter() - t1)
        return ("ok", self.recording_id, self.timings)


def helper_main() -> None:
    """The helper process: :func:`serve` on its stdin and stdout, then exit at once. (A normal interpreter
    exit races with Rerun's threads, which stay alive, and the blocked reader thread: it sometimes ended in
    SIGABRT; every file is closed and every answer flushed by then.)"""
    code = 1
    try:
        serve()
        code = 0
    finally:
        os._exit(code)


def serve(stdin=None, stdout=None) -> None:
    """The helper's loop: read messages from ``stdin`` until it closes, answer on ``stdout``.

    Messages: ``("open", directory, application_id, last)`` starts a run's files (``last``: exit once
    it is closed or aborted); ``("rows", Trace)`` adds
    rows (logged in batches of :data:`BATCH_VALUES`); ``("close", header, full)`` writes trace.parquet
    and finishes recording.rrd (from the rows received with the status of ``header``, or from the
    Trace ``full`` unless it is None) and answers ``("ok", recording_id)`` or ``("error", message)``
    (the files are then deleted); ``("abort",)`` deletes them and answers ``("aborted",)``.
    """
    import queue
    import signal

    with contextlib.suppress(ValueError):  # not the main thread (tests)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    sys.setswitchinterval(1e-4)  # the reader thread takes a chunk off the pipe soon after it arrives
    stdin = stdin if stdin is not None else sys.stdin.buffer
    if stdout is None:  # the protocol keeps the real stdout; anything printed goes to /dev/null
        stdout = os.fdopen(os.dup(1), "wb")
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.close(devnull)
    inbox: queue.Queue = queue.Queue()

    def read() -> None:  # so that the parent's writes never wait while rows are being logged
        while True:
            try:
                inbox.put(pickle.load(stdin))
            except Exception:  # EOF: the parent is done or gone
                inbox.put(None)
                return

    threading.Thread(target=read, daemon=True).start()  # drains the pipe from now on, even while importing
    import hydrosim.recording  # noqa: F401  (imports Rerun now, before the first run needs it)

    def answer(message: tuple) -> None:
        pickle.dump(message, stdout, protocol=_PROTOCOL)
        stdout.flush()

    job: _Job | None = None
    last = False
    nothing = object()
    pending = nothing
    while True:
        message = pending if pending is not nothing else inbox.get()
        pending = nothing
        if message is None:
            if job is not None:
                job.discard()
            return
        kind = message[0]
        if kind == "open":
            if job is not None:
                job.discard()
            job = _Job(message[1], message[2])
            last = bool(message[3]) if len(message) > 3 else False
        elif kind == "rows":
            chunks = [message[1]]
            while True:  # everything already waiting is taken in one go
                try:
                    nxt = inbox.get_nowait()
                except queue.Empty:
                    break
                if nxt is not None and nxt[0] == "rows":
                    chunks.append(nxt[1])
                else:
                    pending = nxt
                    break
            if job is not None:
                job.add(chunks)
        elif kind == "close":
            answer(job.close(message[1], message[2]) if job is not None else ("error", "no run open"))
            job = None
            if last:
                return
        elif kind == "abort":
            if job is not None:
                job.discard()
                job = None
            answer(("aborted",))
            if last:
                return
