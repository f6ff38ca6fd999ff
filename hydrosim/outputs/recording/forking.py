"""The recording's writer as a fork of this process (:func:`fork_writer`), where that is safe (:func:`fork_refusal`).

Why. A writer started as a fresh interpreter imports Python, numpy, hydrosim's modules and Rerun: ~1.2 s of CPU a
command on this project's 2-core machine, which competes with the command's own on shared cores (issue 27,
docs/recordings.md "Writing, threads and cost"). A fork inherits what the command has already imported (numpy,
MuJoCo, hydrosim's scenario and output modules), so it imports Rerun alone: ~0.7 s. The command line forks it once
the input is validated, before the run (hydrosim/cli.py).

When. A fork copies only the thread that calls it; a lock another thread held stays held in the child for ever.
So the writer is forked only from the main thread, on Linux, and only while the other threads are known to be
safe to leave behind:

- Python threads: none but hydrosim's signal watcher (:mod:`hydrosim.interrupts`, parked in ``sigwait``, which
  holds no lock there);
- native threads: neither Rerun (``rerun_bindings``, its stream threads) nor a launched numba threading layer
  (``numba.threading_layer()`` answers) is in the process. What is left was made to survive a fork: the BLAS pool
  numpy starts at import (OpenBLAS stops and restarts it around a fork, ``pthread_atfork``), pyarrow's
  (jemalloc's background thread and Arrow's thread pools, which Arrow's and jemalloc's at-fork handlers reset in
  the child), the signal watcher above.

What the writer needs and the command imports anyway is imported before the fork (:data:`PRELOAD`: pyarrow, which
the command needs for trace.parquet): the writer then does not import it a second time.

Otherwise (a library caller with Rerun loaded, a test process, a sweep's threads) :func:`fork_writer` returns
None and the writer is started as a fresh interpreter (:mod:`hydrosim.outputs.recording.sinks`), as before.

The child: a session of its own (``setsid``: a Ctrl-C at the terminal does not reach it), its stdin and stdout the
two pipes, ``sys.path`` without the current directory (:func:`hydrosim.children.child_sys_path`), the inherited
objects frozen out of its garbage collector (``gc.freeze``: it never scans the command's heap, which would copy
its pages), then ``serve``; it leaves with ``os._exit`` whatever happens (never the command's ``atexit``
handlers, never back into the command's code). Buffered stdout and stderr are flushed before the fork, so that
nothing is printed twice.
"""

from __future__ import annotations

import gc
import importlib
import os
import select
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable
from typing import BinaryIO

__all__ = ["ForkedWriter", "fork_refusal", "fork_writer"]

#: the Python threads a fork may leave behind (hydrosim.interrupts' watcher, parked in sigwait)
SAFE_THREADS = frozenset({"hydrosim-signals"})
#: modules whose native threads a fork must not leave behind (their locks could stay held in the child)
UNSAFE_MODULES = ("rerun_bindings", "rerun")
#: imported before the fork: the writer needs them and the command imports them anyway (trace.parquet)
PRELOAD = ("pyarrow",)


def fork_refusal() -> str | None:
    """Why this process may not fork the writer now, or None when it may."""
    if not sys.platform.startswith("linux") or not hasattr(os, "fork"):
        return "not Linux"
    if threading.current_thread() is not threading.main_thread():
        return "not the main thread"
    others = [t.name for t in threading.enumerate() if t is not threading.main_thread() and t.is_alive()]
    unsafe = [name for name in others if name not in SAFE_THREADS]
    if unsafe:
        return f"Python threads {unsafe}"
    loaded = [m for m in UNSAFE_MODULES if m in sys.modules]
    if loaded:
        return f"{loaded[0]} is loaded (its native threads)"
    numba = sys.modules.get("numba")
    if numba is not None:
        try:
            layer = numba.threading_layer()
        except ValueError:  # "Threading layer is not initialized."
            layer = None
        if layer is not None:
            return f"numba's {layer} threading layer runs"
    return None


class ForkedWriter:
    """A forked writer, with the part of :class:`subprocess.Popen` the writer's owner uses: ``pid``, ``stdin``,
    ``stdout``, ``returncode``, :meth:`poll`, :meth:`wait`, :meth:`kill`."""

    def __init__(self, pid: int, stdin: BinaryIO, stdout: BinaryIO) -> None:
        self.pid, self.stdin, self.stdout = pid, stdin, stdout
        self.returncode: int | None = None

    def _reap(self, flags: int) -> int | None:
        if self.returncode is None:
            try:
                pid, status = os.waitpid(self.pid, flags)
            except ChildProcessError:  # reaped by someone else: it has ended
                self.returncode = -1
            else:
                if pid:
                    self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def poll(self) -> int | None:
        return self._reap(os.WNOHANG)

    def wait(self, timeout: float | None = None) -> int:
        """Its exit code once it has ended; :class:`subprocess.TimeoutExpired` after ``timeout`` s."""
        import subprocess

        if timeout is None or self.poll() is not None:
            return self._reap(0)
        try:
            fd = os.pidfd_open(self.pid)
        except (AttributeError, OSError):  # no pidfd (Linux < 5.3): poll its end
            deadline = time.monotonic() + timeout
            while self.poll() is None:
                if time.monotonic() >= deadline:
                    raise subprocess.TimeoutExpired(f"recording writer {self.pid}", timeout) from None
                time.sleep(0.005)
            return self.returncode
        try:
            ready, _, _ = select.select([fd], [], [], timeout)
        finally:
            os.close(fd)
        if not ready and self.poll() is None:
            raise subprocess.TimeoutExpired(f"recording writer {self.pid}", timeout)
        return self._reap(0)

    def kill(self) -> None:
        if self.poll() is None:
            try:
                os.kill(self.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


def fork_writer(serve: Callable[[], None]) -> ForkedWriter | None:
    """Fork a child that runs ``serve`` with the two pipes as its stdin and stdout; None (nothing started) when
    :func:`fork_refusal` refuses or the pipes cannot be made."""
    from hydrosim.children import child_sys_path

    if fork_refusal() is not None:
        return None
    for name in PRELOAD:
        importlib.import_module(name)
    try:
        fds = (*os.pipe(), *os.pipe())  # (job read, job write, reply read, reply write)
    except OSError:
        return None
    if min(fds) < 3:  # a standard stream was closed: the pipes would take its number
        for fd in fds:
            os.close(fd)
        return None
    job_r, job_w, reply_r, reply_w = fds
    path = child_sys_path()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, OSError, ValueError):
            pass
    try:
        pid = os.fork()
    except OSError:
        for fd in fds:
            os.close(fd)
        return None
    if pid == 0:  # the writer: never returns
        try:
            gc.freeze()
            os.setsid()
            os.dup2(job_r, 0)
            os.dup2(reply_w, 1)
            for fd in fds:
                os.close(fd)
            sys.path[:] = path
            serve()
        except BaseException:
            traceback.print_exc()
        finally:
            try:
                sys.stderr.flush()
            finally:
                os._exit(1)
    os.close(job_r)
    os.close(reply_w)
    return ForkedWriter(pid, os.fdopen(job_w, "wb"), os.fdopen(reply_r, "rb"))
