"""The one switch between compiled and plain Python code, and where compiled code is cached.

Every numerical core of the project (the laws of :mod:`controllers.kernels`, the valve-cylinder step of
:mod:`hydrosim.core.hydraulics`, the sample pipeline of :mod:`hydrosim.core.pipeline`) is a plain Python function
written in the subset numba compiles, decorated with :func:`jit`. With numba installed (a dependency of the
package) and ``HYDROSIM_NO_JIT`` unset, :func:`jit` returns ``numba.njit`` of the function; otherwise the
function itself. Either way the same code runs (IEEE arithmetic in the same order, no fastmath), so both give
the same numbers; ``tests/test_pipeline.py`` checks it for every bundled scenario.

No stale compiled code, and no needless compile (docs/design.md, "Compiled code and its cache"). numba's own
on-disk cache checks only the time stamp of the file that holds a function, not the files of the functions it
calls: a changed law once left a compiled loop calling the old dispatcher. So each *compiled unit* (a module
that defines compiled functions) gets a cache directory named after a hash of the sources it is built from:
its own file and, transitively, every module of the project it imports by name (read from the source with
:mod:`ast`, never by importing). An edit to a kernel gives its unit and every unit that imports it a new
directory (they compile afresh); an edit to the command line, the studies or the docs changes no unit's hash.

The cache is hydrosim's own: each directory it makes holds a marker file (:data:`MARKER`), and pruning (the
newest :data:`KEEP` directories of a unit are kept) deletes only marked directories, never a folder of the
user's that happens to sit in ``$HYDROSIM_CACHE_DIR``. A truncated or garbage cache file is found when the
directory is opened (every index and data file must unpickle), discarded with one warning, and recompiled.
The location is ``$HYDROSIM_CACHE_DIR`` or ``$XDG_CACHE_HOME/hydrosim`` (default ``~/.cache/hydrosim``);
where it cannot be written, nothing is cached (each process compiles).
"""

from __future__ import annotations

import ast
import hashlib
import json
import os
import pickle
import shutil
import warnings
from functools import cache
from pathlib import Path

_ROOT = Path(__file__).resolve().parent.parent
_PACKAGES = ("controllers", "hydrosim")
#: how many cache directories of one compiled unit are kept (the newest)
KEEP = 4
#: the file that marks a directory as hydrosim's own compiled-code cache (pruning deletes nothing else)
MARKER = ".hydrosim-cache"


def _module_file(name: str) -> Path | None:
    """The source file of the project module ``name`` (a module or a package's ``__init__``), if it is one."""
    if name.split(".")[0] not in _PACKAGES:
        return None
    base = _ROOT.joinpath(*name.split("."))
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


def _parse_imports(module: str, source: bytes, filename: str) -> set[str]:
    """The project modules that ``module`` imports by name, anywhere in its ``source``."""
    is_package = filename.endswith("__init__.py")
    package = module if is_package else module.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(source, filename)):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                stem = ".".join(parts[: len(parts) - node.level + 1])
                base = f"{stem}.{node.module}" if node.module else stem
            else:
                base = node.module or ""
            # ``from pkg import name``: the submodule pkg.name where it is one, else pkg itself
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                found.add(sub if _module_file(sub) is not None else base)
    return {name for name in found if _module_file(name) is not None}


_IMPORTS_FILE = "imports.json"  # in the cache root: a module's imports by the hash of its source (parsed once)
_imports_memo: dict[str, list[str]] | None = None
_imports_dirty = False


def _imports(module: str, path: Path) -> set[str]:
    """:func:`_parse_imports` of ``module``'s file, remembered (in the cache root) by the hash of its bytes."""
    global _imports_memo, _imports_dirty
    if _imports_memo is None:
        try:
            _imports_memo = dict(json.loads((cache_root() / _IMPORTS_FILE).read_text()))
        except (OSError, ValueError, TypeError):
            _imports_memo = {}
    source = path.read_bytes()
    key = f"{module}:{hashlib.sha256(source).hexdigest()}"
    if key not in _imports_memo:
        _imports_memo[key] = sorted(_parse_imports(module, source, str(path)))
        _imports_dirty = True
    return set(_imports_memo[key])


def _save_imports() -> None:
    """Keep what :func:`_imports` parsed for the next process (best effort; only this process's keys)."""
    global _imports_dirty
    if not _imports_dirty or _imports_memo is None:
        return
    try:
        root = cache_root()
        root.mkdir(parents=True, exist_ok=True)
        tmp = root / f".{_IMPORTS_FILE}.{os.getpid()}.tmp"
        tmp.write_text(json.dumps(_imports_memo))
        os.replace(tmp, root / _IMPORTS_FILE)
        _imports_dirty = False
    except OSError:
        pass


@cache
def unit_sources(module: str) -> tuple[str, ...]:
    """The project modules a compiled unit is built from: ``module`` and what it imports, transitively."""
    seen: set[str] = set()
    todo = [module]
    while todo:
        name = todo.pop()
        path = _module_file(name)
        if name in seen or path is None:
            continue
        seen.add(name)
        todo.extend(_imports(name, path) - seen)
    _save_imports()
    return tuple(sorted(seen))


@cache
def unit_hash(module: str) -> str:
    """A hash of the sources the compiled unit ``module`` is built from (names and bytes)."""
    h = hashlib.sha256()
    for name in unit_sources(module):
        h.update(name.encode() + b"\0")
        h.update(_module_file(name).read_bytes())
    return h.hexdigest()[:16]


def cache_root() -> Path:
    """The directory that holds the compiled-code caches (one sub-directory per unit and source hash)."""
    given = os.environ.get("HYDROSIM_CACHE_DIR")
    if given:
        return Path(given)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "hydrosim"


def _discard_corrupt(target: Path) -> None:
    """Delete the cache files of ``target`` if any of them does not unpickle (truncated, garbage), with a warning.

    numba reads an index (``.nbi``: its version, then the pickled stamp and overloads) and data files
    (``.nbc``: a pickle each) and lets an unpickling error through as a traceback at the first compiled call,
    every run, until the file is removed by hand. A file is read back once: its size and modification time are
    then kept in ``.checked.json`` beside it, and a file that still has them is not read again.
    """
    record = target / ".checked.json"
    try:
        checked = json.loads(record.read_text())
    except (OSError, ValueError):
        checked = {}
    seen, bad = {}, None
    for path in sorted(target.rglob("*.nb[ic]")):
        st = path.stat()
        key, stamp = str(path.relative_to(target)), [st.st_size, st.st_mtime_ns]
        if checked.get(key) != stamp:
            try:
                with open(path, "rb") as f:
                    if path.suffix == ".nbi":
                        pickle.load(f)
                    pickle.loads(f.read())
            except Exception:  # noqa: BLE001 - any failure to read back means the entry cannot be used
                bad = path
                break
        seen[key] = stamp
    if bad is None:
        if seen != checked:
            try:
                record.write_text(json.dumps(seen))
            except OSError:
                pass
        return
    for path in target.rglob("*.nb[ic]"):
        path.unlink(missing_ok=True)
    record.unlink(missing_ok=True)
    warnings.warn(f"hydrosim: the compiled-code cache file {bad} could not be read (truncated or corrupt); "
                  f"it was discarded and the code is compiled again", RuntimeWarning, stacklevel=3)


def _prune(root: Path, prefix: str, keep: Path) -> None:
    """Delete all but the newest :data:`KEEP` marked directories ``root/prefix*`` (never an unmarked one)."""
    try:
        mine = [p for p in root.glob(f"{prefix}*") if p.is_dir() and p != keep and (p / MARKER).is_file()]
        mine.sort(key=lambda p: (p / MARKER).stat().st_mtime)
    except OSError:
        return
    for p in mine[: max(0, len(mine) - (KEEP - 1))]:
        shutil.rmtree(p, ignore_errors=True)


_opened: dict[str, str | None] = {}


def cache_dir(module: str) -> str | None:
    """The cache directory of the compiled unit ``module`` (made, marked, checked, pruned), or None if unwritable."""
    if module in _opened:
        return _opened[module]
    import numba as _n

    prefix = f"numba-{_n.__version__}-{module}-"
    root = cache_root()
    target = root / f"{prefix}{unit_hash(module)}"
    try:
        target.mkdir(parents=True, exist_ok=True)
        (target / MARKER).write_text(f"hydrosim compiled-code cache of {module}\n")
        _discard_corrupt(target)
    except OSError:
        _opened[module] = None
        return None
    _prune(root, prefix, target)
    _opened[module] = str(target)
    return str(target)


def is_cached(module: str) -> bool:
    """Whether the compiled unit ``module`` has a cache entry (its first use loads it rather than compiling).

    The unit's directory is named after the hash of its sources, so an entry there was compiled from these
    sources. (numba keeps an entry only while its own stamp of the function's file matches: a hash of the file
    in numba 0.68, its modification time in older versions, where a fresh checkout compiles once unannounced.)
    """
    try:
        import numba as _n

        target = cache_root() / f"numba-{_n.__version__}-{module}-{unit_hash(module)}"
        return any(target.rglob("*.nbi"))
    except OSError:
        return False


def _numba_wanted() -> bool:
    """numba is installed and ``HYDROSIM_NO_JIT`` is unset (found without importing it: that costs ~0.3 s)."""
    import importlib.util

    return not os.environ.get("HYDROSIM_NO_JIT") and importlib.util.find_spec("numba") is not None


#: whether compiled code runs (numba installed, ``HYDROSIM_NO_JIT`` unset); numba itself is imported on first use
JIT = _numba_wanted()
_pending: list = []  # functions marked jitable before numba was imported


def _numba():
    """The numba module, imported on first use (then the functions marked :func:`jitable` so far are registered)."""
    import numba
    from numba.extending import register_jitable

    while _pending:
        fn, options = _pending.pop(0)
        register_jitable(**options)(fn) if options else register_jitable(fn)
    return numba


def njit(fn, *args, module: str | None = None, **options):
    """``numba.njit(*args, **options)(fn)``, cached in the directory of ``fn``'s compiled unit (numba must be on).

    numba reads its cache directory when a function is decorated, so the unit's directory is set just before.
    """
    numba = _numba()
    target = cache_dir(module or fn.__module__)
    previous = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = target or ""
    try:
        return numba.njit(*args, cache=target is not None, **options)(fn)
    finally:
        numba.config.CACHE_DIR = previous


def jit(fn):
    """``numba.njit`` of ``fn`` (cached, see the module docstring) when numba is on, else ``fn`` itself."""
    if not JIT:
        return fn
    return njit(fn)


def jitable(fn=None, *, inline: bool = False):
    """Mark ``fn`` as callable from compiled code (numba's ``register_jitable``); it stays a Python function.

    Registered when numba is first imported (always before anything is compiled), so that importing a module of
    such functions does not import the compiler. ``inline=True`` (as ``@jitable(inline=True)`` or
    ``jitable(fn, inline=True)``): numba inlines it into its callers (``inline="always"``), for small dispatch
    functions on a hot path (the same operations, so the same numbers).
    """
    if fn is None:
        return lambda f: jitable(f, inline=inline)
    if JIT:
        import sys

        options = {"inline": "always"} if inline else {}
        if "numba" in sys.modules:
            from numba.extending import register_jitable

            _numba()
            register_jitable(**options)(fn) if options else register_jitable(fn)
        else:
            _pending.append((fn, options))
    return fn
