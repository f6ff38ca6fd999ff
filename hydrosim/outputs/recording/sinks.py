"""Where a recording goes: a file, written by the writer process (:func:`write_recording`), or a live viewer
(:class:`LiveViewer`).

Why a process of its own. Each Rerun ``RecordingStream`` leaves OS threads and buffers behind when dropped
(rerun-io/rerun#2116; Rerun 0.46: 4 threads and ~7 MiB a recording). The data stream's are freed by Rerun's
orphan clean-up (:func:`hydrosim.outputs.recording.writing.release_streams`), but the blueprint stream that
``save(default_blueprint=...)`` creates inside Rerun is never freed (2 threads a recording, checked by running
it), and no public API reaches it. So recordings are written in a writer process: this process never loads
Rerun for them and its thread count and memory stay bounded however many it writes; the writer is replaced by a
fresh one after :data:`WRITER_RECORDINGS` recordings, which bounds its own. It also takes ``import rerun``
(0.5-0.9 s, more than writing a run's recording) off the command's path: ``hydrosim run`` starts it
(:func:`start_writer`) before the run, so Rerun loads while the run simulates. Where that is safe it is a fork of
this process (:mod:`hydrosim.outputs.recording.forking`: it inherits numpy, MuJoCo and hydrosim's modules, and
imports only Rerun), else a fresh interpreter; both serve the same pipe protocol.

The writer receives the traces and their :class:`RunContext` (pickled over a pipe) and writes with
:func:`hydrosim.outputs.recording.writing.write_here`, the same code as in process; errors and warnings come back
and are raised and warned here. :func:`begin_recording` sends a recording and returns at once, so that the caller
writes its other files while the writer writes this one (:meth:`PendingRecording.result` waits for it; replies
come back in the order the recordings were sent). It runs in a session of its own (a Ctrl-C at the terminal does
not reach it: this process decides), with the stop signals ignored, and ends when this process closes its pipe
(at exit, or :func:`stop_writer`): it has then replied for every recording (each file complete and in place), so
it leaves with ``os._exit`` (no interpreter teardown, ~0.1 s with Rerun loaded, which this process would wait
for); a writer never sent a recording (the command stopped before its outputs) is killed. A run directory's
recording is written beside its other files only with room to spare (:func:`room_to_write_beside`). If the writer
cannot start or has died, the recording is written here instead. This module does not import Rerun until a
recording is written here or a live view starts.
"""

from __future__ import annotations

import atexit
import os
import pickle
import signal
import struct
import subprocess
import sys
import threading
import warnings
from collections.abc import Mapping
from pathlib import Path

from hydrosim.core.trace import Trace
from hydrosim.outputs.recording.context import RunContext, run_context

__all__ = ["LiveViewer", "PendingRecording", "begin_recording", "room_to_write_beside", "serve", "start_writer",
           "stop_writer", "write_recording", "writer_pid"]

_HEADER = struct.Struct("<Q")
_lock = threading.RLock()
_writer = None  # a subprocess.Popen or a forking.ForkedWriter
_written = 0  # recordings written by the current writer
_sent = 0  # recordings sent to the current writer
_pending: list[PendingRecording] = []  # sent to the current writer, no reply read yet (in the order sent)
_owner = 0  # the process that started it (a forked child starts its own: the pipes are its parent's)
#: recordings a writer process writes before it is replaced (each leaves 2 of Rerun's threads in it)
WRITER_RECORDINGS = 25


def _contexts(traces, scenarios) -> dict[str, RunContext]:
    labels = [""] if isinstance(traces, Trace) else [str(p) for p in traces]
    if scenarios is None or not isinstance(scenarios, Mapping):
        ctx = run_context(scenarios)
        return {p: ctx for p in labels}
    return {p: run_context(scenarios.get(p)) for p in labels}


def _send(stream, obj) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(_HEADER.pack(len(data)))
    stream.write(data)
    stream.flush()


def _receive(stream):
    head = stream.read(_HEADER.size)
    if len(head) < _HEADER.size:
        raise EOFError("the recording writer closed its pipe")
    (size,) = _HEADER.unpack(head)
    data = stream.read(size)
    if len(data) < size:
        raise EOFError("the recording writer closed its pipe")
    return pickle.loads(data)


def start_writer() -> None:
    """Start the writer process (it imports Rerun at once), unless it runs: a fork of this process where that is
    safe (:mod:`hydrosim.outputs.recording.forking`), else a fresh interpreter. Idempotent."""
    global _writer, _written, _sent, _owner
    with _lock:
        if _writer is not None and _owner == os.getpid() and _writer.poll() is None:
            return
        _lose_pending()  # a dead writer's (a forked child's are its parent's)
        _written, _sent, _owner = 0, 0, os.getpid()
        from hydrosim.outputs.recording.forking import fork_writer

        _writer = fork_writer(serve)  # inherits this process's imports, where a fork is safe
        if _writer is not None:
            return
        root = str(Path(__file__).resolve().parents[3])  # the directory holding the hydrosim package
        code = f"import sys; sys.path.insert(0, {root!r}); from hydrosim.outputs.recording.sinks import serve; serve()"
        from hydrosim.children import child_environ  # PYTHONSAFEPATH: `-c` puts no current directory on sys.path

        _writer = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                   start_new_session=True, close_fds=True, env=child_environ())


def writer_pid() -> int | None:
    """The writer process's id while it runs, else None."""
    w = _writer
    return w.pid if w is not None and _owner == os.getpid() and w.poll() is None else None


def stop_writer(timeout_s: float = 10.0) -> None:
    """Close the writer's pipe and wait for it to end: it finishes the recordings sent to it first, and their
    replies are kept for their :meth:`PendingRecording.result`; a writer never sent a recording is killed (it may
    still be importing Rerun, and has nothing to finish). One that has not ended after ``timeout_s`` is killed (what
    it had not replied for is then written here)."""
    global _writer
    with _lock:
        w, _writer = _writer, None
        if w is None or _owner != os.getpid():
            _lose_pending()
            return
        try:
            w.stdin.close()
        except OSError:
            pass
        if _sent == 0:
            w.kill()
        try:
            w.wait(timeout=timeout_s)  # its replies (a few hundred bytes each) wait in the pipe
        except subprocess.TimeoutExpired:
            w.kill()
            w.wait()
        if _pending:
            _read_replies(_pending[-1])
        _lose_pending()
        if w.stdout is not None:
            w.stdout.close()


atexit.register(stop_writer)


class PendingRecording:
    """A recording sent to the writer (or to be written here): :meth:`result` waits for it."""

    def __init__(self, path: str, job: tuple, writer) -> None:
        self._path, self._job, self._writer = path, job, writer
        self._reply: tuple | None = None  # (ok, recording id or exception, [(warning, category)])
        self._done: str | None = None

    def result(self) -> str:
        """Wait for the recording to be written and return its recording id; raise what writing it raised
        (and warn what it warned). Idempotent."""
        if self._done is not None:
            return self._done
        with _lock:
            if self._reply is None and self._writer is not None:
                _read_replies(self)
            if not _pending and _written >= WRITER_RECORDINGS and writer_pid() is not None:
                stop_writer()  # a fresh writer (it loads Rerun meanwhile)
                start_writer()
        if self._reply is None:  # the writer could not run or was lost: written here
            from hydrosim.outputs.recording.writing import write_here

            _path, traces, contexts, application_id, focus = self._job
            self._done = write_here(self._path, traces, application_id=application_id, scenarios=contexts,
                                    focus=focus)
            return self._done
        ok, value, caught = self._reply
        self._reply = (ok, value, [])
        for message, category in caught:
            warnings.warn(message, category, stacklevel=3)
        if not ok:
            raise value
        self._done = value
        return value

    def wait(self) -> None:
        """Wait for the writer to be done with the recording, whatever came of it (nothing raised or warned)."""
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                self.result()
            except Exception:
                pass


def _lose_pending() -> None:
    """The recordings sent to the current writer and not replied for are written here (their result())."""
    for p in _pending:
        p._writer = None
    _pending.clear()


def _read_replies(until: PendingRecording) -> None:
    """Read the writer's replies, in the order the recordings were sent, up to ``until``'s (under ``_lock``)."""
    global _writer, _written
    while _pending and until._reply is None and until._writer is not None:
        head = _pending[0]
        try:
            reply = _receive(head._writer.stdout)
        except (OSError, EOFError, ValueError):  # it died (or its pipe was closed): the rest are written here
            if _writer is head._writer:
                _writer = None
            _lose_pending()
            return
        _pending.pop(0)
        head._reply = reply
        _written += 1


#: free space (bytes per byte of the trace's arrays, and a floor) under which a run directory's recording is written
#: after its other files, not beside them: Rerun 0.46 can hang for ever in ``disconnect`` when its file sink meets a
#: full disk (docs/recordings.md); written after, a full disk stops trace.parquet first
ROOM_PER_TRACE_BYTE, ROOM_FLOOR = 8, 256 * 2**20


def room_to_write_beside(directory: str | os.PathLike[str], trace: Trace) -> bool:
    """Whether the file system of ``directory`` has room for ``trace``'s recording and its other files many times
    over (:data:`ROOM_PER_TRACE_BYTE`, :data:`ROOM_FLOOR`), so that the recording may be written while they are."""
    size = sum(a.nbytes for a in (trace.t, trace.body_pos, trace.body_quat, *trace.columns.values()))
    try:
        st = os.statvfs(directory)
    except OSError:
        return False
    return st.f_bavail * st.f_frsize >= max(ROOM_FLOOR, ROOM_PER_TRACE_BYTE * size)


def begin_recording(path: str | os.PathLike[str], traces: Trace | Mapping[str, Trace], *,
                    application_id: str | None = None, scenarios=None, focus: str | None = None
                    ) -> PendingRecording:
    """Send a recording to the writer and return at once (the arguments of :func:`write_recording`); the caller
    must call :meth:`PendingRecording.result` (or ``wait``) before it uses, moves or deletes the directory of
    ``path``. The traces must not change until then."""
    global _writer, _sent
    if not isinstance(traces, Trace) and (not isinstance(traces, Mapping) or not traces
                                          or not all(isinstance(t, Trace) for t in traces.values())):
        raise TypeError("traces must be a Trace or a non-empty Mapping prefix -> Trace")
    contexts = _contexts(traces, scenarios)
    target = str(Path(path).absolute())
    job = (target, traces, contexts, application_id, focus)
    with _lock:
        try:
            start_writer()
            w = _writer
            _send(w.stdin, job)
        except (OSError, EOFError):
            _writer = None
            return PendingRecording(target, job, None)
        _sent += 1
        pending = PendingRecording(target, job, w)
        _pending.append(pending)
        return pending


def write_recording(path: str | os.PathLike[str], traces: Trace | Mapping[str, Trace], *,
                    application_id: str | None = None, scenarios=None, focus: str | None = None) -> str:
    """Write the trace(s) as one .rrd file at ``path`` and return its (fresh, uuid4) recording id.

    A Mapping is prefix -> Trace, all overlaid in the one recording. ``scenarios``: the Scenario (or prefix ->
    Scenario, or :class:`RunContext`) of the run(s), for the facts, gains, limits and the observer's nominal plant
    (D_true); ``focus``: the joint the recording is about (e.g. the compared joint). ``application_id``: default
    :func:`hydrosim.outputs.recording.views.layout_application_id`. The default blueprint is stored in the
    file. The file is written to a temporary file in the same directory, finalised, then moved onto ``path``
    with ``os.replace``; on any error the temporary file is removed and ``path`` is untouched. (No fsync, which
    cost ~9 ms a file: a run can be repeated from its scenario.toml.) Written by the writer process (see the
    module docstring), else here if it cannot run. :func:`begin_recording` is the same without the wait.
    """
    return begin_recording(path, traces, application_id=application_id, scenarios=scenarios,
                           focus=focus).result()


def serve() -> None:
    """The writer process: write each recording received on stdin, reply on stdout, until stdin closes."""
    for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(s, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, (signal.SIGINT, signal.SIGTERM, signal.SIGHUP))
    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # anything printed goes to stderr, never into the replies
    stdin = os.fdopen(os.dup(0), "rb")
    from hydrosim.outputs.recording.writing import warm_up, write_here  # imports Rerun while the run simulates

    warm_up()  # the first file's one-time costs, before the trace arrives

    while True:
        try:
            path, traces, contexts, application_id, focus = _receive(stdin)
        except EOFError:  # every recording replied for (complete and in place): no teardown to wait for
            sys.stderr.flush()
            os._exit(0)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                reply = (True, write_here(path, traces, application_id=application_id, scenarios=contexts,
                                          focus=focus), [])
            except Exception as exc:  # the caller raises it
                try:
                    pickle.dumps(exc)
                except Exception:
                    exc = RuntimeError(f"{type(exc).__name__}: {exc}")
                reply = (False, exc, [])
        reply = (reply[0], reply[1], [(str(w.message), w.category) for w in caught])
        _send(out, reply)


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
    step loop. Events, limit lines and fault windows are not streamed (they need the whole run: they are in the
    run's recording.rrd); no joint is collapsed into the held tab (the first chunk cannot tell).
    """

    def __init__(self, template: Trace, *, address: str | None = None, application_id: str | None = None,
                 prefix: str = "", stream=None) -> None:
        import rerun as rr

        from hydrosim.outputs.recording.series import plan
        from hydrosim.outputs.recording.views import blueprint, layout_application_id, recording_name

        self.prefix = prefix
        mapping = {prefix: template}
        self.blueprint = blueprint(mapping, collapse_held=False)
        self._plan = plan(mapping, collapse_held=False)
        app = application_id or layout_application_id(mapping)
        if stream is not None:
            self._rec = stream
            self.recording_id = str(stream.get_recording_id())
            stream.send_blueprint(self.blueprint, make_active=True, make_default=True)
        else:
            from uuid import uuid4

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
        from hydrosim.outputs.recording.series import log_trace

        if self._closed:
            raise RuntimeError("LiveViewer is closed")
        first = not self._static_sent
        tabs, held = self._plan
        log_trace(self._rec, rows, self.prefix, static_geometry=first, series_lines=first, live=True, tabs=tabs,
                  held=held)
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
