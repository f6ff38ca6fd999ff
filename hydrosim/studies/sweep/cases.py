"""The cases of a sweep: the seeded Monte Carlo distributions, the expansion of grid points x draws x
controller labels into :class:`Case` s, and their ids.

Cases: for each grid point (in file order, the last axis fastest), for each draw, for each controller
label. Draws are made once, in the parent: ``numpy.random.default_rng(seed)``, the ``[mc]`` axes in file
order, each as one vector of ``samples`` draws, then (with ``reseed``) ``samples`` integer seeds; the
same draws are used at every grid point and for every controller (paired comparisons). A case's id is
the first 16 hex digits of the sha256 of the canonical JSON of the base scenario document, the
overrides, the joint, the label, the controller and the case's values.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from hydrosim.studies.sweep.spec import SweepSpec

DISTRIBUTIONS = {"uniform": ("low", "high"), "normal": ("mean", "sigma"), "loguniform": ("low", "high")}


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
                "pd": self.pd, "overrides": dict(spec.overrides), "values": dict(self.values),
                "allow_code": spec.allow_code}



def draws(spec: SweepSpec) -> list[dict[str, Any]]:
    """The Monte Carlo values of each draw (one empty dict when there are no draws)."""
    if not spec.samples:
        return [{}]
    rng = np.random.default_rng(spec.seed)
    columns = {key: d.draw(rng, spec.samples) for key, d in spec.mc.items()}
    if spec.reseed:
        columns["seed"] = [int(s) for s in rng.integers(0, 2**31 - 1, spec.samples)]
    return [{key: col[i] for key, col in columns.items()} for i in range(spec.samples)]


def expand(spec: SweepSpec) -> list[Case]:
    """Every case: for each grid point (the last axis fastest), for each draw, for each controller label."""
    all_draws = spec.draws()
    grid_points = list(itertools.product(*spec.grid.values()))
    out = []
    for g, point in enumerate(grid_points):
        grid_values = dict(zip(spec.grid, point, strict=True))
        for d, draw in enumerate(all_draws):
            values = {**grid_values, **draw}
            for label, controller, pd in spec.labels:
                cid = case_id(spec.base_doc, spec.overrides, spec.joint, label, controller, pd, values)
                out.append(Case(len(out), cid, label, controller, pd, g if spec.grid else None,
                                d if spec.samples else None, values))
    return out


def case_id(base_doc, overrides, joint: str, label: str, controller: str, pd: str | None,
            values: Mapping[str, Any]) -> str:
    doc = {"scenario": base_doc, "overrides": dict(overrides), "joint": joint, "label": label,
           "controller": controller, "pd": pd, "values": dict(values)}
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"), allow_nan=False, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]
