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
contents are hashed once per (path, modification time, size).
"""

from __future__ import annotations

import copy
import hashlib
import os
import threading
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
_file_hashes: dict[tuple, str] = {}
_derived: dict[tuple, Any] = {}
_MISSING = object()
stats = {"compiled": 0, "copied": 0}


def _files_hash(xml: Path) -> str:
    """sha256 of the model file and the other MJCF files of its folder (what it may include), by content."""
    h = hashlib.sha256()
    with os.scandir(Path(xml).parent) as entries:
        files = sorted((e.name, e.path, e.stat()) for e in entries if e.name.endswith(".xml") and e.is_file())
    for name, path, st in files:
        stamp = (path, st.st_mtime_ns, st.st_size)
        digest = _file_hashes.get(stamp)
        if digest is None:
            digest = _file_hashes[stamp] = hashlib.sha256(Path(path).read_bytes()).hexdigest()
        h.update(name.encode())
        h.update(digest.encode())
    return h.hexdigest()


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


def clear() -> None:
    """Forget every compiled model."""
    with _LOCK:
        _models.clear()
        _file_hashes.clear()
        _derived.clear()
