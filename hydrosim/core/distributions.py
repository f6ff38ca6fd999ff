"""Seeded distributions of a value: their names and parameters, their validation from a table, their draws.

Used by the sweeps' Monte Carlo axes (``[mc]``, :mod:`hydrosim.studies.sweep`) and by the Gymnasium
environments' variations (:mod:`hydrosim.envs`); docs/sweeps.md describes the tables. A distribution table is
``{ dist = "uniform", low = ..., high = ... }``, ``{ dist = "normal", mean = ..., sigma = ... }`` or
``{ dist = "loguniform", low = ..., high = ... }`` (``log-uniform`` and ``log_uniform`` are accepted names).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from hydrosim.core import libm
from hydrosim.core.validate import check_choice, check_keys, describe
from hydrosim.errors import InputError

#: distribution name -> its two parameters
DISTRIBUTIONS = {"uniform": ("low", "high"), "normal": ("mean", "sigma"), "loguniform": ("low", "high")}
ALIASES = {"log-uniform": "loguniform", "log_uniform": "loguniform"}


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
            x = libm.exp(rng.uniform(math.log(self.a), math.log(self.b), n))  # the same bits on every CPU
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


def draws(mc: Mapping[str, Distribution], samples: int, seed: int, reseed: bool = False) -> list[dict[str, Any]]:
    """The values of ``samples`` draws (one empty dict when there are none): ``numpy.random.default_rng(seed)``,
    the distributions of ``mc`` in order, each as one vector of ``samples`` draws, then (with ``reseed``)
    ``samples`` integer seeds under the key ``seed``."""
    if not samples:
        return [{}]
    rng = np.random.default_rng(seed)
    columns = {key: d.draw(rng, samples) for key, d in mc.items()}
    if reseed:
        columns["seed"] = [int(s) for s in rng.integers(0, 2**31 - 1, samples)]
    return [{key: col[i] for key, col in columns.items()} for i in range(samples)]


def parse_distribution(spec, where: str, src: str) -> Distribution:
    """A distribution table (``{ dist = "uniform", low = ..., high = ... }``, ``normal``: ``mean``, ``sigma``;
    ``loguniform``) validated into a :class:`Distribution` (also used by the Gymnasium environments)."""
    if not isinstance(spec, dict):
        raise InputError(src, where, f"expected a distribution table {{ dist = \"uniform\", low = ..., high = ... }}, "
                                     f"got {describe(spec)}")
    name = spec.get("dist")
    if not isinstance(name, str):
        raise InputError(src, f"{where}.dist", f"expected a distribution name, got {describe(name)}")
    name = ALIASES.get(name, name)
    check_choice(name, DISTRIBUTIONS, f"{where}.dist", src, "distribution")
    params = DISTRIBUTIONS[name]
    check_keys(spec, ("dist", *params), where, src)
    vals = []
    for p in params:
        if p not in spec:
            raise InputError(src, f"{where}.{p}", f"missing value (a {name} distribution needs {' and '.join(params)})")
        v = spec[p]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InputError(src, f"{where}.{p}", f"expected a finite number, got {describe(v)}")
        vals.append(float(v))
    a, b = vals
    if name in ("uniform", "loguniform") and not a < b:
        raise InputError(src, f"{where}.high", f"expected high > low, got low = {a:g}, high = {b:g}")
    if name == "loguniform" and not a > 0:
        raise InputError(src, f"{where}.low", f"expected low > 0 for a log-uniform distribution, got {a:g}")
    if name == "normal" and not b > 0:
        raise InputError(src, f"{where}.sigma", f"expected sigma > 0, got {b:g}")
    return Distribution(name, a, b)
