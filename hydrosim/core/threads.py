"""Compiled code that lets other threads run: :func:`jit_nogil`, and how many threads a batch uses.

:func:`jit_nogil` is :func:`controllers.jit.jit` with numba's ``nogil=True``: the compiled function releases
Python's global lock while it runs, so several threads can each run it (on their own arrays) on every core.
The sample pipeline's :func:`hydrosim.core.pipeline.advance` is compiled so: it touches no Python object
(MuJoCo's C functions, numpy arrays), and a batch of worlds (:mod:`hydrosim.core.batch`) runs one world's
segment per thread. The same cache directory and the same no-stale-code rule as :mod:`controllers.jit`
apply; without numba the function itself is returned (then threads take turns).
"""

from __future__ import annotations

import os

from controllers import jit as project_jit


def jit_nogil(fn=None, *, refcounts: bool = True):
    """``numba.njit(nogil=True)`` of ``fn`` (cached), or ``fn`` itself without numba.

    ``refcounts=False`` (as ``@jit_nogil(refcounts=False)``): compiled without numba's reference counting of
    arrays (its ``_nrt=False``), for a loop that only indexes arrays its caller holds and allocates none
    (docs/design.md, "The loop's cost")."""
    if fn is None:
        return lambda f: jit_nogil(f, refcounts=refcounts)
    if not project_jit.JIT:
        return fn
    options = {} if refcounts else {"_nrt": False}
    return project_jit.njit(fn, nogil=True, **options)  # cached in the directory of fn's compiled unit


def cores() -> int:
    """The CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


class Helper:
    """One persistent worker thread that runs a call handed to it while the caller runs another (both compiled
    code that releases the GIL: :mod:`hydrosim.batch_session` steps a share of its worlds on it). ``start(fn)``
    hands the call over; ``join()`` waits for it and returns its result (a KeyboardInterrupt arriving meanwhile
    is raised only once the call has finished, so no world is left half-stepped) or re-raises what the call
    raised. The thread starts with the stop signals blocked: only the caller's thread is interrupted."""

    def __init__(self, name: str = "hydrosim-helper"):
        import threading

        self._go, self._done = threading.Event(), threading.Event()
        self._call = None
        self._error: BaseException | None = None
        import signal

        from hydrosim.interrupts import SIGNALS

        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)
        old = signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)  # the thread starts with the stop signals blocked
        try:
            self._thread.start()
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)

    def _loop(self) -> None:
        while True:
            self._go.wait()
            self._go.clear()
            call = self._call
            if call is None:
                return
            try:
                self._result = call()
            except BaseException as exc:  # handed to join() in the caller's thread
                self._error = exc
            finally:
                self._done.set()

    def start(self, call) -> None:
        self._error = self._result = None
        self._done.clear()
        self._call = call
        self._go.set()

    def join(self):
        """Wait for the call; its result (or raise what it raised)."""
        interrupted = None
        while True:
            try:
                self._done.wait()
                break
            except KeyboardInterrupt as exc:  # the call still runs: wait for it, then raise
                interrupted = exc
        if self._error is not None:
            raise self._error
        if interrupted is not None:
            raise interrupted
        return self._result

    def close(self) -> None:
        """End the thread (after the call it runs, if any)."""
        self._call = None
        self._go.set()
