"""Parameter sweeps and Monte Carlo studies: many runs of one scenario, in parallel, into one table.

    hydrosim sweep SWEEP.toml [--workers N] [--scheduler ADDRESS | --dask-local N] [--out DIR] [--resume]

A sweep file (TOML; every key is checked, unknown ones get the nearest valid name suggested)::

    name = "mismatch_mc"                  # letters, digits, _ - . (default output: runs/<name>_sweep/)
    description = "..."                   # optional
    scenario = "../paper_spo_sine.toml"   # the base scenario, relative to the sweep file; if no such file,
                                          # a bundled scenario's name (e.g. "paper_spo_sine")
    joint = "link"                        # the joint whose controller changes
    controllers = ["smcspo", "pdsmcspo"]  # registry names or "module:Class", each run on every case
    matched = true                        # also the matched SMC equivalent of each PD law (default false):
                                          # label smcspo_matched / smc_matched, as `hydrosim compare --matched`
    metrics = ["rms_error", "max_abs_error", "u_peak", "u_total_variation_per_s"]  # for summary.md, plots
    seed = 42                             # integer >= 0 (default 0): the Monte Carlo draws
    samples = 200                         # number of Monte Carlo draws (required with [mc] axes or reseed)
    reseed = false                        # true: each draw also sets the scenario's `seed` (e.g. a new
                                          # sensor-noise realisation per draw), the same for every controller

    [overrides]                           # applied to every case (key path -> value)
    "duration" = 4.0

    [grid]                                # grid axes: key path -> non-empty array (cartesian product)
    "joints.link.gains.lam" = [20.0, 30.0]

    [mc."plant.J"]                        # Monte Carlo axes: key path -> distribution
    dist = "uniform"                      # uniform (low < high), normal (mean, sigma > 0),
    low = 0.7                             # loguniform / log-uniform (0 < low < high)
    high = 1.3

Key paths are those of ``hydrosim run --set`` (``joints.link.gains.lam``, ``plant.J``,
``joints.elbow.actuator.bulk_modulus``, ``joints.link.sensor.noise_sd``), and may also index an array
with a 0-based integer (``joints.link.disturbance.terms.1.amplitude``). Write them quoted
(``"plant.J" = ...``); bare dotted keys are nested TOML tables and are read the same way. In
``[overrides]`` a quoted key path sets its value as given (a table value replaces the table), while bare
nested tables are merged key by key. Grid values are scalars of one type (numbers, strings or booleans),
without duplicates; Monte Carlo draws are plain floats.

Validation (exit 2 with one line ``error: <sweep file>: <key>: <what was expected>``): every key and
type of the sweep file; the base scenario with the overrides; each controller; each axis key path,
checked by building every controller's case through the scenario loader with each grid value and with
each distribution's central value (midpoint, mean, geometric mean); empty axes; distributions.

Gains. A case is the base scenario with the joint's controller swapped, then the ``[overrides]``, then
the case's axis values, so ``joints.<joint>.gains.*`` always addresses the gains of the controller that
runs (its ``gains`` if it is the scenario's controller, else its ``gains_for.<controller>`` table, else
its defaults); ``joints.<joint>.gains_for.<controller>.*`` addresses one controller's gains only (read as
``joints.<joint>.gains.*`` in that controller's cases, e.g. PDSMCSPO's ``kd`` while SMCSPO is also
swept), and does nothing for the other controllers. For a matched case the overrides and axes are
applied to the PD law's design, which is then converted (``hydrosim.studies.compare.matched_gains``), so the
matched SMC always gives the PD run's torques. Plant axes (``plant.J``, ``plant.B``) change the simulated
plant only: the laws keep their nominal ``J`` and ``B`` gains, which is how a model mismatch is studied.

Cases: for each grid point (in file order, the last axis fastest), for each draw, for each controller
label. Draws are made once, in the parent: ``numpy.random.default_rng(seed)``, the ``[mc]`` axes in file
order, each as one vector of ``samples`` draws, then (with ``reseed``) ``samples`` integer seeds; the
same draws are used at every grid point and for every controller (paired comparisons). A case's id is
the first 16 hex digits of the sha256 of the canonical JSON of the base scenario document, the
overrides, the joint, the label, the controller and the case's values.

Running: each case is a call of :func:`run_case` (a top-level function of picklable plain data: the
scenario document as TOML text, the swap and the overrides) on a ``concurrent.futures.Executor``: a
process pool (forkserver, one case at a time per process: MuJoCo's control callback is process-global) by
default, or dask.distributed (``--dask-local N`` starts a LocalCluster of N single-threaded worker
processes, ``--scheduler ADDRESS`` connects to a running one; the workers need hydrosim installed). A case
that fails is recorded (status ``failed`` / ``diverged`` for a run that stopped, ``invalid`` for a case the
loader rejects, e.g. a negative J drawn, ``error`` for an exception) and the sweep goes on. A worker
process that dies (a crash in native code, the OOM killer) breaks a process pool and every case it held:
those are then rerun one per process, and a case whose process dies even alone is recorded as ``crashed``.
A case the executor lost otherwise (e.g. dask's KilledWorker) is recorded as ``lost`` and rerun by
``--resume``. Ctrl-C cancels the pending cases, keeps the finished ones in results.parquet and exits 130
(SIGTERM: the same, 143); on the process pool the running cases finish first (its workers ignore both
signals), on dask they are dropped. ``--resume`` skips every case of results.parquet (by id) except the
lost ones. results.parquet is also checkpointed every 30 s; without ``--resume`` an existing one is
replaced.

Outputs in DIR (default ``runs/<name>_sweep/``), each written atomically (temporary file + rename):

- ``results.parquet``: a row per case, sorted by ``case``: ``case`` (index), ``case_id``, ``controller``
  (the label), ``law`` (the controller that ran), ``grid_point`` (with grid axes), ``draw`` (with draws),
  a column per axis named by its key path (``seed`` with reseed), ``status``, ``error``, ``warnings``,
  ``t_end`` (simulated time reached, s) and every metric of the joint (metrics.json's, nested ones
  flattened as ``perturbation.D_hat_rms_error``, ``actuator_events.<event>``; float64, null where a metric
  does not apply). No wall times: the table depends only on the sweep file, so it is identical whatever
  the number of workers and the executor. The schema metadata ``hydrosim.studies.sweep`` holds the sweep (JSON).
- ``summary.md``: per controller, median, 5th and 95th percentile of the chosen metrics over its complete
  cases and its failure count, a table per grid point with grid axes, and the failed cases.
- ``plots/<metric>.png``: box plots over the draws per controller (grouped by grid point), the metric
  against each grid axis per controller (median, with a 5-95 % band over the draws and the other axes),
  and against each Monte Carlo axis (a point per case). Both are pure functions of results.parquet
  (:func:`write_report`).
- ``sweep.toml`` and ``base_scenario.toml``: copies of the sweep file and of the base scenario as read.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import itertools
import json
import math
import multiprocessing
import os
import re
import shutil
import signal
import sys
import tempfile
import time
import tomllib
from collections.abc import Iterator, Mapping
from concurrent.futures import (
    BrokenExecutor,
    CancelledError,
    Executor,
    Future,
    ProcessPoolExecutor,
    ThreadPoolExecutor,
    as_completed,
)
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import tomli_w

from hydrosim.bundled import SCENARIO, lookup
from hydrosim.core.validate import check_choice, check_keys, describe, read_toml
from hydrosim.errors import InputError
from hydrosim.outputs.metrics import METRIC_KEYS

TOP_KEYS = ("name", "description", "scenario", "joint", "controllers", "matched", "metrics", "seed", "samples",
            "reseed", "overrides", "grid", "mc")
DEFAULT_METRICS = ("rms_error", "max_abs_error", "u_peak", "u_total_variation_per_s")
#: metric names a sweep may choose for summary.md and the plots (also ``actuator_events.<event>``)
KNOWN_METRICS = (*METRIC_KEYS, "ctrl_in_layer_fraction", "obs_in_layer_fraction", "perturbation.D_true_rms",
                 "perturbation.D_hat_rms_error", "t_end")
DISTRIBUTIONS = {"uniform": ("low", "high"), "normal": ("mean", "sigma"), "loguniform": ("low", "high")}
_DIST_ALIASES = {"log-uniform": "loguniform", "log_uniform": "loguniform"}
#: statuses of a case; every one but ``lost`` is final (skipped by --resume)
STATUSES = ("complete", "failed", "diverged", "invalid", "error", "crashed", "lost")
MAX_CASES = 1_000_000
CHECKPOINT_S = 30.0
RESULTS = "results.parquet"
META_KEY = b"hydrosim.studies.sweep"
_KEY_RE = re.compile(r"[A-Za-z0-9_\-]+(\.[A-Za-z0-9_\-]+)*")


# ---------------------------------------------------------------------------------------------------------
# The sweep file


@dataclass(frozen=True)
class Distribution:
    """A seeded Monte Carlo distribution of one key path's value."""

    dist: str
    a: float  # low or mean
    b: float  # high or sigma

    def draw(self, rng: np.random.Generator, n: int) -> list[float]:
        if self.dist == "uniform":
            x = rng.uniform(self.a, self.b, n)
        elif self.dist == "normal":
            x = rng.normal(self.a, self.b, n)
        else:
            x = np.exp(rng.uniform(math.log(self.a), math.log(self.b), n))
        return [float(v) for v in x]

    @property
    def central(self) -> float:
        """The value the key path is validated with: midpoint, mean or geometric mean."""
        if self.dist == "uniform":
            return 0.5 * (self.a + self.b)
        if self.dist == "normal":
            return self.a
        return math.sqrt(self.a * self.b)

    def to_dict(self) -> dict:
        names = DISTRIBUTIONS[self.dist]
        return {"dist": self.dist, names[0]: self.a, names[1]: self.b}

    def describe(self) -> str:
        names = DISTRIBUTIONS[self.dist]
        return f"{self.dist}({names[0]} = {self.a:g}, {names[1]} = {self.b:g})"


@dataclass(frozen=True)
class Case:
    index: int
    id: str
    label: str
    controller: str  # the controller that runs
    pd: str | None  # for a matched case: the PD law whose design is converted
    grid_point: int | None
    draw: int | None
    values: Mapping[str, Any]  # key path -> value, in axis order

    def payload(self, spec: SweepSpec) -> dict:
        """What :func:`run_case` gets: plain, picklable data."""
        return {"id": self.id, "source": spec.scenario_source, "document": spec.base_text,
                "plant_joints": list(spec.plant_joints), "joint": spec.joint, "controller": self.controller,
                "pd": self.pd, "overrides": dict(spec.overrides), "values": dict(self.values)}


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep file."""

    source: str
    text: str  # the sweep file as read
    name: str
    description: str
    scenario_source: str  # the base scenario's path
    scenario_name: str
    base_doc: Mapping[str, Any] = field(repr=False)  # the base scenario document as read
    base_text: str = field(repr=False)  # the same as TOML
    plant_joints: tuple[str, ...] = ()
    joint: str = ""
    controllers: tuple[str, ...] = ()
    matched: bool = False
    labels: tuple[tuple[str, str, str | None], ...] = ()  # (label, controller, pd law or None)
    metrics: tuple[str, ...] = DEFAULT_METRICS
    seed: int = 0
    samples: int = 0  # 0: no draws
    reseed: bool = False
    overrides: Mapping[str, Any] = field(default_factory=dict)
    grid: Mapping[str, tuple] = field(default_factory=dict)
    grid_types: Mapping[str, str] = field(default_factory=dict)  # key path -> int | float | bool | string
    mc: Mapping[str, Distribution] = field(default_factory=dict)

    @property
    def axes(self) -> tuple[str, ...]:
        """Every value column: grid axes, Monte Carlo axes, then ``seed`` with reseed."""
        return (*self.grid, *self.mc, *(("seed",) if self.reseed else ()))

    @property
    def n_grid_points(self) -> int:
        return math.prod(len(v) for v in self.grid.values())

    @property
    def n_cases(self) -> int:
        return self.n_grid_points * max(1, self.samples) * len(self.labels)

    def draws(self) -> list[dict[str, Any]]:
        """The Monte Carlo values of each draw (one empty dict when there are no draws)."""
        if not self.samples:
            return [{}]
        rng = np.random.default_rng(self.seed)
        columns = {key: d.draw(rng, self.samples) for key, d in self.mc.items()}
        if self.reseed:
            columns["seed"] = [int(s) for s in rng.integers(0, 2**31 - 1, self.samples)]
        return [{key: col[i] for key, col in columns.items()} for i in range(self.samples)]

    def cases(self) -> list[Case]:
        draws = self.draws()
        grid_points = list(itertools.product(*self.grid.values()))
        out = []
        for g, point in enumerate(grid_points):
            grid_values = dict(zip(self.grid, point, strict=True))
            for d, draw in enumerate(draws):
                values = {**grid_values, **draw}
                for label, controller, pd in self.labels:
                    cid = case_id(self.base_doc, self.overrides, self.joint, label, controller, pd, values)
                    out.append(Case(len(out), cid, label, controller, pd, g if self.grid else None,
                                    d if self.samples else None, values))
        return out

    def metadata(self) -> dict:
        return {"name": self.name, "description": self.description, "scenario": self.scenario_name,
                "scenario_file": self.scenario_source, "joint": self.joint,
                "labels": [lab for lab, _, _ in self.labels], "metrics": list(self.metrics), "seed": self.seed,
                "samples": self.samples, "reseed": self.reseed, "overrides": dict(self.overrides),
                "grid": {k: list(v) for k, v in self.grid.items()},
                "mc": {k: d.to_dict() for k, d in self.mc.items()}, "n_cases": self.n_cases}


def case_id(base_doc, overrides, joint: str, label: str, controller: str, pd: str | None,
            values: Mapping[str, Any]) -> str:
    doc = {"scenario": base_doc, "overrides": dict(overrides), "joint": joint, "label": label,
           "controller": controller, "pd": pd, "values": dict(values)}
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"), allow_nan=False, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and validate a sweep file (raises :class:`InputError` naming the file and the key)."""
    from hydrosim.core.scenario import controller_class, from_dict
    from hydrosim.studies.compare import MATCHED

    src = str(path)
    doc = read_toml(path)
    text = Path(path).read_text(encoding="utf-8")  # kept in the spec (readable: read_toml succeeded)
    check_keys(doc, TOP_KEYS, "", src)
    for key in ("name", "scenario", "joint", "controllers"):
        if key not in doc:
            raise InputError(src, key, "missing value")
    name = _string(doc, "name", src)
    if not re.fullmatch(r"[A-Za-z0-9_.\-]+", name):
        raise InputError(src, "name", f"expected letters, digits, '_', '-' or '.', got {name!r}")
    description = _string(doc, "description", src) if "description" in doc else ""
    matched = _bool(doc, "matched", src, False)
    reseed = _bool(doc, "reseed", src, False)
    seed = _int(doc, "seed", src, 0, minimum=0)

    controllers = _string_list(doc, "controllers", src)
    if len(set(controllers)) != len(controllers):
        raise InputError(src, "controllers", "expected each controller once")
    for i, c in enumerate(controllers):
        controller_class(c, f"controllers[{i}]", src)
    labels: list[tuple[str, str, str | None]] = []
    for c in controllers:
        labels.append((c, c, None))
        if matched and c in MATCHED:
            labels.append((f"{MATCHED[c]}_matched", MATCHED[c], c))
    if matched and len(labels) == len(controllers):
        raise InputError(src, "matched", f"none of the controllers is a PD law ({', '.join(MATCHED)}) to match")
    if len({lab for lab, _, _ in labels}) != len(labels):
        raise InputError(src, "controllers", "a matched label is also listed as a controller")

    metrics = tuple(_string_list(doc, "metrics", src)) if "metrics" in doc else DEFAULT_METRICS
    for i, m in enumerate(metrics):
        if not m.startswith("actuator_events."):
            check_choice(m, KNOWN_METRICS, f"metrics[{i}]", src, "metric")

    overrides = _flatten(_table(doc, "overrides", src), "overrides", src, leaf=lambda k, v: "." in k
                         or not isinstance(v, dict))
    grid_raw = _flatten(_table(doc, "grid", src), "grid", src, leaf=lambda k, v: not isinstance(v, dict))
    mc_raw = _flatten(_table(doc, "mc", src), "mc", src,
                      leaf=lambda k, v: not isinstance(v, dict) or "dist" in v)
    grid, grid_types = {}, {}
    for key, values in grid_raw.items():
        grid[key], grid_types[key] = _grid_axis(values, f'grid."{key}"', src)
    mc = {key: _distribution(spec, f'mc."{key}"', src) for key, spec in mc_raw.items()}
    for key in mc:
        if key in grid:
            raise InputError(src, f'mc."{key}"', f"'{key}' is also a grid axis")
    if reseed and "seed" in {*grid, *mc}:
        raise InputError(src, "reseed", "the scenario's seed is also an axis; give one or the other")
    axes = [*grid, *mc, *(("seed",) if reseed else ())]
    for key in axes:
        if key in overrides:
            where = "reseed" if key == "seed" and key not in grid and key not in mc else _axis_ref(key, grid)
            raise InputError(src, where, f"'{key}' is also set in [overrides]")
    if mc or reseed:
        if "samples" not in doc:
            raise InputError(src, "samples", "missing value: the number of Monte Carlo draws")
        samples = _int(doc, "samples", src, 0, minimum=1)
    else:
        if "samples" in doc:
            raise InputError(src, "samples", "no [mc] axes (and reseed = false) to draw")
        samples = 0

    scen_value = _string(doc, "scenario", src)
    scen_path = Path(scen_value)
    if not scen_path.is_absolute():
        scen_path = Path(path).parent / scen_path
    if not scen_path.is_file():  # a bundled scenario's name (as on the command line: hydrosim.bundled)
        scen_path = lookup(scen_value, SCENARIO) or scen_path
    scen_src = os.path.normpath(str(scen_path))
    try:
        scen_text = Path(scen_src).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError, ValueError) as exc:  # ValueError: a NUL byte in the path
        raise InputError(src, "scenario",
                         f"cannot read the base scenario {scen_src!r} ({type(exc).__name__})") from None
    try:
        raw = tomllib.loads(scen_text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(scen_src, "", f"malformed TOML: {exc}") from None
    base0 = from_dict(raw, scen_src)  # the scenario's own errors are reported as they are
    check_choice(_string(doc, "joint", src), base0.joint_names, "joint", src, "joint of the base scenario")
    joint = doc["joint"]
    plant_joints = base0.plant.joints
    ctrl_key = f"joints.{joint}.controller"
    for key in [*overrides, *axes]:
        if key == ctrl_key or key.startswith(f"joints.{joint}.controller."):
            where = f'overrides."{key}"' if key in overrides else _axis_ref(key, grid)
            raise InputError(src, where, "the joint's controller is set by `controllers`, not by a key path")

    base_text = tomli_w.dumps(raw)
    spec = SweepSpec(src, text, name, description, scen_src, base0.name, raw, base_text, plant_joints, joint,
                     tuple(controllers), matched, tuple(labels), metrics, seed, samples, reseed, overrides, grid,
                     grid_types, mc)
    if spec.n_cases > MAX_CASES:
        raise InputError(src, "", f"expected at most {MAX_CASES} cases, got {spec.n_cases}")
    _check_axes(spec)
    return spec


def _check_axes(spec: SweepSpec) -> None:
    """Build every label's case with each axis value through the scenario loader."""
    src = spec.source
    trials: list[tuple[str, str, Any]] = []  # (where, key, value)
    for key, values in spec.grid.items():
        trials.extend((_axis_ref(key, spec.grid), key, v) for v in values)
    for key, d in spec.mc.items():
        trials.append((_axis_ref(key, spec.grid), key, d.central))
    if spec.reseed:
        trials.append(("reseed", "seed", 0))
    for label, controller, pd in spec.labels:
        payload = {"source": spec.scenario_source, "document": spec.base_text, "plant_joints": spec.plant_joints,
                   "joint": spec.joint, "controller": controller, "pd": pd, "values": {}}
        try:
            build_case_scenario({**payload, "overrides": {}})
        except InputError as exc:
            raise InputError(src, "controllers", f"{label}: {exc}") from None
        given: dict[str, Any] = {}
        for key, value in spec.overrides.items():
            given[key] = value
            try:
                build_case_scenario({**payload, "overrides": dict(given)})
            except InputError as exc:
                raise InputError(src, f'overrides."{key}"', f"{label}: {exc}") from None
        for where, key, value in trials:
            try:
                build_case_scenario({**payload, "overrides": given, "values": {key: value}})
            except InputError as exc:
                raise InputError(src, where, f"{label}: {exc}") from None
            except Exception as exc:  # noqa: BLE001 - e.g. a user controller's Gains raising anything
                raise InputError(src, where, f"{label}: {type(exc).__name__}: {exc}") from None


def _axis_ref(key: str, grid) -> str:
    return f'grid."{key}"' if key in grid else f'mc."{key}"'


def _string(doc, key, src) -> str:
    value = doc[key]
    if not isinstance(value, str) or not value:
        raise InputError(src, key, f"expected a non-empty string, got {_describe(value)}")
    return value


def _bool(doc, key, src, default) -> bool:
    value = doc.get(key, default)
    if not isinstance(value, bool):
        raise InputError(src, key, f"expected true or false, got {_describe(value)}")
    return value


def _int(doc, key, src, default, minimum) -> int:
    value = doc.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int):
        raise InputError(src, key, f"expected a whole number, got {_describe(value)}")
    if value < minimum:
        raise InputError(src, key, f"expected a whole number >= {minimum}, got {value}")
    return value


def _string_list(doc, key, src) -> list[str]:
    value = doc[key]
    if not isinstance(value, list) or not value or not all(isinstance(v, str) and v for v in value):
        raise InputError(src, key, f"expected a non-empty array of names, got {_describe(value)}")
    return list(value)


def _table(doc, key, src) -> dict:
    value = doc.get(key, {})
    if not isinstance(value, dict):
        raise InputError(src, key, f"expected a table, got {_describe(value)}")
    return value


def _flatten(table: dict, where: str, src: str, leaf, prefix: str = "") -> dict[str, Any]:
    """``{key path: value}`` of a table whose keys are quoted key paths or nested tables."""
    out: dict[str, Any] = {}
    for key, value in table.items():
        path = f"{prefix}.{key}" if prefix else key
        if not _KEY_RE.fullmatch(path):
            raise InputError(src, f'{where}."{path}"', "expected a key path like joints.link.gains.lam")
        if leaf(key, value):
            if path in out:
                raise InputError(src, f'{where}."{path}"', "given twice")
            out[path] = value
        else:
            for k, v in _flatten(value, where, src, leaf, path).items():
                if k in out:
                    raise InputError(src, f'{where}."{k}"', "given twice")
                out[k] = v
    return out


def _grid_axis(values, where: str, src: str) -> tuple[tuple, str]:
    if not isinstance(values, list):
        raise InputError(src, where, f"expected an array of values, got {_describe(values)}")
    if not values:
        raise InputError(src, where, "expected at least one value (the axis is empty)")
    kinds = set()
    for v in values:
        if isinstance(v, bool):
            kinds.add("bool")
        elif isinstance(v, int):
            kinds.add("int")
        elif isinstance(v, float):
            if not math.isfinite(v):
                raise InputError(src, where, f"expected finite numbers, got {v}")
            kinds.add("float")
        elif isinstance(v, str):
            kinds.add("string")
        else:
            raise InputError(src, where, f"expected numbers, strings or booleans, got {_describe(v)}")
    if kinds == {"int", "float"}:
        values, kinds = [float(v) for v in values], {"float"}
    if len(kinds) > 1:
        raise InputError(src, where, f"expected values of one type, got {', '.join(sorted(kinds))}")
    if len(set(values)) != len(values):
        dup = next(v for v in values if values.count(v) > 1)
        raise InputError(src, where, f"expected distinct values, {dup!r} is given twice")
    return tuple(values), kinds.pop()


def _distribution(spec, where: str, src: str) -> Distribution:
    if not isinstance(spec, dict):
        raise InputError(src, where, f"expected a distribution table {{ dist = \"uniform\", low = ..., high = ... }}, "
                                     f"got {_describe(spec)}")
    name = spec.get("dist")
    if not isinstance(name, str):
        raise InputError(src, f"{where}.dist", f"expected a distribution name, got {_describe(name)}")
    name = _DIST_ALIASES.get(name, name)
    check_choice(name, DISTRIBUTIONS, f"{where}.dist", src, "distribution")
    params = DISTRIBUTIONS[name]
    check_keys(spec, ("dist", *params), where, src)
    vals = []
    for p in params:
        if p not in spec:
            raise InputError(src, f"{where}.{p}", f"missing value (a {name} distribution needs {' and '.join(params)})")
        v = spec[p]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InputError(src, f"{where}.{p}", f"expected a finite number, got {_describe(v)}")
        vals.append(float(v))
    a, b = vals
    if name in ("uniform", "loguniform") and not a < b:
        raise InputError(src, f"{where}.high", f"expected high > low, got low = {a:g}, high = {b:g}")
    if name == "loguniform" and not a > 0:
        raise InputError(src, f"{where}.low", f"expected low > 0 for a log-uniform distribution, got {a:g}")
    if name == "normal" and not b > 0:
        raise InputError(src, f"{where}.sigma", f"expected sigma > 0, got {b:g}")
    return Distribution(name, a, b)


_describe = describe


def set_key_path(doc: dict, key: str, value: Any, source: str) -> None:
    """``doc[a][b][c] = value`` for ``a.b.c`` (tables created on the way); an integer part indexes an array."""
    parts = key.split(".")
    node: Any = doc
    for i, part in enumerate(parts):
        here = ".".join(parts[: i + 1])
        last = i == len(parts) - 1
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise InputError(source, here, f"expected an array index 0..{len(node) - 1} in {key}")
            if last:
                node[int(part)] = value
            else:
                node = node[int(part)]
        elif isinstance(node, dict):
            if last:
                node[part] = value
            else:
                child = node.get(part)
                if child is None:
                    child = node[part] = {}
                node = child
        else:
            raise InputError(source, ".".join(parts[:i]), f"cannot set {key}: this key is not a table or array")


# ---------------------------------------------------------------------------------------------------------
# One case (runs in a worker)


def build_case_scenario(payload: Mapping[str, Any]):
    """The Scenario of a case: the base document, the joint's controller swapped, then the axis values."""
    from hydrosim.core.scenario import apply_controller_swaps, from_dict
    from hydrosim.studies.compare import matched_gains

    src, joint = payload["source"], payload["joint"]

    def doc_for(controller: str) -> dict:
        doc = tomllib.loads(payload["document"])
        apply_controller_swaps(doc, {joint: controller}, src, tuple(payload["plant_joints"]))
        own = f"joints.{joint}.gains_for.{controller}."
        for key, value in [*payload["overrides"].items(), *payload["values"].items()]:
            if key.startswith(own):  # this controller's gains, in its own cases
                key = f"joints.{joint}.gains.{key[len(own):]}"
            set_key_path(doc, key, value, src)
        return doc

    if payload["pd"] is None:
        return from_dict(doc_for(payload["controller"]), src)
    pd = from_dict(doc_for(payload["pd"]), src)
    doc = doc_for(payload["controller"])
    set_key_path(doc, f"joints.{joint}.gains", matched_gains(pd.joint(joint).gains), src)
    return from_dict(doc, src)


def run_case(payload: Mapping[str, Any]) -> dict:
    """Run one case; never raises for a failing case. Returns status, error, warnings and flat metrics."""
    from hydrosim.api import run_scenario

    try:
        scenario = build_case_scenario(payload)
        result = run_scenario(scenario, record=False)
    except InputError as exc:
        return {"status": "invalid", "error": str(exc)}
    except Exception as exc:  # noqa: BLE001 - any failure of a case is data
        return {"status": "error", "error": f"{type(exc).__name__}: {exc}"}
    m = result.metrics
    out = {"status": m["status"], "error": m.get("message") or None,
           "warnings": "; ".join(m.get("warnings", [])) or None, "t_end": m.get("duration")}
    out["metrics"] = _flat_metrics(m["joints"].get(payload["joint"], {}))
    return out


def _flat_metrics(entry: Mapping[str, Any], prefix: str = "") -> dict:
    out = {}
    for key, value in entry.items():
        if not prefix and key == "controller":
            continue
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(_flat_metrics(value, f"{name}."))
        elif isinstance(value, bool) or value is None:
            continue
        elif isinstance(value, (int, float)):
            out[name] = float(value)
        elif isinstance(value, str):
            out[name] = value
    return out


def _worker_init() -> None:
    # Ctrl-C / SIGTERM are the parent's to act on: it cancels the pending cases and lets the running ones finish.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)


# ---------------------------------------------------------------------------------------------------------
# Running a sweep


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM under :func:`hydrosim.interrupts.stop_on_signals`) during a sweep: the finished
    cases are in ``out/results.parquet``. ``signum`` is the signal's number."""

    def __init__(self, out: Path, done: int, total: int, signum: int = signal.SIGINT):
        name = signal.Signals(signum).name
        super().__init__(f"interrupted ({name}): {done} of {total} cases done in {out / RESULTS}")
        self.out, self.done, self.total, self.signum = out, done, total, int(signum)


@dataclass
class SweepOutcome:
    out: Path
    total: int
    skipped: int  # found in results.parquet (--resume)
    ran: int  # cases run (and recorded) by this call
    counts: dict  # status -> number of cases in results.parquet
    wall_s: float  # the whole call
    run_wall_s: float  # from the first submission to the last result
    executor: str = ""


def sweep(path, workers=None, scheduler=None, dask_local=None, out=None, resume=False, *,
          progress: bool = False, executor: Executor | None = None) -> Path:
    """Run a sweep file; returns the output directory. Raises :class:`SweepInterrupted` on Ctrl-C
    (after writing the finished cases) and :class:`InputError` for bad input."""
    return run_sweep(path, workers, scheduler, dask_local, out, resume, progress=progress, executor=executor).out


def run_sweep(path, workers=None, scheduler=None, dask_local=None, out=None, resume=False, *,
              progress: bool = False, executor: Executor | None = None, log=None, report: bool = True,
              checkpoint_s: float = CHECKPOINT_S) -> SweepOutcome:
    """:func:`sweep` with its counts and timings. ``executor``: an Executor of the caller's to run the cases
    on (the caller shuts it down). ``log``: a callable for progress messages (default: none). ``report``:
    write summary.md and plots/ (else only results.parquet; :func:`write_report` makes them later)."""
    t_start = time.perf_counter()
    log = log or (lambda msg: None)
    _check_options(workers, scheduler, dask_local, executor)
    spec = load_sweep(path)
    out = Path(out) if out is not None else Path("runs") / f"{spec.name}_sweep"
    if out.exists() and not out.is_dir():
        raise InputError("--out", str(out), "expected a directory path, but a file is there")
    cases = spec.cases()
    by_id = {c.id: c for c in cases}
    rows: dict[str, dict] = {}
    if resume:
        rows = _read_previous(out / RESULTS, by_id, log)
    todo = [c for c in cases if c.id not in rows]
    skipped = len(cases) - len(todo)
    out.mkdir(parents=True, exist_ok=True)
    _write_text(out / "sweep.toml", spec.text)
    _write_text(out / "base_scenario.toml", spec.base_text)

    interrupted: int | None = None  # the signal that stopped the sweep
    ran = 0
    run_wall = 0.0
    kind = ""
    if todo:
        with _executor(workers, scheduler, dask_local, executor, len(todo)) as (ex, kind, cancel):
            log(f"{spec.name}: {len(cases)} cases, {skipped} already done, {len(todo)} to run on {kind}")
            t_run = time.perf_counter()
            futures: dict[Future, Case] = {}
            bar = _progress_bar(len(todo), spec.name, progress)
            failed = 0
            last_write = time.monotonic()
            try:
                for case in todo:
                    futures[ex.submit(run_case, case.payload(spec))] = case
                for fut in as_completed(list(futures)):
                    case = futures.pop(fut)
                    row = _collect(fut, case)
                    if row is not None:
                        rows[case.id] = row
                        ran += row["status"] != "lost"
                        failed += row["status"] != "complete"
                    bar.update(1)
                    if failed:
                        bar.set_postfix(failed=failed, refresh=False)
                    if time.monotonic() - last_write > checkpoint_s:
                        write_results(out / RESULTS, spec, cases, rows)
                        last_write = time.monotonic()
            except KeyboardInterrupt as exc:
                interrupted = getattr(exc, "signum", signal.SIGINT)
                for f in futures:
                    f.cancel()
                ran += _collect_done(futures, rows)
                write_results(out / RESULTS, spec, cases, rows)
                cancel()
            finally:
                bar.close()
                run_wall = time.perf_counter() - t_run
        if interrupted is not None:  # cases that finished while the executor shut down
            ran += _collect_done(futures, rows)
        elif executor is None and scheduler is None and dask_local is None:
            suspects = [c for c in todo if c.id in rows and rows[c.id]["status"] == "lost"
                        and rows[c.id]["error"].startswith("BrokenProcessPool")]
            if suspects:
                log(f"a worker process died: rerunning the {len(suspects)} cases it held, one per process")
                write_results(out / RESULTS, spec, cases, rows)
                t_iso = time.perf_counter()
                interrupted = _isolate(spec, suspects, rows, min(workers or default_workers(), len(suspects)),
                                       progress)
                ran += sum(rows[c.id]["status"] != "lost" for c in suspects)
                run_wall += time.perf_counter() - t_iso
    write_results(out / RESULTS, spec, cases, rows)
    counts = {s: n for s in STATUSES if (n := sum(r["status"] == s for r in rows.values()))}
    if interrupted is not None:
        raise SweepInterrupted(out, len(rows), len(cases), interrupted)
    if report:
        write_report(out)
    return SweepOutcome(out, len(cases), skipped, ran, counts, time.perf_counter() - t_start, run_wall, kind)


def _run_alone(payload: dict) -> dict:
    """One case in a process of its own (called from a parent thread)."""
    with process_pool(1) as ex:
        try:
            return ex.submit(run_case, payload).result()
        except BrokenExecutor:
            return {"status": "crashed", "error": "the worker process died running this case, also alone"}


def _isolate(spec: SweepSpec, suspects: list[Case], rows: dict, n: int, progress: bool) -> int | None:
    """Rerun the cases of a broken pool, each in its own process, n at a time. The signal if interrupted."""
    bar = _progress_bar(len(suspects), f"{spec.name} (one per process)", progress)
    pool = ThreadPoolExecutor(n)
    futures = {pool.submit(_run_alone, c.payload(spec)): c for c in suspects}
    try:
        for fut in as_completed(list(futures)):
            case = futures.pop(fut)
            rows[case.id] = _row(case, fut.result())
            bar.update(1)
    except KeyboardInterrupt as exc:
        pool.shutdown(wait=True, cancel_futures=True)
        for fut, case in futures.items():
            if fut.done() and not fut.cancelled():
                rows[case.id] = _row(case, fut.result())
        return getattr(exc, "signum", signal.SIGINT)
    finally:
        bar.close()
        pool.shutdown(wait=True)
    return None


def _check_options(workers, scheduler, dask_local, executor) -> None:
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
    inherited), each ignoring SIGINT (the parent handles Ctrl-C)."""
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["hydrosim.studies.sweep", "hydrosim.warmup"])
    return ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init)


@contextlib.contextmanager
def _executor(workers, scheduler, dask_local, given, n_cases) -> Iterator[tuple[Executor, str, Any]]:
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
        cluster = LocalCluster(n_workers=dask_local, threads_per_worker=1, processes=True, dashboard_address=None)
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


def _progress_bar(total: int, name: str, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, desc=name, unit="case", file=sys.stderr, disable=not enabled, dynamic_ncols=True,
                mininterval=0.5, smoothing=0.1)


def _collect(fut: Future, case: Case) -> dict | None:
    """The row of a finished future (None: cancelled or interrupted inside the run, not recorded)."""
    try:
        result = fut.result()
    except CancelledError:
        return None
    except Exception as exc:  # noqa: BLE001 - the executor lost the case (a worker died, ...)
        result = {"status": "lost", "error": f"{type(exc).__name__}: {exc}"}
    if result.get("status") == "partial":
        return None
    return _row(case, result)


def _collect_done(futures: dict[Future, Case], rows: dict) -> int:
    n = 0
    for f, case in list(futures.items()):
        if f.done() and not f.cancelled():
            futures.pop(f)
            row = _collect(f, case)
            if row is not None and row["status"] != "lost":
                rows[case.id] = row
                n += 1
    return n


def _row(case: Case, result: Mapping[str, Any]) -> dict:
    row = {"case": case.index, "case_id": case.id, "controller": case.label, "law": case.controller,
           "grid_point": case.grid_point, "draw": case.draw, **case.values,
           "status": result["status"], "error": result.get("error"), "warnings": result.get("warnings"),
           "t_end": result.get("t_end")}
    row["metrics"] = dict(result.get("metrics") or {})
    return row


def _read_previous(path: Path, by_id: Mapping[str, Case], log) -> dict[str, dict]:
    """The rows of an earlier results.parquet that are cases of this sweep (lost ones are rerun)."""
    if not path.exists():
        log(f"--resume: no {path}; running every case")
        return {}
    try:
        table = pq.read_table(str(path))
    except Exception as exc:  # noqa: BLE001
        raise InputError(str(path), "", f"cannot read it to resume ({type(exc).__name__}: {exc}); "
                                        "delete it or run without --resume") from None
    fixed = {"case", "case_id", "controller", "law", "grid_point", "draw", "status", "error", "warnings", "t_end"}
    rows, foreign = {}, 0
    for rec in table.to_pylist():
        case = by_id.get(rec.get("case_id"))
        if case is None:
            foreign += 1
            continue
        if rec.get("status") not in STATUSES or rec["status"] == "lost":
            continue
        axes = set(case.values)
        metrics = {k: v for k, v in rec.items() if k not in fixed and k not in axes and v is not None}
        rows[case.id] = _row(case, {"status": rec["status"], "error": rec.get("error"),
                                    "warnings": rec.get("warnings"), "t_end": rec.get("t_end"),
                                    "metrics": metrics})
    if foreign:
        log(f"--resume: {foreign} rows of {path} are not cases of this sweep and are dropped")
    return rows


# ---------------------------------------------------------------------------------------------------------
# results.parquet


def results_table(spec: SweepSpec, cases: list[Case], rows: Mapping[str, dict]) -> pa.Table:
    """The results table of the finished cases: sorted by case index, columns fixed by the rows' contents."""
    recs = sorted(rows.values(), key=lambda r: r["case"])
    other = sorted({k for r in recs for k, v in r["metrics"].items() if v is not None} - set(METRIC_KEYS))
    metric_names = [*METRIC_KEYS, *other]
    cols: dict[str, pa.Array] = {
        "case": pa.array([r["case"] for r in recs], pa.int64()),
        "case_id": pa.array([r["case_id"] for r in recs], pa.string()),
        "controller": pa.array([r["controller"] for r in recs], pa.string()),
        "law": pa.array([r["law"] for r in recs], pa.string()),
    }
    if spec.grid:
        cols["grid_point"] = pa.array([r["grid_point"] for r in recs], pa.int64())
    if spec.samples:
        cols["draw"] = pa.array([r["draw"] for r in recs], pa.int64())
    types = {"int": pa.int64(), "float": pa.float64(), "bool": pa.bool_(), "string": pa.string()}
    for key in spec.axes:
        typ = types[spec.grid_types[key]] if key in spec.grid else (pa.int64() if key == "seed" and key not in
                                                                    spec.mc else pa.float64())
        cols[key] = pa.array([r[key] for r in recs], typ)
    cols["status"] = pa.array([r["status"] for r in recs], pa.string())
    cols["error"] = pa.array([r["error"] for r in recs], pa.string())
    cols["warnings"] = pa.array([r["warnings"] for r in recs], pa.string())
    cols["t_end"] = pa.array([r["t_end"] for r in recs], pa.float64())
    for name in metric_names:
        values = [r["metrics"].get(name) for r in recs]
        if any(isinstance(v, str) for v in values):
            cols[name] = pa.array([None if v is None else str(v) for v in values], pa.string())
        else:
            cols[name] = pa.array(values, pa.float64())
    meta = {META_KEY: json.dumps(spec.metadata(), default=str).encode()}  # axis order kept
    return pa.table(cols).replace_schema_metadata(meta)


def write_results(path: Path, spec: SweepSpec, cases: list[Case], rows: Mapping[str, dict]) -> None:
    table = results_table(spec, cases, rows)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        pq.write_table(table, str(tmp))
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def read_results(path: str | Path) -> tuple[pa.Table, dict]:
    """results.parquet and its sweep metadata."""
    table = pq.read_table(str(path))
    meta = json.loads((table.schema.metadata or {}).get(META_KEY, b"{}"))
    return table, meta


def _write_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


# ---------------------------------------------------------------------------------------------------------
# summary.md and plots: pure functions of results.parquet


def _fmt(v) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _stats(values: list) -> tuple[float, float, float, int] | None:
    x = np.array([v for v in values if v is not None], dtype=float)
    if x.size == 0:
        return None
    p5, med, p95 = np.percentile(x, [5, 50, 95])
    return float(med), float(p5), float(p95), int(x.size)


def summary_markdown(table: pa.Table, meta: Mapping[str, Any]) -> str:
    """summary.md of a results table."""
    data = table.to_pydict()
    n = table.num_rows
    labels = list(meta.get("labels") or dict.fromkeys(data.get("controller", [])))
    metrics = [m for m in meta.get("metrics", DEFAULT_METRICS) if m in data]
    grid = meta.get("grid", {})
    mc = meta.get("mc", {})
    status = data.get("status", [])
    lines = [f"# Sweep {meta.get('name', '')}", ""]
    if meta.get("description"):
        lines += [meta["description"], ""]
    complete = sum(s == "complete" for s in status)
    lines.append(f"Base scenario `{meta.get('scenario')}` ({meta.get('scenario_file')}), joint `{meta.get('joint')}`; "
                 f"{n} of {meta.get('n_cases', n)} cases in results.parquet, {complete} complete, "
                 f"{n - complete} not.")
    lines.append("")
    if meta.get("overrides"):
        lines.append("Overrides: " + ", ".join(f"`{k} = {v}`" for k, v in meta["overrides"].items()) + ".")
    for key, values in grid.items():
        lines.append(f"Grid `{key}`: {', '.join(_fmt(v) for v in values)}.")
    for key, d in mc.items():
        dist = Distribution(d["dist"], *[d[p] for p in DISTRIBUTIONS[d["dist"]]])
        lines.append(f"Monte Carlo `{key}`: {dist.describe()}.")
    if meta.get("samples"):
        lines.append(f"{meta['samples']} draws, seed {meta.get('seed')}"
                     + (", a scenario seed per draw" if meta.get("reseed") else "") + ".")
    lines.append("")
    lines.append("Statistics over each controller's complete cases: median, 5th and 95th percentile (linear "
                 "interpolation), n the number of cases with a value.")
    for label in labels:
        idx = [i for i in range(n) if data["controller"][i] == label]
        ok = [i for i in idx if status[i] == "complete"]
        fails: dict[str, int] = {}
        for i in idx:
            if status[i] != "complete":
                fails[status[i]] = fails.get(status[i], 0) + 1
        lines += ["", f"## {label}", ""]
        detail = f" ({', '.join(f'{k} {v}' for k, v in fails.items())})" if fails else ""
        lines.append(f"{len(idx)} cases, {len(ok)} complete, failures: {sum(fails.values())}{detail}.")
        lines += ["", "| metric | median | p5 | p95 | n |", "|---|---|---|---|---|"]
        for m in metrics:
            st = _stats([data[m][i] for i in ok])
            lines.append(f"| {m} | " + (" | ".join(_fmt(v) for v in st) if st else "- | - | - | 0") + " |")
        if grid and ok:
            keys = list(grid)
            lines += ["", "By grid point" + (" (median [p5, p95] over the draws):" if meta.get("samples") else ":"), ""]
            lines.append("| " + " | ".join(f"`{k}`" for k in keys) + " | " + " | ".join(metrics) + " | failures |")
            lines.append("|" + "---|" * (len(keys) + len(metrics) + 1))
            points = sorted({data["grid_point"][i] for i in idx})
            for g in points:
                gi = [i for i in idx if data["grid_point"][i] == g]
                gok = [i for i in gi if status[i] == "complete"]
                cells = [_fmt(data[k][gi[0]]) for k in keys]
                for m in metrics:
                    st = _stats([data[m][i] for i in gok])
                    if st is None:
                        cells.append("-")
                    elif st[3] > 1:
                        cells.append(f"{_fmt(st[0])} [{_fmt(st[1])}, {_fmt(st[2])}]")
                    else:
                        cells.append(_fmt(st[0]))
                cells.append(str(len(gi) - len(gok)))
                lines.append("| " + " | ".join(cells) + " |")
    bad = [i for i in range(n) if status[i] != "complete"]
    if bad:
        axes = [*grid, *mc, *(("seed",) if meta.get("reseed") else ())]
        lines += ["", "## Failed cases", ""]
        lines += ["| case | controller | " + " | ".join(f"`{k}`" for k in axes) + " | status | error |",
                  "|" + "---|" * (len(axes) + 4)]
        for i in bad[:50]:
            err = (data["error"][i] or "").replace("|", "\\|").replace("\n", " ")
            lines.append(f"| {data['case'][i]} | {data['controller'][i]} | "
                         + " | ".join(_fmt(data[k][i]) for k in axes) + f" | {status[i]} | {err} |")
        if len(bad) > 50:
            lines.append(f"\n... and {len(bad) - 50} more (results.parquet has them all).")
    plots = [m for m in metrics if _plot_panels(meta, data, m)]
    if plots:
        lines += ["", "## Plots", ""]
        lines += [f"![{m}](plots/{_plot_name(m)})" for m in plots]
    return "\n".join(lines) + "\n"


def _plot_name(metric: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.\-]", "_", metric) + ".png"


def _plot_panels(meta, data, metric) -> list[tuple[str, str | None]]:
    if metric not in data or not any(s == "complete" and v is not None
                                     for s, v in zip(data["status"], data[metric], strict=True)):
        return []
    panels: list[tuple[str, str | None]] = []
    if meta.get("mc") or meta.get("samples"):
        panels.append(("box", None))
    panels += [("grid", k) for k in meta.get("grid", {})]
    panels += [("mc", k) for k in meta.get("mc", {})]
    return panels


def write_report(out: str | Path) -> None:
    """summary.md and plots/ from out/results.parquet (atomically each)."""
    out = Path(out)
    table, meta = read_results(out / RESULTS)
    _write_text(out / "summary.md", summary_markdown(table, meta))
    plots = out / "plots"
    tmp = Path(tempfile.mkdtemp(prefix=".plots.", suffix=".tmp", dir=out))
    try:
        write_plots(table, meta, tmp)
        tmp.chmod(0o755)
        old = None
        if plots.exists():
            old = out / f".plots.{os.getpid()}.old"
            shutil.rmtree(old, ignore_errors=True)
            os.replace(plots, old)
        os.replace(tmp, plots)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def write_plots(table: pa.Table, meta: Mapping[str, Any], directory: Path) -> list[Path]:
    """One PNG per chosen metric: box plots over the draws, the metric against each axis, per controller."""
    from matplotlib.figure import Figure

    data = table.to_pydict()
    labels = list(meta.get("labels") or dict.fromkeys(data["controller"]))
    colors = {lab: f"C{i % 10}" for i, lab in enumerate(labels)}
    ok = [i for i in range(table.num_rows) if data["status"][i] == "complete"]
    grid = meta.get("grid", {})
    written = []
    for metric in meta.get("metrics", DEFAULT_METRICS):
        panels = _plot_panels(meta, data, metric)
        if not panels:
            continue
        ncols = min(3, len(panels))
        nrows = math.ceil(len(panels) / ncols)
        height = 3.9 * nrows
        fig = Figure(figsize=(5.0 * ncols, height))
        axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
        width = 5.0 * ncols
        fig.subplots_adjust(left=0.9 / width, right=1 - 0.25 / width, bottom=0.6 / height, top=1 - 0.75 / height,
                            wspace=0.28, hspace=0.4)
        vals = [data[metric][i] for i in ok if data[metric][i] is not None]
        logy = bool(vals) and min(vals) > 0 and max(vals) / min(vals) > 50
        for ax, (kind, key) in zip(axes, panels, strict=False):
            if kind == "box":
                _box_panel(ax, data, ok, metric, labels, colors, grid)
            elif kind == "grid":
                _grid_panel(ax, data, ok, metric, labels, colors, key, grid[key])
            else:
                _mc_panel(ax, data, ok, metric, labels, colors, key, meta["mc"][key])
            ax.set_ylabel(metric)
            if logy:
                ax.set_yscale("log")
            ax.grid(True, alpha=0.3)
        for ax in axes[len(panels):]:
            ax.set_visible(False)
        fig.suptitle(f"{meta.get('name', '')}: {metric} ({len(ok)} complete cases)")
        path = directory / _plot_name(metric)
        fig.savefig(path, dpi=90)
        written.append(path)
    return written


def _box_panel(ax, data, ok, metric, labels, colors, grid) -> None:
    points = sorted({data["grid_point"][i] for i in ok}) if grid else [None]
    if len(points) * len(labels) > 60:
        points = [None]  # too many boxes: pool the grid points
    positions, boxes, box_colors, ticks, tick_labels = [], [], [], [], []
    pos = 0.0
    for g in points:
        start = pos
        for lab in labels:
            v = [data[metric][i] for i in ok if data["controller"][i] == lab
                 and (g is None or data["grid_point"][i] == g) and data[metric][i] is not None]
            if v:
                positions.append(pos)
                boxes.append(v)
                box_colors.append(colors[lab])
            pos += 1.0
        ticks.append((start + pos - 1.0) / 2)
        if g is None:
            tick_labels.append("all cases" if grid else "")
        else:
            i0 = next(i for i in ok if data["grid_point"][i] == g)
            tick_labels.append("\n".join(f"{k.rsplit('.', 1)[-1]}={_fmt(data[k][i0])}" for k in grid))
        pos += 0.6
    if not boxes:
        return
    bp = ax.boxplot(boxes, positions=positions, widths=0.7, patch_artist=True, whis=(5, 95), showfliers=True,
                    flierprops={"markersize": 3}, medianprops={"color": "black"})
    for patch, c in zip(bp["boxes"], box_colors, strict=True):
        patch.set_facecolor(c)
        patch.set_alpha(0.5)
    ax.set_xticks(ticks, tick_labels, fontsize=8)
    for lab in labels:
        ax.plot([], [], color=colors[lab], lw=6, alpha=0.5, label=lab)
    ax.legend(fontsize=8)
    ax.set_title("over the draws (whiskers 5-95 %)", fontsize=9)


def _grid_panel(ax, data, ok, metric, labels, colors, key, values) -> None:
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
    xs = list(values) if numeric else list(range(len(values)))
    band = False
    for lab in labels:
        med, lo, hi, x_ok = [], [], [], []
        for x, v in zip(xs, values, strict=True):
            st = _stats([data[metric][i] for i in ok if data["controller"][i] == lab and data[key][i] == v])
            if st is not None:
                x_ok.append(x)
                med.append(st[0])
                lo.append(st[1])
                hi.append(st[2])
        if not x_ok:
            continue
        ax.plot(x_ok, med, "o--" if lab.endswith("_matched") else "o-", color=colors[lab], label=lab, ms=4)
        if any(h > low for h, low in zip(hi, lo, strict=True)):
            ax.fill_between(x_ok, lo, hi, color=colors[lab], alpha=0.15)
            band = True
    if not numeric:
        ax.set_xticks(xs, [str(v) for v in values])
    ax.set_xlabel(key)
    ax.legend(fontsize=8)
    ax.set_title("median, 5-95 % band" if band else "a point per case", fontsize=9)


def _mc_panel(ax, data, ok, metric, labels, colors, key, dist) -> None:
    for lab in labels:
        pts = [(data[key][i], data[metric][i]) for i in ok if data["controller"][i] == lab
               and data[metric][i] is not None]
        if pts:
            x, y = zip(*pts, strict=True)
            ax.scatter(x, y, s=10, color=colors[lab], alpha=0.6, label=lab, linewidths=0)
    if dist.get("dist") == "loguniform":
        ax.set_xscale("log")
    ax.set_xlabel(key)
    ax.legend(fontsize=8, markerscale=2)
    ax.set_title("a point per case", fontsize=9)


# ---------------------------------------------------------------------------------------------------------
# Command line


def configure_parser(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the ``sweep`` arguments to a (sub)parser."""
    p.add_argument("sweep", help="sweep TOML file")
    p.add_argument("--workers", type=int, metavar="N", help="process-pool workers (default: every core)")
    dask = p.add_mutually_exclusive_group()
    dask.add_argument("--scheduler", metavar="ADDRESS", help="run on a dask.distributed scheduler (hydrosim[dask])")
    dask.add_argument("--dask-local", type=int, metavar="N",
                      help="run on a local dask.distributed cluster of N worker processes (hydrosim[dask])")
    p.add_argument("--out", help="output directory (default runs/<name>_sweep/)")
    p.add_argument("--resume", action="store_true", help="skip the cases already in DIR/results.parquet")
    return p


def run_sweep_cli(args) -> int:
    """The ``sweep`` subcommand: 0 done (failed cases are results), 1 some cases lost by the executor,
    128 + the signal (130 Ctrl-C, 143 SIGTERM) interrupted, the finished cases kept; InputError propagates
    (the caller prints it and exits 2)."""
    from hydrosim.interrupts import stop_on_signals

    def log(msg):
        print(msg, file=sys.stderr)

    try:
        with stop_on_signals():
            res = run_sweep(args.sweep, workers=args.workers, scheduler=args.scheduler,
                            dask_local=args.dask_local, out=args.out, resume=args.resume, progress=True, log=log)
    except SweepInterrupted as exc:
        print(f"{exc}; finish with: hydrosim sweep {args.sweep} --resume"
              + (f" --out {args.out}" if args.out else ""), file=sys.stderr)
        return 128 + exc.signum
    counts = ", ".join(f"{k} {v}" for k, v in res.counts.items())
    rate = f", {res.ran / res.run_wall_s:.3g} cases/s" if res.ran and res.run_wall_s > 0 else ""
    print(f"{res.total} cases ({res.skipped} from an earlier run, {res.ran} run in {res.run_wall_s:.1f} s{rate}): "
          f"{counts}")
    print(f"outputs: {res.out}/ (results.parquet, summary.md, plots/)")
    if res.counts.get("lost"):
        print(f"error: {res.counts['lost']} cases were lost by the executor; rerun with --resume", file=sys.stderr)
        return 1
    return 0


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        self.exit(2, f"error: {self.prog}: {message}\n")


def main(argv: list[str] | None = None) -> int:
    """The ``sweep`` subcommand as a standalone entry point: ``main(["SWEEP.toml", "--workers", "2"])``."""
    p = configure_parser(_Parser(prog="hydrosim sweep", description=__doc__.splitlines()[0]))
    try:
        args = p.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    try:
        return run_sweep_cli(args)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
