"""The one switch between compiled and plain Python code, and where compiled code is cached.

Every numerical core of the project (the laws of :mod:`controllers.kernels`, the valve-cylinder step of
:mod:`hydrosim.core.hydraulics`, the sample pipeline of :mod:`hydrosim.core.pipeline`) is a plain Python function
written in the subset numba compiles, decorated with :func:`jit`. With numba installed (the ``fast`` extra)
and ``HYDROSIM_NO_JIT`` unset, :func:`jit` returns ``numba.njit`` of the function; otherwise the function
itself. Either way the same code runs (IEEE arithmetic in the same order, no fastmath), so both give the
same numbers; ``tests/test_pipeline.py`` checks it for every bundled scenario.

No stale compiled code. numba's own on-disk cache checks only the time stamp of the file that holds a
function, not the files of the functions it calls: a changed law left a compiled loop calling the old
dispatcher. So the cache lives in a directory named after a hash of every source file of the two
packages (``controllers`` and ``hydrosim``) and of numba's version: any edit of any source gives a new
directory, and the next run compiles afresh. Older directories are removed (the newest few are kept).
The location is ``$HYDROSIM_CACHE_DIR`` or ``$XDG_CACHE_HOME/hydrosim`` (default ``~/.cache/hydrosim``);
where it cannot be written, nothing is cached (each process compiles).
"""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path

_ROOT = Path(__file__).resolve().parent.parent
_PACKAGES = ("controllers", "hydrosim")
_KEEP = 4


def _source_hash() -> str:
    h = hashlib.sha256()
    for pkg in _PACKAGES:
        for path in sorted((_ROOT / pkg).rglob("*.py")):
            h.update(str(path.relative_to(_ROOT)).encode())
            h.update(path.read_bytes())
    return h.hexdigest()[:16]


def cache_root() -> Path:
    """The directory that holds the compiled-code caches (one sub-directory per source hash)."""
    given = os.environ.get("HYDROSIM_CACHE_DIR")
    if given:
        return Path(given)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "hydrosim"


def _set_cache_dir(numba) -> str | None:
    import numba as _n

    key = f"numba-{_n.__version__}-{_source_hash()}"
    root = cache_root()
    target = root / key
    try:
        target.mkdir(parents=True, exist_ok=True)
        probe = target / ".writable"
        probe.touch()
    except OSError:
        return None
    old = sorted((p for p in root.glob("numba-*") if p.is_dir() and p != target), key=lambda p: p.stat().st_mtime)
    for p in old[: max(0, len(old) - (_KEEP - 1))]:
        shutil.rmtree(p, ignore_errors=True)
    numba.config.CACHE_DIR = str(target)
    return str(target)


JIT = False
CACHE_DIR: str | None = None
try:  # numba is optional: without it the same functions run as Python
    if os.environ.get("HYDROSIM_NO_JIT"):
        raise ImportError("HYDROSIM_NO_JIT is set")
    import numba

    CACHE_DIR = _set_cache_dir(numba)
    JIT = True
except ImportError:
    numba = None


def jit(fn):
    """``numba.njit`` of ``fn`` (cached, see the module docstring) when numba is on, else ``fn`` itself."""
    if not JIT:
        return fn
    return numba.njit(cache=CACHE_DIR is not None)(fn)


def jitable(fn):
    """Mark ``fn`` as callable from compiled code (numba's ``register_jitable``); it stays a Python function."""
    if JIT:
        from numba.extending import register_jitable

        register_jitable(fn)
    return fn
