"""The executors a sweep's cases run on: the default process pool (forkserver, warm workers that ignore
Ctrl-C) or dask.distributed (a LocalCluster, or a running scheduler), and the checks of those options.

The forkserver preloads this package (so :func:`hydrosim.studies.sweep.case.run_case`, the function submitted,
is imported once) and :mod:`hydrosim.warmup`.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
from collections.abc import Iterator
from concurrent.futures import Executor, ProcessPoolExecutor
from multiprocessing import forkserver
from typing import Any

from hydrosim.children import child_init, child_start
from hydrosim.errors import InputError


def _worker_init() -> None:
    # Ctrl-C is the parent's to act on (it cancels the pending cases and lets the running ones finish);
    # SIGTERM ends a worker; a worker ends when the forkserver (and so the parent) dies.
    child_init()


def check_options(workers, scheduler, dask_local, executor) -> None:
    if scheduler is not None and dask_local is not None:
        raise InputError("--scheduler", "", "give --scheduler or --dask-local, not both")
    if workers is not None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise InputError("--workers", "", f"expected a whole number >= 1, got {workers!r}")
        if scheduler is not None or dask_local is not None:
            raise InputError("--workers", "", "sets the process pool's size; with dask the cluster has its workers")
    if dask_local is not None and (isinstance(dask_local, bool) or not isinstance(dask_local, int) or dask_local < 1):
        raise InputError("--dask-local", "", f"expected a whole number of workers >= 1, got {dask_local!r}")
    if scheduler is not None and (not isinstance(scheduler, str) or not scheduler):
        raise InputError("--scheduler", "", "expected a scheduler address, e.g. tcp://127.0.0.1:8786")
    if executor is not None and (workers, scheduler, dask_local) != (None, None, None):
        raise InputError("executor", "", "give an executor or workers/scheduler/dask_local, not both")


def default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def process_pool(workers: int) -> ProcessPoolExecutor:
    """The default executor: ``workers`` processes forked from a forkserver that has hydrosim and MuJoCo
    imported and the compiled kernels loaded (:mod:`hydrosim.warmup`: cheap to start and warm, no threads
    inherited), each ignoring SIGINT (the parent handles Ctrl-C) and ended by SIGTERM.

    The forkserver is started here (in the calling thread, which it outlives only as long as the process
    does: it is ended when this process dies, see :mod:`hydrosim.forkserver_preload`), and so are the
    workers (:class:`_Pool`), both inside :func:`hydrosim.children.child_start`: they import nothing from
    the current directory."""
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["hydrosim.forkserver_preload", "hydrosim.studies.sweep", "hydrosim.warmup"])
    with child_start():
        forkserver.ensure_running()
    return _Pool(max_workers=workers, mp_context=ctx, initializer=_worker_init)


class _Pool(ProcessPoolExecutor):
    """A process pool whose worker processes are started inside :func:`hydrosim.children.child_start`."""

    def _spawn_process(self):  # every worker start goes through here (Python 3.11+)
        with child_start():
            super()._spawn_process()


@contextlib.contextmanager
def open_executor(workers, scheduler, dask_local, given, n_cases) -> Iterator[tuple[Executor, str, Any]]:
    """Yields (executor, description, cancel): ``cancel()`` drops the pending cases."""
    if given is not None:
        yield given, type(given).__name__, lambda: None
        return
    if scheduler is None and dask_local is None:
        n = min(workers or default_workers(), n_cases)
        ex = process_pool(n)
        try:  # on Ctrl-C the pending cases are cancelled by the shutdown, the running ones finish
            yield ex, f"{n} process-pool worker{'s' if n > 1 else ''}", lambda: None
        finally:
            ex.shutdown(wait=True, cancel_futures=True)
        return
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise InputError("--dask-local" if dask_local is not None else "--scheduler", "",
                         "dask.distributed is not installed: pip install 'hydrosim[dask]'") from None
    cluster = None
    if dask_local is not None:
        with child_start():  # the workers are spawned: nothing imported from the current directory
            cluster = LocalCluster(n_workers=dask_local, threads_per_worker=1, processes=True, dashboard_address=None,
                                   preload=["hydrosim.children"])
        client = Client(cluster)
        what = f"a dask LocalCluster of {dask_local} worker{'s' if dask_local > 1 else ''}"
    else:
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError("--scheduler", scheduler, f"cannot connect: {type(exc).__name__}: {exc}") from None
        what = f"dask scheduler {scheduler}"
    ex = client.get_executor(pure=False)
    try:
        yield ex, what, lambda: ex.shutdown(wait=False)
    finally:
        with contextlib.suppress(Exception):
            ex.shutdown(wait=False)
        client.close()
        if cluster is not None:
            cluster.close()
