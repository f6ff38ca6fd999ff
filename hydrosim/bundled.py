"""The data that ships with hydrosim: the MJCF models and the bundled scenario and sweep files.

In the repository they are the top-level folders ``models/`` and ``scenarios/``; the build maps them to the
packages ``hydrosim.models`` and ``hydrosim.scenarios`` (``[tool.setuptools.package-dir]`` in
``pyproject.toml``), so a wheel carries them inside ``hydrosim/`` and an editable install points at the
checkout. Both are found with :mod:`importlib.resources`. A source tree that is on ``sys.path`` without being
installed (``PYTHONPATH=checkout``) has no such packages: there the folders beside the ``hydrosim`` package
are used, and so they are when ``importlib`` answers with another checkout's folder (an editable install of a
second work tree), so that the code and the data always come from the same tree.

Bundled names: a scenario file ``scenarios/faults/sensor_faults.toml`` is named ``faults/sensor_faults``
(its path below ``scenarios/`` without ``.toml``; ``.toml`` may be added), or ``sensor_faults`` alone where no
other bundled file of its kind has that stem. Scenarios and sweeps (``scenarios/sweeps/``) are two kinds: a
scenario name never picks a sweep file, nor the reverse. :func:`resolve` turns a command-line argument into a
file: an existing file wins over a bundled name.
"""

from __future__ import annotations

import difflib
import importlib.resources
import os
from functools import cache
from pathlib import Path

from hydrosim.errors import InputError

SCENARIO = "scenario"
SWEEP = "sweep"
_SWEEPS_FOLDER = "sweeps"


def _data_dir(package: str, folder: str) -> Path:
    """The folder of ``package`` (``hydrosim.models``...), or ``folder`` beside this ``hydrosim`` package."""
    here = Path(__file__).resolve().parent
    beside = here.parent / folder
    try:
        root = importlib.resources.files(package)
    except ModuleNotFoundError:  # an uninstalled source tree on sys.path
        return beside
    if not isinstance(root, Path):  # e.g. a zip import: MuJoCo needs files on disk
        raise RuntimeError(f"{package} is not a folder on disk ({root!r}); install hydrosim from a wheel or source")
    root = root.resolve()
    # a wheel puts the data inside the package, an editable install leaves it beside; anything else is the
    # folder of another checkout installed in editable mode: keep the code and the data from one tree
    return root if root.parent in (here, here.parent) or not beside.is_dir() else beside


@cache
def models_dir() -> Path:
    """The folder holding the MJCF models (``arm/scene.xml``, ``mass_damper/mass_damper.xml``)."""
    return _data_dir("hydrosim.models", "models")


@cache
def scenarios_dir() -> Path:
    """The folder holding the bundled scenarios (``*.toml``, ``faults/``, ``paper/``) and sweeps (``sweeps/``)."""
    return _data_dir("hydrosim.scenarios", "scenarios")


def bundled(kind: str = SCENARIO) -> dict[str, Path]:
    """``name -> file`` of every bundled scenario (``kind="scenario"``) or sweep (``kind="sweep"``), sorted."""
    root = scenarios_dir()
    found = {}
    for path in sorted(root.rglob("*.toml")):
        rel = path.relative_to(root)
        if (rel.parts[0] == _SWEEPS_FOLDER) == (kind == SWEEP):
            found[rel.with_suffix("").as_posix()] = path
    return found


def lookup(name: str, kind: str = SCENARIO) -> Path | None:
    """The bundled file called ``name`` (full name or unique stem, ``.toml`` optional), else None.

    A stem shared by several bundled files is an :class:`InputError` listing them.
    """
    files = bundled(kind)
    key = name.removesuffix(".toml").replace("\\", "/")
    if key in files:
        return files[key]
    if kind == SWEEP and f"{_SWEEPS_FOLDER}/{key}" in files:
        return files[f"{_SWEEPS_FOLDER}/{key}"]
    same_stem = [n for n in files if n.rpartition("/")[2] == key]
    if len(same_stem) > 1:
        raise InputError(name, "", f"ambiguous bundled {kind} name: give one of {', '.join(same_stem)}")
    return files[same_stem[0]] if same_stem else None


def resolve(arg: str | Path, kind: str = SCENARIO) -> Path:
    """The file a command-line ``arg`` names: an existing file as it is, else a bundled name.

    Neither is an :class:`InputError` (exit 2) with the close matches among the bundled names.
    """
    path = Path(arg)
    if path.is_file():
        return path
    try:
        exists = os.path.lexists(path)
    except (OSError, ValueError):
        exists = False
    if exists:  # a directory, FIFO, socket or device: never read (hydrosim.core.validate.read_toml)
        raise InputError(str(arg), "", "expected a regular file (not a directory, FIFO or device)")
    found = lookup(str(arg), kind)
    if found is not None:
        return found
    names = list(bundled(kind))
    key = str(arg).removesuffix(".toml").replace("\\", "/")
    stems = {n.rpartition("/")[2]: n for n in names}
    lower = {n.lower(): n for n in names}
    close = [lower[c] for c in difflib.get_close_matches(key.lower(), list(lower), n=4, cutoff=0.6)]
    lower_stems = {s.lower(): s for s in stems}
    for stem in difflib.get_close_matches(key.rpartition("/")[2].lower(), list(lower_stems), n=4, cutoff=0.6):
        if stems[lower_stems[stem]] not in close:
            close.append(stems[lower_stems[stem]])
    hint = f"close matches: {', '.join(close[:5])}; " if close else ""
    raise InputError(str(arg), "", f"file not found, nor a bundled {kind} of that name ({hint}"
                                   f"`hydrosim list` shows them)")


def description(path: Path) -> str:
    """The ``description`` of a scenario or sweep file, or '' (for listings; never raises)."""
    import tomllib

    try:
        value = tomllib.loads(path.read_text(encoding="utf-8")).get("description", "")
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return ""
    return value if isinstance(value, str) else ""
