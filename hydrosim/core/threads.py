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
