"""MuJoCo's shared library, and its stage-timer callback switched off while the compiled loop runs.

The Python bindings of MuJoCo (4.2) install a C timer callback, the global ``mjcb_time`` of their
``libmujoco``, although ``mujoco.get_mjcb_time()`` reports None. MuJoCo calls it twice per stage of every
step to fill ``MjData.timer``; on the arm it costs 1.3-1.8x a bare ``mj_step`` (docs/performance.md). The
sample pipeline reads no timer, so :func:`timer_off` sets ``mjcb_time`` to NULL for as long as a run's
compiled loop runs and puts back what was there after (also on an error or a Ctrl-C), so the user's own
MuJoCo use keeps its timers. Nothing else changes: every trace is bit-identical with the timer on or off
(tests/test_batch.py checks it).

:func:`timer_off` nests and may be entered from several threads at once (a batch's worker threads): the
first entry saves and clears the pointer, the last exit restores it.
"""

from __future__ import annotations

import ctypes
import os
import sys
import threading
from pathlib import Path

import mujoco

#: HYDROSIM_MUJOCO_TIMER=1 leaves MuJoCo's timer callback alone (to compare, or to read MjData.timer of a run)
KEEP_ENV = "HYDROSIM_MUJOCO_TIMER"


def mujoco_library() -> str:
    """The path of the shared library the mujoco bindings use (the one process-wide copy)."""
    here = Path(mujoco.__file__).parent
    names = {"linux": "libmujoco.so*", "darwin": "libmujoco*.dylib", "win32": "mujoco*.dll"}
    pattern = names.get(sys.platform, "libmujoco.so*")
    found = sorted(here.glob(pattern))
    if not found:
        raise ImportError(f"MuJoCo's shared library ({pattern}) not found in {here}")
    return str(found[0])


def _timer_slot() -> ctypes.c_void_p | None:
    try:
        return ctypes.c_void_p.in_dll(ctypes.CDLL(mujoco_library()), "mjcb_time")
    except (OSError, ValueError, ImportError):  # not exported by this build: nothing to switch
        return None


_SLOT = _timer_slot()
_LOCK = threading.Lock()
_depth = 0
_saved: int | None = None


def timer_callback() -> int | None:
    """The address in MuJoCo's ``mjcb_time`` now (None: NULL, or the symbol is not there)."""
    return None if _SLOT is None else _SLOT.value


class _TimerOff:
    """The context of :func:`timer_off` (a class, not a generator: the step API enters it once per call, and a
    generator's context costs a few microseconds there; with ``keep`` given, whether it clears the pointer is
    decided once, here)."""

    __slots__ = ("cleared", "keep")

    def __init__(self, keep: bool | None = None):
        self.keep = keep
        self.cleared = None if keep is None else _SLOT is not None and not keep

    def __enter__(self) -> None:
        global _depth, _saved
        if self.keep is None:
            self.cleared = _SLOT is not None and not os.environ.get(KEEP_ENV)
        if self.cleared:
            with _LOCK:
                if _depth == 0:
                    _saved = _SLOT.value
                    _SLOT.value = None
                _depth += 1

    def __exit__(self, kind, value, tb) -> None:
        global _depth, _saved
        if self.cleared:
            with _LOCK:
                _depth -= 1
                if _depth == 0:
                    _SLOT.value = _saved
                    _saved = None


def timer_off(keep: bool | None = None) -> _TimerOff:
    """``mjcb_time`` is NULL inside (unless $HYDROSIM_MUJOCO_TIMER is set), restored on the way out. ``keep``:
    the caller read $HYDROSIM_MUJOCO_TIMER already (:func:`keep_timer`; the step API at ``reset``, as reading the
    environment costs a few microseconds a step); the context may then be entered again and again, never
    nested in itself."""
    return _TimerOff(keep)


def keep_timer() -> bool:
    """Whether $HYDROSIM_MUJOCO_TIMER asks to leave MuJoCo's timer callback alone."""
    return bool(os.environ.get(KEEP_ENV))
