"""Named layouts: the one definition of a component's parameter, state or signal vector.

Compiled code works on flat float64 arrays; people and the rest of the code work with names. A
:class:`Layout` is the bridge, defined once per vector next to the code that uses it::

    PARAMS = Layout("pid.params", ("kp", "ki", "kd", "tf", "u_max", "velocity_feedback", "dt"))
    KP, KI, KD, TF, UMAX, VFB, TS = PARAMS.indices      # constants the compiled kernel indexes with
    p = PARAMS.pack(kp=1.0, ki=0.0, ...)                 # every name, nothing else (KeyError otherwise)
    PARAMS.unpack(p)["kd"]                               # and back

``pack`` refuses missing and unknown names, so the order lives in one place only.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np


class Layout:
    """An ordered set of names for the slots of a float64 vector (see the module docstring)."""

    __slots__ = ("name", "names", "_index")

    def __init__(self, name: str, names: tuple[str, ...]):
        if len(set(names)) != len(names):
            raise ValueError(f"{name}: duplicate names in {names}")
        self.name = name
        self.names = tuple(names)
        self._index = {n: i for i, n in enumerate(self.names)}

    def __len__(self) -> int:
        return len(self.names)

    def __contains__(self, name: str) -> bool:
        return name in self._index

    @property
    def indices(self) -> tuple[int, ...]:
        """The slot numbers, in order (unpack them into module constants for compiled code)."""
        return tuple(range(len(self.names)))

    def index(self, name: str) -> int:
        try:
            return self._index[name]
        except KeyError:
            raise KeyError(f"{self.name} has no slot {name!r}; slots: {', '.join(self.names)}") from None

    def pack(self, values: Mapping[str, float] | None = None, /, **kw: float) -> np.ndarray:
        """A new vector from every name's value (None stands for inf: 'no limit')."""
        given = {**(values or {}), **kw}
        unknown = set(given) - set(self.names)
        missing = [n for n in self.names if n not in given]
        if unknown or missing:
            raise KeyError(f"{self.name}: unknown {sorted(unknown)}, missing {missing}")
        return np.array([math.inf if given[n] is None else float(given[n]) for n in self.names], dtype=np.float64)

    def zeros(self) -> np.ndarray:
        return np.zeros(len(self.names))

    def unpack(self, array) -> dict[str, float]:
        """Name -> value of a vector laid out by this layout."""
        if len(array) != len(self.names):
            raise ValueError(f"{self.name}: expected {len(self.names)} values, got {len(array)}")
        return {n: float(v) for n, v in zip(self.names, array, strict=True)}

    def __repr__(self) -> str:
        return f"Layout({self.name!r}, {self.names})"
