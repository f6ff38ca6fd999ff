"""Where outputs may go, and which directories hydrosim may replace (docs/reliability.md, "Output directories").

No output directory is, contains or lies inside a system directory (:data:`SYSTEM_DIRS`), is or contains a
system root (:data:`SYSTEM_ROOTS`: a directory inside one is a user's place), or touches the program's own
files (the interpreter's prefixes, the virtual environment, the directories of hydrosim's packages; the
checkout's root and its parents): :func:`refuse_protected`. Every output directory hydrosim writes holds
the marker :data:`MARKER` (a little JSON); ``--force`` replaces only a directory that holds it.
"""

from __future__ import annotations

import contextlib
import json
import os
import stat
import sys
from pathlib import Path

from hydrosim.errors import InputError

#: the system's own trees: no output is, contains or lies inside one of them
SYSTEM_DIRS = tuple(Path(p) for p in ("/etc", "/usr", "/var", "/opt", "/boot", "/srv", "/bin", "/sbin", "/lib",
                                       "/lib32", "/lib64", "/libx32", "/run", "/snap"))
#: no output is, or contains, one of these (inside them is a user's own place)
SYSTEM_ROOTS = tuple(Path(p) for p in ("/tmp", "/root", "/home", "/mnt", "/media"))
#: the file every output directory hydrosim writes holds: ``--force`` replaces only a directory that has it
MARKER = ".hydrosim-output"
_MARKER_DOC = '{"written_by": "hydrosim", "marker": 1}\n'
_held: contextlib.ExitStack | None = None  # the output directories the running command holds (command_scope)


@contextlib.contextmanager
def command_scope():
    """The scope of one command (the command line's ``main``): every claim :func:`hold` takes inside it is
    released when it ends."""
    global _held
    previous = _held
    with contextlib.ExitStack() as stack:
        _held = stack
        try:
            yield stack
        finally:
            _held = previous


def hold(claim) -> None:
    """Enter the context manager ``claim`` (an output directory's claim) for the rest of the running command
    (:func:`command_scope`); outside one it is never released before the process ends."""
    stack = _held if _held is not None else contextlib.ExitStack()
    stack.enter_context(claim)


def _own_trees() -> list[tuple[Path, str, bool]]:
    """(place, what it is, refused inside too) of the program's own files: the interpreter's prefixes (the
    virtual environment), the directories of hydrosim's packages, and the checkout's root (the directory
    holding pyproject.toml beside the package: only it and its parents, since runs/ and docs/report are
    written inside it)."""
    import controllers
    import hydrosim
    from hydrosim.bundled import models_dir, scenarios_dir

    prefixes = {sys.prefix, sys.base_prefix, sys.exec_prefix, sys.base_exec_prefix}
    trees = [(Path(p), "the Python installation (sys.prefix)", True)
             for p in prefixes | {os.path.realpath(p) for p in prefixes}]
    for mod in (hydrosim, controllers):
        trees.append((Path(mod.__file__).resolve().parent, f"the source of the package {mod.__name__}", True))
    for place, what in ((models_dir(), "hydrosim's bundled models"), (scenarios_dir(), "hydrosim's bundled scenarios")):
        trees.append((Path(place).resolve(), what, True))
    root = Path(hydrosim.__file__).resolve().parents[1]
    if (root / "pyproject.toml").is_file():
        trees.append((root, "the checkout's root (it holds pyproject.toml)", False))
    return trees


def refuse_protected(p: Path, source: str, shown: str) -> None:
    """InputError if ``p`` is, contains or lies inside a system directory or the program's own files (see
    docs/reliability.md, "Output directories")."""
    def relation(tree: Path) -> str:
        return "is" if p == tree else ("contains" if _is_within(tree, p) else "lies inside")

    for tree in SYSTEM_DIRS:
        if _is_within(p, tree) or _is_within(tree, p):
            raise InputError(source, shown, f"expected a place away from the system's directories, but it "
                                            f"{relation(tree)} {tree}")
    for tree in SYSTEM_ROOTS:
        if _is_within(tree, p):
            raise InputError(source, shown, f"expected a directory of its own, not the system directory {tree} "
                                            "or a parent of it (a directory inside it is fine)")
    for tree, what, inside in _own_trees():
        if _is_within(tree, p) or (inside and _is_within(p, tree)):
            raise InputError(source, shown, f"expected a place away from the program's own files, but it "
                                            f"{relation(tree)} {what}: {tree}")


def write_marker(directory: Path) -> None:
    """Mark ``directory`` as written by hydrosim (:data:`MARKER`): ``--force`` replaces only such a one."""
    (directory / MARKER).write_text(_MARKER_DOC, encoding="utf-8")


def written_by_hydrosim(directory: Path) -> bool:
    """Whether ``directory`` holds hydrosim's marker (:data:`MARKER`, the JSON hydrosim writes)."""
    try:  # never blocks (a FIFO of that name) and reads 4 kB at most: only a small regular file counts
        fd = os.open(directory / MARKER, os.O_RDONLY | os.O_NONBLOCK | os.O_NOFOLLOW)
        try:
            if not stat.S_ISREG(os.fstat(fd).st_mode):
                return False
            doc = json.loads(os.read(fd, 4096))
        finally:
            os.close(fd)
    except (OSError, ValueError):
        return False
    return isinstance(doc, dict) and doc.get("written_by") == "hydrosim"


def _is_within(path: Path, tree: Path) -> bool:
    return path == tree or path.is_relative_to(tree)
