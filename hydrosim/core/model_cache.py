"""The compiled-model cache: a scenario's MuJoCo model is compiled once per process, then copied per run.

``MjSpec.compile`` of the arm is 20-24 ms of CPU, most of a short run's set-up (docs/performance.md). What a
compiled model depends on is small and known: the plant's model files (their contents), the plant's
parameters, the physics step, the integrator and what each joint's actuator adds to the spec
(:meth:`hydrosim.core.actuators.Actuator.model_key`). :func:`model_key` is that tuple; :func:`build_model`
compiles on the first call for a key and keeps the compiled model, and every call returns a copy of it
(``copy.copy`` of an ``MjModel``: a new, independent model; a run's plant faults change their own copy only).
A copy and a compile give the same model bit for bit (tests/test_batch.py checks the traces).

What is computed from a compiled model alone (the geometry a trace carries) is kept beside it
(:func:`derived`). The cache holds the last :data:`SIZE` keys; :func:`clear` empties it. A model file's
contents are hashed once per (path, modification time, size); its folder is listed again only when the folder's
stat changes (:func:`_files_hash`).
"""

from __future__ import annotations

import copy
import hashlib
import os
import threading
import time
import weakref
from collections import OrderedDict
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import mujoco

if TYPE_CHECKING:
    from hydrosim.core.scenario import Scenario

SIZE = 32
_INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}
_LOCK = threading.Lock()
_models: OrderedDict[tuple, mujoco.MjModel] = OrderedDict()
_file_hashes: dict[tuple, str] = {}  # (path, mtime_ns, size) -> the file's sha256
_folders: dict[str, tuple] = {}  # folder -> (its stat stamp, its MJCF files' (name, path), sorted)
_combined: dict[tuple, str] = {}  # the files' stamps -> _files_hash
_derived: dict[tuple, Any] = {}
_of_model: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # a shared model -> {name: derived}
_MISSING = object()
_SETTLED_NS = 2_000_000_000  # a folder's listing is kept once the folder is this old (its stamp is then exact)
stats = {"compiled": 0, "copied": 0}


def _stamps(names: tuple) -> tuple:
    """(path, modification time, size) of each listed file (FileNotFoundError if one is gone)."""
    out = []
    for _name, path in names:
        fst = os.stat(path)
        out.append((path, fst.st_mtime_ns, fst.st_size))
    return tuple(out)


def _files_hash(xml: Path) -> str:
    """sha256 of the model file and the other MJCF files of its folder (what it may include), by content.

    Kept per process without rereading: the folder's list of MJCF files is scanned again only when the folder's
    own stat changes (its modification time or inode: a file added, removed or renamed there, an editor's save
    by rename; a folder changed less than 2 s before is listed every call, as its stamp may not show a change
    made in the same tick of the file system's clock), each file is stat'ed every call and rehashed only when
    its (modification time, size) changes, and the combined digest is kept per tuple of those stamps. So an edit
    in place, a new include and a removed file are all seen, at the cost of one stat per file and one of the
    folder (docs/design.md, "The compiled-model cache")."""
    folder = os.path.dirname(os.fspath(xml))
    st = os.stat(folder)
    stamp = (st.st_mtime_ns, st.st_ino, st.st_dev)
    listing = _folders.get(folder)
    try:
        if listing is None or listing[0] != stamp:
            raise FileNotFoundError
        stamps = _stamps(listing[1])
    except FileNotFoundError:  # not listed yet, changed, or a listed file is gone (its folder changed)
        with os.scandir(folder) as entries:
            names = tuple(sorted((e.name, e.path) for e in entries if e.name.endswith(".xml") and e.is_file()))
        stamps = _stamps(names)
        # a listing is trusted again only if the folder had not changed for _SETTLED_NS when it was made: a file
        # added in the same tick of the file system's clock as the listing leaves the folder's stamp unchanged
        if time.time_ns() - st.st_mtime_ns > _SETTLED_NS:
            _folders[folder] = listing = (stamp, names)
        else:
            _folders.pop(folder, None)
            listing = (stamp, names)
    combined = _combined.get(stamps)
    if combined is not None:
        return combined
    h = hashlib.sha256()
    for (name, path), file_stamp in zip(listing[1], stamps, strict=True):
        digest = _file_hashes.get(file_stamp)
        if digest is None:
            digest = _file_hashes[file_stamp] = hashlib.sha256(Path(path).read_bytes()).hexdigest()
        h.update(name.encode())
        h.update(digest.encode())
    combined = _combined[stamps] = h.hexdigest()
    return combined


def model_key(scenario: Scenario) -> tuple:
    """What determines the scenario's compiled model (hashable)."""
    plant = scenario.plant
    params = tuple(sorted((k, tuple(v) if isinstance(v, (list, tuple)) else v)
                          for k, v in scenario.plant_params.items()))
    return (plant.name, str(plant.xml), _files_hash(plant.xml), params, float(scenario.physics_dt),
            scenario.integrator, tuple(j.actuator.model_key() for j in scenario.joints))


def compile_model(scenario: Scenario) -> mujoco.MjModel:
    """Compile the scenario's plant with its actuators, physics step and integrator (no cache)."""
    spec = scenario.plant.build_spec(dict(scenario.plant_params))
    spec.option.timestep = scenario.physics_dt
    spec.option.integrator = _INTEGRATORS[scenario.integrator]
    for joint in scenario.joints:
        joint.actuator.add_to_spec(spec)
    return spec.compile()


def build_model(scenario: Scenario) -> mujoco.MjModel:
    """A model of its own for a run of ``scenario``: a copy of the cached compiled model (compiled on a miss)."""
    key = model_key(scenario)
    with _LOCK:
        model = _models.get(key)
        if model is not None:
            _models.move_to_end(key)
    if model is None:
        model = compile_model(scenario)
        with _LOCK:
            _models[key] = model
            stats["compiled"] += 1
            while len(_models) > SIZE:
                _models.popitem(last=False)
    with _LOCK:
        stats["copied"] += 1
    return copy.copy(model)


def derived(scenario: Scenario, name: str, compute: Callable[[mujoco.MjModel], Any]) -> Any:
    """``compute(model)`` of the scenario's compiled model, computed once per model key and ``name`` (for what
    depends on the compiled model only, e.g. the geometry a trace carries). The model is compiled if needed."""
    key = model_key(scenario)
    with _LOCK:
        hit = _derived.get((key, name), _MISSING)
    if hit is not _MISSING:
        return hit
    build_model(scenario)  # compiles (and caches) the model on a miss
    with _LOCK:
        model = _models.get(key)
    value = compute(model if model is not None else compile_model(scenario))
    with _LOCK:
        _derived[(key, name)] = value
        while len(_derived) > 4 * SIZE:
            _derived.pop(next(iter(_derived)))
    return value


def derived_of(model: mujoco.MjModel, scenario: Scenario, name: str, compute: Callable[[mujoco.MjModel], Any]) -> Any:
    """:func:`derived` for a run on ``model``, a compiled model of ``scenario`` shared read only (never written,
    :func:`hydrosim.core.batch.shared_model`): kept per model object, so that the model key (a stat of every
    model file) is not computed again for every run on it (an environment's episodes)."""
    with _LOCK:
        hit = _of_model.get(model, {}).get(name, _MISSING)
    if hit is not _MISSING:
        return hit
    value = derived(scenario, name, compute)
    with _LOCK:
        _of_model.setdefault(model, {})[name] = value
    return value


def clear() -> None:
    """Forget every compiled model."""
    with _LOCK:
        _models.clear()
        _file_hashes.clear()
        _folders.clear()
        _combined.clear()
        _derived.clear()
        _of_model.clear()
