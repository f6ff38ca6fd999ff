"""Python child processes of ours (the sweep's forkserver and pool workers, a dask LocalCluster's workers):
what they import, their signals, and their end when the parent dies.

- Imports: a child never imports from the current directory nor from anything the user did not put on
  the path. :func:`child_start` is the block in which we start children: ``PYTHONSAFEPATH=1`` in the
  environment (``python -c ...`` then puts no ``''`` first on ``sys.path``) and the ``sys.path`` that
  multiprocessing hands them is :func:`child_sys_path` (no ``''``, no current directory unless PYTHONPATH
  names it, the directory hydrosim is imported from after the standard library).
- Signals: a child inherits the command line's blocked stop signals (:mod:`hydrosim.interrupts`);
  :func:`child_init` unblocks them (SIGTERM and SIGHUP at their default action, SIGINT ignored: Ctrl-C is
  the parent's to act on).
- The parent's death: :func:`die_with_parent` (Linux: ``prctl(PR_SET_PDEATHSIG, SIGKILL)``, then the
  parent's pid checked, in case it died before; elsewhere a thread that watches ``os.getppid()``).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

#: the directory the ``hydrosim`` package is imported from
PACKAGE_DIR = str(Path(__file__).resolve().parent.parent)
#: set in the environment of the children started in :func:`child_start`: the pid of the process that
#: started them
PARENT_PID_ENV = "HYDROSIM_PARENT_PID"
_PR_SET_PDEATHSIG = 1
_LOCK = threading.RLock()


def _real(entry: str, cwd: str) -> str:
    return os.path.realpath(os.path.join(cwd, entry))


def _is_stdlib(real: str) -> bool:
    std = os.path.realpath(os.path.dirname(os.__file__))
    zipped = os.path.realpath(os.path.join(sys.base_prefix, "lib", "python{}{}.zip".format(*sys.version_info[:2])))
    return real in (std, zipped) or real.startswith(std + os.sep)  # lib-dynload is inside


def child_sys_path(path: list[str] | None = None, cwd: str | None = None, pythonpath: str | None = None) -> list[str]:
    """The ``sys.path`` for a child process: ``path`` (default ``sys.path``) without ``''`` and without the
    current directory ``cwd`` (and what resolves to it), unless PYTHONPATH (``pythonpath``, default the
    environment's) names it; entries made absolute; the directory hydrosim is imported from kept, after the
    standard library (inserted there if it was dropped, moved there if it came before it)."""
    cwd = os.getcwd() if cwd is None else cwd
    real_cwd = os.path.realpath(cwd)
    env = os.environ.get("PYTHONPATH", "") if pythonpath is None else pythonpath
    explicit = {_real(p, cwd) for p in env.split(os.pathsep) if p}
    package = os.path.realpath(PACKAGE_DIR)
    out: list[str] = []
    seen: set[str] = set()
    for entry in sys.path if path is None else path:
        if not isinstance(entry, str):
            continue
        if entry and not os.path.isabs(entry) and not os.path.exists(os.path.join(cwd, entry)):
            out.append(entry)  # not a path: a marker of an import hook (an editable install's finder)
            continue
        real = _real(entry, cwd) if entry else real_cwd
        if real in seen or real == package:
            continue
        if not entry or (real == real_cwd and real not in explicit):
            continue
        seen.add(real)
        out.append(entry if os.path.isabs(entry) else os.path.normpath(os.path.join(cwd, entry)))
    last_std = max((i for i, e in enumerate(out) if _is_stdlib(os.path.realpath(e))), default=len(out) - 1)
    out.insert(last_std + 1, PACKAGE_DIR)
    return out


def child_environ() -> dict[str, str]:
    """The environment for a child process: ours, with ``PYTHONSAFEPATH=1`` and our pid."""
    return {**os.environ, "PYTHONSAFEPATH": "1", PARENT_PID_ENV: str(os.getpid())}


@contextlib.contextmanager
def child_start() -> Iterator[None]:
    """A block that starts child processes (multiprocessing, dask): for its duration ``os.environ`` is
    :func:`child_environ` and ``sys.path`` is :func:`child_sys_path` (both restored afterwards). Blocks of
    different threads run one at a time."""
    with _LOCK:
        saved_env = {k: os.environ.get(k) for k in ("PYTHONSAFEPATH", PARENT_PID_ENV)}
        saved_path = list(sys.path)
        try:
            os.environ.update({k: v for k, v in child_environ().items() if k in saved_env})
            sys.path[:] = child_sys_path(saved_path)
            yield
        finally:
            sys.path[:] = saved_path
            for k, v in saved_env.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v


def die_with_parent(parent_pid: int | None = None) -> str:
    """End this process (SIGKILL) when its parent dies; ``parent_pid`` (default the current parent) is
    checked after the request, so that a parent that died before is noticed too. Returns how: "prctl"
    (Linux) or "thread" (a daemon thread that polls ``os.getppid()`` every 0.5 s)."""
    parent_pid = os.getppid() if parent_pid is None else parent_pid
    how = "thread"
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            if libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0:
                how = "prctl"
        except (OSError, AttributeError):  # pragma: no cover - no libc prctl
            pass
    if os.getppid() != parent_pid:  # the parent died before the request: we were reparented
        os.kill(os.getpid(), signal.SIGKILL)
    if how == "thread":  # pragma: no cover - not Linux

        def watch():
            while os.getppid() == parent_pid:
                time.sleep(0.5)
            os.kill(os.getpid(), signal.SIGKILL)

        threading.Thread(target=watch, name="hydrosim-parent-watch", daemon=True).start()
    return how


def child_signals() -> None:
    """The stop signals unblocked (they arrive blocked from the command line), SIGTERM and SIGHUP at their
    default action, SIGINT ignored (the parent acts on Ctrl-C)."""
    from hydrosim.interrupts import child_signal_defaults

    child_signal_defaults()
    signal.signal(signal.SIGINT, signal.SIG_IGN)


#: the pid of the forkserver (set by :func:`forkserver_started` in it; inherited by the workers it forks)
FORKSERVER_PID: int | None = None


def forkserver_started() -> None:
    """In the sweep's forkserver (imported first by its preload, :mod:`hydrosim.forkserver_preload`):
    signals as :func:`child_signals`, ended when the process that started it dies."""
    global FORKSERVER_PID
    FORKSERVER_PID = os.getpid()
    child_signals()
    parent = os.environ.get(PARENT_PID_ENV)
    die_with_parent(int(parent) if parent and parent.isdigit() else None)


def child_init() -> None:
    """In a worker process (the process pool's initializer): :func:`child_signals`, ended when its parent
    (the forkserver, or the process that started it) dies."""
    child_signals()
    die_with_parent(FORKSERVER_PID if FORKSERVER_PID is not None and FORKSERVER_PID != os.getpid() else None)


def dask_setup(worker=None) -> None:
    """dask's preload hook (a LocalCluster's workers, ``preload=["hydrosim.children"]``): the stop signals
    unblocked; dask itself ends a worker whose nanny is gone."""
    from hydrosim.interrupts import child_signal_defaults

    child_signal_defaults()
