"""The one table of fault kinds: what the validator (:mod:`hydrosim.core.faults`), the pipeline and the tests read.

Each kind is one :class:`FaultKind` declaration, registered by its family's module (:mod:`.sensor_faults`,
:mod:`.command_faults`, :mod:`.edge_faults`) with :func:`register`. A declaration says:

- ``kind`` (the scenario's string), ``code`` (the pipeline's number, unique), ``acts`` (``sensor``, ``actuator``
  or ``plant``) and ``changes``: the trace signal of the joint it changes (``y``, ``applied``, ``spool``, ...).
- ``stage``: where the pipeline runs it. ``measurement``: per sample on the measurement y, compiled
  (``per_sample(on, y, spec, state, ring, draws) -> y``, rows of :data:`FAULT_SPEC` and :data:`FAULT_STATE`);
  ``command``: per sample on the command u, compiled (``per_sample(on, u, spec, state) -> u``); ``edge``: in
  Python at its window's edges, between rows (``switch(joint_faults, active)``).
- its value: ``value`` = the bounds of the ``value`` key (keyword arguments of
  :func:`hydrosim.core.validate.number`, or a function of the :class:`FaultContext` giving them), None for a
  kind without one; ``keys``: other keys it takes (with their defaults); ``requires``: a function of the
  context giving the reason the kind cannot be put on that joint (None when it can), ``check``: the same for a
  validated value; ``log_value``: what its trace column reads while it is active; ``example``: values that
  make it act visibly (the tests put every kind in a run with them).
- its state: ``draws(rng, value, n)``, the seeded random draws it uses (one per sample of the joint), and
  ``ring(value)``, the history length it keeps.

A kind the pipeline cannot run is refused when it is registered (no compiled function for a per-sample stage, no
switch for an edge kind, a code or kind already taken, or the pipeline's dispatchers already composed:
:func:`freeze`), so nothing registered does nothing.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from controllers.layout import Layout

#: one row per fault of a run (the pipeline's ``FS``); ``stage``: :data:`STAGES` index
FAULT_SPEC = Layout("fault.spec", ("code", "stage", "start", "end", "value", "log_value", "ring", "ring_size"))
F_CODE, F_STAGE, F_START, F_END, F_VALUE, F_LOG, F_RING, F_RSIZE = FAULT_SPEC.indices
#: one row per fault, changing during the run (the pipeline's ``FST``)
FAULT_STATE = Layout("fault.state", ("stage", "has_stage", "count", "write", "draw"))
FS_STAGE, FS_HAS, FS_COUNT, FS_WRITE, FS_DRAW = FAULT_STATE.indices

STAGES = ("measurement", "command", "edge")
STAGE_MEASUREMENT, STAGE_COMMAND, STAGE_EDGE = range(len(STAGES))
ACTS = ("sensor", "actuator", "plant")


@dataclass(frozen=True)
class FaultContext:
    """What a fault kind may need to know about the joint it is put on."""

    joint: str
    actuator_kind: str
    controller_cls: type
    plant: str
    hydraulics: Any = None  # the joint's ValveCylinderParams (servo_valve joints)


@dataclass(frozen=True)
class FaultKind:
    """One fault kind (see the module docstring)."""

    kind: str
    code: int
    acts: str
    stage: str
    changes: str
    value: Mapping[str, Any] | Callable[[FaultContext], Mapping[str, Any]] | None = None
    keys: Mapping[str, float] = field(default_factory=dict)
    requires: Callable[[FaultContext], str | None] | None = None
    check: Callable[[float, FaultContext], str | None] | None = None
    log_value: Callable[[Any], float] | None = None
    draws: Callable[[Any, float, int], Any] | None = None
    ring: Callable[[float], int] | None = None
    per_sample: Callable | None = None
    switch: Callable | None = None
    #: a table of the kind's keys (besides kind, start, end) that makes it visibly act in a run (docs, tests)
    example: Mapping[str, float] = field(default_factory=dict)
    doc: str = ""

    def bounds(self, ctx: FaultContext) -> Mapping[str, Any]:
        """The bounds of the ``value`` key on the joint of ``ctx``."""
        return self.value(ctx) if callable(self.value) else dict(self.value or {})

    @property
    def integer(self) -> bool:
        """Whether the value is an integer (a count)."""
        return isinstance(self.value, Mapping) and bool(self.value.get("integer"))

    def logged(self, spec) -> float:
        """The trace column's value of an active fault ``spec`` of this kind."""
        return float(self.log_value(spec)) if self.log_value is not None else float(spec.value)


_TABLE: dict[str, FaultKind] = {}
_frozen: list[str] = []


def register(kind: FaultKind) -> FaultKind:
    """Add ``kind`` to the table; ValueError if the pipeline could not run it (see the module docstring)."""
    problems = []
    if kind.acts not in ACTS:
        problems.append(f"acts must be one of {ACTS}, got {kind.acts!r}")
    if kind.stage not in STAGES:
        problems.append(f"stage must be one of {STAGES}, got {kind.stage!r}")
    elif kind.stage != "edge" and not callable(kind.per_sample):
        problems.append(f"a {kind.stage} fault needs its compiled per_sample function")
    elif kind.stage == "edge" and not callable(kind.switch):
        problems.append("an edge fault needs its switch function")
    if kind.acts == "sensor" and kind.stage != "measurement":
        problems.append("a sensor fault acts on the measurement (stage 'measurement')")
    if kind.kind in _TABLE:
        problems.append("the kind is registered already")
    if isinstance(kind.code, bool) or not isinstance(kind.code, int) or kind.code < 0:
        problems.append(f"code must be an integer >= 0, got {kind.code!r}")
    elif any(k.code == kind.code for k in _TABLE.values()):
        problems.append(f"code {kind.code} is taken")
    if _frozen and not problems:
        problems.append(f"the table is closed ({_frozen[0]}): declare the kind in a module the pipeline imports")
    if problems:
        raise ValueError(f"fault kind {kind.kind!r} refused: " + "; ".join(problems))
    _TABLE[kind.kind] = kind
    return kind


def freeze(reason: str) -> None:
    """Close the table (the compiled dispatchers are composed from it): later registrations are refused."""
    if not _frozen:
        _frozen.append(reason)


def table() -> Mapping[str, FaultKind]:
    """Every registered kind, by kind string, in code order."""
    return dict(sorted(_TABLE.items(), key=lambda kv: kv[1].code))


def get(kind: str) -> FaultKind:
    return _TABLE[kind]


def kinds(*, acts: str | None = None, stage: str | None = None) -> tuple[FaultKind, ...]:
    """The registered kinds (optionally of one ``acts`` or ``stage``), in code order."""
    return tuple(k for k in table().values() if (acts is None or k.acts == acts)
                 and (stage is None or k.stage == stage))
