"""The controller interface: what every control law in this package provides.

A controller is a discrete-time system with an explicit sample period. Once per sample instant the
testbed calls :meth:`Controller.update` with the time, the measured joint position and the reference
(x_d, x_d', x_d''); the returned joint torque command is held (zero-order hold) until the next sample.
Nothing here knows about MuJoCo: a law can be driven by a few lines of numpy plant just as well.

Units: time in s, positions in rad, velocities in rad/s, accelerations in rad/s^2, torques in N m.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import fields
from types import MappingProxyType
from typing import Any, ClassVar

import numpy as np

from .keys import check_known
from .law_layouts import EMPTY
from .layout import Layout


class GainError(ValueError):
    """A gain that is unknown, of the wrong type, or outside its valid range.

    ``name`` is the gain's key (as written in a scenario file); ``expected`` says what was expected.
    """

    def __init__(self, name: str, expected: str):
        super().__init__(f"{name}: {expected}")
        self.name = name
        self.expected = expected


def check_finite(name: str, value: Any) -> float:
    """Return ``value`` as a float, or raise :class:`GainError` if it is not a finite real number."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise GainError(name, f"expected a number, got {type(value).__name__}")
    value = float(value)
    if not math.isfinite(value):
        raise GainError(name, f"expected a finite number, got {value}")
    return value


def gains_from_mapping(cls: type, values: Mapping[str, Any], defaults: Mapping[str, Any] | None = None):
    """Build the frozen gains dataclass ``cls`` from a mapping, rejecting unknown keys.

    Numbers are checked finite; booleans must be booleans. The dataclass's ``__post_init__`` checks ranges.
    """
    check_known(values, [f.name for f in fields(cls)], GainError, "gain")
    kwargs: dict[str, Any] = {**(defaults or {}), **values}
    for f in fields(cls):
        if f.name not in kwargs:
            continue
        v = kwargs[f.name]
        if f.type in ("bool", bool):
            if not isinstance(v, bool):
                raise GainError(f.name, f"expected true or false, got {v!r}")
        elif f.type in ("float", float):
            kwargs[f.name] = check_finite(f.name, v)
        elif f.type in ("float | None", "None | float"):
            if v is not None:
                kwargs[f.name] = check_finite(f.name, v)
    return cls(**kwargs)


class Controller:
    """Base class of the joint controllers.

    Subclasses set ``name``, ``signal_names`` (the fixed, ordered names of the internal signals they
    expose for logging) and ``needs_velocity`` (True for full-state laws that use the measured velocity),
    and implement :meth:`reset` and :meth:`update`. A controller is built as ``cls(gains, dt)``; ``dt`` is
    its sample period in s and must equal the joint's ``control_dt`` (the testbed checks it).

    ``update(t, y, xd, xd_dot, xd_ddot, y_dot)``:
      t: sample time in s; y: measured position in rad; xd, xd_dot, xd_ddot: reference in rad, rad/s,
      rad/s^2; y_dot: measured velocity in rad/s. Position-only laws (the observer-based ones) never use
      ``y_dot`` to compute the torque; they may use it to log signals defined on the true state (e.g. s).
      Returns the joint torque command in N m.

    Signals: inside ``update`` a law calls :meth:`publish` with the values of its ``signal_names``; the
    testbed logs them as trace columns ``<joint>/<signal>`` at every sample.
    """

    name: ClassVar[str] = "controller"
    signal_names: ClassVar[tuple[str, ...]] = ()
    needs_velocity: ClassVar[bool] = False

    def __init__(self) -> None:
        self._signals: dict[str, float] = {k: 0.0 for k in self.signal_names}
        self._view = MappingProxyType(self._signals)

    @property
    def signals(self) -> Mapping[str, float]:
        """A read-only view of the internal signals after the last update (names: ``signal_names``)."""
        return self._view

    def publish(self, **values: float) -> None:
        """Set internal signals for logging (names from ``signal_names``; KeyError for any other name)."""
        for key, value in values.items():
            if key not in self._signals:
                raise KeyError(f"{type(self).__name__}.publish: {key!r} is not one of signal_names "
                               f"{tuple(self.signal_names)}")
            self._signals[key] = float(value)

    def reset(self, t0: float, y0: float, y_dot0: float = 0.0) -> None:  # pragma: no cover - interface
        """Reset the internal state for a run starting at time ``t0`` s from position ``y0`` rad."""
        raise NotImplementedError

    def update(self, t: float, y: float, xd: float, xd_dot: float, xd_ddot: float,
               y_dot: float = 0.0) -> float:  # pragma: no cover - interface
        raise NotImplementedError

    def warnings(self) -> list[str]:
        """Conditions of the paper that this controller's gains break (empty when none)."""
        return []


class ArraySignals(Mapping):
    """A read-only mapping name -> float over a float64 array that a law's kernel writes in place."""

    __slots__ = ("_names", "_index", "_array")

    def __init__(self, names: tuple[str, ...], array):
        self._names = names
        self._index = {n: i for i, n in enumerate(names)}
        self._array = array

    def __getitem__(self, name: str) -> float:
        return float(self._array[self._index[name]])

    def __iter__(self):
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)

    def values(self):
        return tuple(self._array.tolist())

    def index(self, name: str) -> int:
        try:
            return self._index[name]
        except KeyError:
            raise KeyError(f"{name!r} is not one of the signal names {self._names}") from None


class KernelController(Controller):
    """A controller whose law is a function of :mod:`controllers.kernels` on three float64 vectors, each laid
    out by a :class:`~controllers.layout.Layout` of that module: :attr:`params` (``params_layout``),
    :attr:`state` (``state_layout``) and :attr:`signal_values` (in ``signal_names`` order). ``kernel``
    names the law in :data:`controllers.kernels.LAWS`. The testbed's compiled pipeline runs the same law
    on copies of these vectors and hands the final state and signals back at the end of a run."""

    kernel: ClassVar[str] = ""
    params_layout: ClassVar[Layout] = EMPTY
    state_layout: ClassVar[Layout] = EMPTY

    def __init__(self) -> None:
        super().__init__()
        #: the law's signals, in ``signal_names`` order (written by the kernel)
        self.signal_values = np.zeros(len(self.signal_names))
        self._view = ArraySignals(tuple(self.signal_names), self.signal_values)
        #: the law's parameters (``params_layout``) and state (``state_layout``)
        self.params = self.params_layout.zeros()
        self.state = self.state_layout.zeros()

    def publish(self, **values: float) -> None:
        for key, value in values.items():
            self.signal_values[self._view.index(key)] = float(value)
