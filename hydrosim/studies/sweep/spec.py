"""The sweep file: its schema, :class:`SweepSpec` (a validated sweep file) and :func:`load_sweep`.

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
``joints.elbow.actuator.bulk_modulus``, ``joints.link.sensor.noise_sd``), which may index an array with a
0-based integer (``joints.link.disturbance.terms.1.amplitude``; :func:`hydrosim.core.overrides.set_path`).
Write them quoted (``"plant.J" = ...``); bare dotted keys are nested TOML tables and are read the same way. In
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
matched SMC always gives the PD run's torques. The rule is :func:`hydrosim.studies.compare.controller_scenario`,
the same as ``hydrosim compare``'s. Plant axes (``plant.J``, ``plant.B``) change the simulated
plant only: the laws keep their nominal ``J`` and ``B`` gains, which is how a model mismatch is studied.

The cases a spec expands to are :mod:`hydrosim.studies.sweep.cases`; how a case becomes a scenario is
:func:`hydrosim.studies.sweep.case.build_case_scenario`.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomli_w

from hydrosim.bundled import SCENARIO, lookup
from hydrosim.core.distributions import Distribution, draws, parse_distribution
from hydrosim.core.validate import check_choice, check_keys, describe, parse_toml, read_text
from hydrosim.errors import InputError
from hydrosim.outputs.metrics import METRIC_KEYS
from hydrosim.studies.sweep.case import build_case_scenario
from hydrosim.studies.sweep.cases import Case, expand

TOP_KEYS = ("name", "description", "scenario", "joint", "controllers", "matched", "metrics", "seed", "samples",
            "reseed", "overrides", "grid", "mc")
DEFAULT_METRICS = ("rms_error", "max_abs_error", "u_peak", "u_total_variation_per_s")
#: metric names a sweep may choose for summary.md and the plots (also ``actuator_events.<event>``)
KNOWN_METRICS = (*METRIC_KEYS, "ctrl_in_layer_fraction", "obs_in_layer_fraction", "perturbation.D_true_rms",
                 "perturbation.D_hat_rms_error", "t_end")
MAX_CASES = 1_000_000
_KEY_RE = re.compile(r"[A-Za-z0-9_\-]+(\.[A-Za-z0-9_\-]+)*")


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
    allow_code: bool = False  # import the module:Class controllers it names (the opt-in of whoever runs it)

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
        return draws(self.mc, self.samples, self.seed, self.reseed)

    def cases(self) -> list[Case]:
        return expand(self)

    def metadata(self) -> dict:
        return {"name": self.name, "description": self.description, "scenario": self.scenario_name,
                "scenario_file": self.scenario_source, "joint": self.joint,
                "labels": [lab for lab, _, _ in self.labels], "metrics": list(self.metrics), "seed": self.seed,
                "samples": self.samples, "reseed": self.reseed, "overrides": dict(self.overrides),
                "grid": {k: list(v) for k, v in self.grid.items()},
                "mc": {k: d.to_dict() for k, d in self.mc.items()}, "n_cases": self.n_cases}


def load_sweep(path: str | Path, *, allow_code: bool = False) -> SweepSpec:
    """Read and validate a sweep file (raises :class:`InputError` naming the file and the key).

    ``allow_code``: controllers named ``package.module:Class`` are imported (and in every case's worker);
    without it they are refused, unimported."""
    from hydrosim.core.scenario import controller_class, from_dict
    from hydrosim.studies.compare import MATCHED

    src = str(path)
    text = read_text(path)  # kept in the spec; read once (bounded, a regular file: hydrosim.core.validate)
    doc = parse_toml(text, str(path))
    check_keys(doc, TOP_KEYS, "", src)
    for key in ("name", "scenario", "joint", "controllers"):
        if key not in doc:
            raise InputError(src, key, "missing value")
    name = _string(doc, "name", src)
    if not re.fullmatch(r"[A-Za-z0-9_\-][A-Za-z0-9_.\-]*", name):  # not '.', '..' or hidden: it names runs/<name>
        raise InputError(src, "name", f"expected letters, digits, '_', '-' or '.' (not first), got {name!r}")
    description = _string(doc, "description", src) if "description" in doc else ""
    matched = _bool(doc, "matched", src, False)
    reseed = _bool(doc, "reseed", src, False)
    seed = _int(doc, "seed", src, 0, minimum=0)

    controllers = _string_list(doc, "controllers", src)
    if len(set(controllers)) != len(controllers):
        raise InputError(src, "controllers", "expected each controller once")
    for i, c in enumerate(controllers):
        controller_class(c, f"controllers[{i}]", src, allow_code)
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
    mc = {key: parse_distribution(spec, f'mc."{key}"', src) for key, spec in mc_raw.items()}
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
    try:  # the same bounded, non-blocking read as every input file
        scen_text = read_text(scen_src)
    except InputError as exc:
        raise InputError(src, "scenario", f"cannot read the base scenario {scen_src!r}: {exc.expected}") from None
    raw = parse_toml(scen_text, scen_src)
    base0 = from_dict(raw, scen_src, allow_code=allow_code)  # the scenario's own errors are reported as they are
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
                     grid_types, mc, allow_code)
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
                   "joint": spec.joint, "controller": controller, "pd": pd, "values": {},
                   "allow_code": spec.allow_code}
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
        raise InputError(src, key, f"expected a non-empty string, got {describe(value)}")
    return value


def _bool(doc, key, src, default) -> bool:
    value = doc.get(key, default)
    if not isinstance(value, bool):
        raise InputError(src, key, f"expected true or false, got {describe(value)}")
    return value


def _int(doc, key, src, default, minimum) -> int:
    value = doc.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int):
        raise InputError(src, key, f"expected a whole number, got {describe(value)}")
    if value < minimum:
        raise InputError(src, key, f"expected a whole number >= {minimum}, got {value}")
    return value


def _string_list(doc, key, src) -> list[str]:
    value = doc[key]
    if not isinstance(value, list) or not value or not all(isinstance(v, str) and v for v in value):
        raise InputError(src, key, f"expected a non-empty array of names, got {describe(value)}")
    return list(value)


def _table(doc, key, src) -> dict:
    value = doc.get(key, {})
    if not isinstance(value, dict):
        raise InputError(src, key, f"expected a table, got {describe(value)}")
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
        raise InputError(src, where, f"expected an array of values, got {describe(values)}")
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
            raise InputError(src, where, f"expected numbers, strings or booleans, got {describe(v)}")
    if kinds == {"int", "float"}:
        values, kinds = [float(v) for v in values], {"float"}
    if len(kinds) > 1:
        raise InputError(src, where, f"expected values of one type, got {', '.join(sorted(kinds))}")
    if len(set(values)) != len(values):
        dup = next(v for v in values if values.count(v) > 1)
        raise InputError(src, where, f"expected distinct values, {dup!r} is given twice")
    return tuple(values), kinds.pop()

