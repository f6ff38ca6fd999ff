"""Stopping cleanly on Ctrl-C (SIGINT), SIGTERM and SIGHUP, and never while outputs are being written.

Three pieces:

- :func:`stop_on_signals` (the command line, for the whole command): SIGINT, SIGTERM and SIGHUP are
  blocked in every thread of the process (threads inherit the block, so the native threads of Rerun,
  pyarrow or BLAS never receive them and the default action never kills the process half-way through
  a write); one watcher thread takes them with ``sigwait``. A signal is then delivered to the main thread
  as :class:`Interrupted` (a KeyboardInterrupt), or held while a :func:`deferred_signals` block runs.
- :func:`deferred_signals`: a block during which signals are held (writing a run directory). A signal
  that arrives meanwhile is acknowledged on stderr ("finishing the outputs first"); a second one too; at
  the end of the outermost block the first is raised as :class:`Interrupted`.
- :func:`interruptible`: inside a deferred block, the part that may be stopped (the simulation loop,
  which catches :class:`Interrupted` between rows and returns its rows so far, marked "partial").

Without :func:`stop_on_signals` (a library caller), :func:`deferred_signals` blocks SIGINT, SIGTERM and
SIGHUP in the calling thread (``pthread_sigmask``) and :func:`interruptible` unblocks them. The command
line exits with 128 + the signal's number (130 SIGINT, 143 SIGTERM, 129 SIGHUP).
"""

from __future__ import annotations

import _thread
import contextlib
import os
import signal
import threading

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class Interrupted(KeyboardInterrupt):
    """A stop requested by a signal; ``signum`` is the signal's number."""

    def __init__(self, signum: int = signal.SIGINT):
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)


def signal_name(exc: BaseException) -> str:
    return signal.Signals(getattr(exc, "signum", signal.SIGINT)).name


def _raise(signum, frame):
    raise Interrupted(signum)


class _Watcher:
    """The process-wide state of :func:`stop_on_signals`: holds, the interruptible depth, pending signals."""

    def __init__(self):
        self.lock = threading.Lock()
        self.holds = 0
        self.open = 0
        self.pending: list[int] = []
        self.thread = threading.Thread(target=self._watch, name="hydrosim-signals", daemon=True)

    def _watch(self) -> None:
        while True:
            signum = signal.sigwait(set(SIGNALS))
            with self.lock:
                deliver = self.holds == 0 or self.open > 0
                if not deliver:
                    self.pending.append(int(signum))
            if deliver:
                _thread.interrupt_main(signum)
            else:
                name = signal.Signals(signum).name
                os.write(2, f"hydrosim: {name} received: finishing the outputs first\n".encode())


_WATCHER: _Watcher | None = None


class _Library:
    """Without :func:`stop_on_signals` (a library caller, in the main thread): the mask keeps stop signals
    from this thread, but a thread that is not ours (a BLAS pool's, started with them unblocked) can take
    one, and Python then runs the SIGINT handler in this thread wherever it is, inside a deferred block too
    (a thread start, a join, a write). So, while a deferred block runs, Python's default SIGINT handler is
    replaced by one that holds the signal unless an :func:`interruptible` block is open. A handler of the
    user's own is left alone."""

    def __init__(self):
        self.holds = 0
        self.open = 0
        self.pending: list[int] = []
        self.hooked = False

    def hook(self) -> None:
        self.hooked = signal.getsignal(signal.SIGINT) is signal.default_int_handler
        if self.hooked:
            signal.signal(signal.SIGINT, self._handler)

    def unhook(self) -> None:
        if self.hooked and signal.getsignal(signal.SIGINT) == self._handler:
            signal.signal(signal.SIGINT, signal.default_int_handler)
        self.hooked = False

    def _handler(self, signum, frame):
        if self.open > 0:
            raise Interrupted(signum)
        self.pending.append(int(signum))


_LIBRARY = _Library()


def _in_main() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def stop_on_signals():
    """For the ``with`` block (main thread), SIGINT, SIGTERM and SIGHUP raise :class:`Interrupted` in the
    main thread, except inside :func:`deferred_signals` (see the module docstring)."""
    global _WATCHER
    if not _in_main() or _WATCHER is not None:
        yield
        return
    old_handlers = {s: signal.signal(s, _raise) for s in SIGNALS}
    old_mask = signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)
    _WATCHER = _Watcher()
    _WATCHER.thread.start()
    try:
        yield
    finally:
        # the watcher stays blocked in sigwait (a daemon thread); signals go back to their handlers
        _WATCHER = None
        for s, h in old_handlers.items():
            signal.signal(s, h)
        signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)


@contextlib.contextmanager
def deferred_signals():
    """Hold stop signals for the ``with`` block; the first one that arrived is raised when the outermost
    block ends (see the module docstring)."""
    w = _WATCHER
    if not _in_main():
        yield
        return
    if w is None:
        old = signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)
        lib, first = _LIBRARY, None
        outer = lib.holds == 0
        if outer:
            lib.hook()
        lib.holds += 1
        saved_open, lib.open = lib.open, 0
        try:
            yield
        finally:
            lib.holds -= 1
            lib.open = saved_open
            if lib.pending and (lib.holds == 0 or lib.open > 0):
                first, lib.pending = lib.pending[0], []
            if outer:
                lib.unhook()
            signal.pthread_sigmask(signal.SIG_SETMASK, old)  # a pending signal is delivered now
        if first is not None:
            raise Interrupted(first)
        return
    with w.lock:
        w.holds += 1
        saved_open, w.open = w.open, 0
    try:
        yield
    finally:
        with w.lock:
            w.holds -= 1
            w.open = saved_open
            first = w.pending[0] if w.pending and (w.holds == 0 or w.open > 0) else None
            if first is not None:
                w.pending.clear()
    if first is not None:
        raise Interrupted(first)


@contextlib.contextmanager
def interruptible():
    """Inside :func:`deferred_signals`, a block that stop signals may interrupt (a signal held before it
    began is raised at once)."""
    w = _WATCHER
    if not _in_main():
        yield
        return
    if w is None:
        old = signal.pthread_sigmask(signal.SIG_UNBLOCK, SIGNALS)
        lib = _LIBRARY
        lib.open += 1
        try:
            if lib.pending:
                raise Interrupted(lib.pending.pop(0))
            yield
        finally:
            lib.open -= 1
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
        return
    with w.lock:
        w.open += 1
        first = w.pending.pop(0) if w.pending else None
    try:
        if first is not None:
            raise Interrupted(first)
        yield
    finally:
        with w.lock:
            w.open -= 1


def held_signals() -> tuple[int, ...]:
    """The stop signals held so far by the :func:`deferred_signals` blocks running (their numbers)."""
    w = _WATCHER
    if w is None:
        return tuple(_LIBRARY.pending)
    with w.lock:
        return tuple(w.pending)


def child_signal_defaults() -> None:
    """For a child process of ours (a sweep worker): the stop signals unblocked, SIGTERM and SIGHUP at their
    default action (the parent decides about SIGINT)."""
    signal.pthread_sigmask(signal.SIG_UNBLOCK, SIGNALS)
    for s in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(s, signal.SIG_DFL)


def deferring() -> bool:
    """Whether a :func:`deferred_signals` block is open: only then must a loop that may be stopped run inside
    :func:`interruptible` (outside one, stop signals reach the main thread as they are; the step API's compiled
    boundary, :mod:`hydrosim.session`, skips the mask round trip then)."""
    w = _WATCHER
    return (w.holds > 0) if w is not None else _LIBRARY.holds > 0
