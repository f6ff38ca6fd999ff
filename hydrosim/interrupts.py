"""Stopping a run cleanly on Ctrl-C (SIGINT) or SIGTERM.

:func:`stop_on_signals` turns SIGTERM into :class:`Interrupted` (a KeyboardInterrupt, like SIGINT), which
the simulation loop catches between samples: the run stops at that sample and returns its trace marked
"partial". :func:`deferred_signals` blocks both signals while outputs are being written, so that a run
directory is finished before a pending signal is acted on. The command line exits with 128 + the signal
number (130 for SIGINT, 143 for SIGTERM).
"""

from __future__ import annotations

import contextlib
import signal
import threading


class Interrupted(KeyboardInterrupt):
    """A stop requested by a signal; ``signum`` is the signal's number."""

    def __init__(self, signum: int = signal.SIGINT):
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)


def signal_name(exc: BaseException) -> str:
    return signal.Signals(getattr(exc, "signum", signal.SIGINT)).name


def _raise(signum, frame):
    raise Interrupted(signum)


@contextlib.contextmanager
def stop_on_signals():
    """SIGINT and SIGTERM raise :class:`Interrupted` in the main thread for the ``with`` block."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, _raise) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)


@contextlib.contextmanager
def deferred_signals():
    """Block SIGINT and SIGTERM for the ``with`` block (main thread); a pending one is delivered after it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    mask = {signal.SIGINT, signal.SIGTERM}
    old = signal.pthread_sigmask(signal.SIG_BLOCK, mask)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)
