"""The actuator interface, the declaration of an actuator kind, and the helpers the kinds share.

An actuator kind is one module of :mod:`hydrosim.core.actuators`: its :class:`Actuator` subclass and one
:class:`ActuatorKind` declaration registered with :func:`register`. The declaration is what the sample pipeline
reads: the kind's ``code``, its named ``params`` and ``state`` layouts (one row each per joint, packed from
:meth:`Actuator.declare`), the ``signals`` it logs per row, and its compiled functions, with these signatures
(``i``: the joint's row in ``AP``/``AS``, the run's actuator params and state, each row laid out by the joint's
kind; rows, not views of them, so that a step creates no array: each returns True, or False when the actuator
diverged):

- ``command(i, AP, AS, u, ctrl)``: at each of the joint's samples, the held command u (N m);
- ``step(i, AP, AS, VS, VC, dt, ctrl, ten_length, ten_velocity, ten_J)``: at the start of each physics step
  (``VS``/``VC``: the kinds' own storage rows, e.g. the valve-cylinder's state and constants);
- ``after(i, AP, AS)``: after each physics step;
- ``record(i, AP, AS, PHYS, k, first)``: the kind's signals of row k into ``PHYS[i, first + <signal>, k]`` (in
  ``signals`` order).

``coupled``: on a power unit, the kind's per-step work is the hydraulic coupling's
(:mod:`hydrosim.core.hydraulics.coupling`), not ``step``. A kind the pipeline cannot run (a function missing,
a code taken, the signals and record not matching, the pipeline's dispatch already composed) is refused when it
is registered. Nothing here imports the pipeline.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from controllers.jit import jitable
from controllers.layout import Layout
from hydrosim.core.validate import check_keys, string
from hydrosim.errors import InputError


class Actuator:
    """Interface of an actuator on one joint (see the module docstring).

    A kind is one module of this package: its class (the data: it validates its table, adds itself to the
    MjSpec, resolves its ids in the compiled model (:meth:`bind`), sets its initial state (:meth:`reset`) and
    gives the values of its parameter and state vectors by name (:meth:`declare`)) and its
    :class:`ActuatorKind` declaration (code, layouts, signals, compiled functions), which the sample pipeline
    reads and dispatches on (:mod:`hydrosim.core.pipeline`).
    """

    kind: ClassVar[str] = ""
    keys: ClassVar[tuple[str, ...]] = ("kind",)
    #: names of the signals the actuator logs per sample (trace columns ``<joint>/<name>``)
    signal_names: tuple[str, ...] = ()

    def __init__(self, joint: str, params: Mapping[str, Any]):
        self.joint = joint
        self.params = dict(params)

    def fresh(self) -> Actuator:
        """A new, unbound instance with the same parameters (one per run: it may hold state)."""
        return type(self)(self.joint, self.params)

    def reset(self, model, data) -> None:
        """Called once at the start of a run, after the initial state is set (mj_forward done)."""

    def declare(self) -> tuple[dict[str, float], dict[str, float]]:
        """(params, state): every slot of its kind's ``params`` and ``state`` layouts, by name (after
        :meth:`reset`)."""
        return {}, {}

    @property
    def ctrl_id(self) -> int:
        """The index of its MuJoCo actuator in ``data.ctrl`` (after :meth:`bind`)."""
        return int(self._id)

    def divergence(self) -> str:
        """What diverged, when its compiled step reported it (a run's message)."""
        return "actuator state diverged"

    def events(self) -> dict[str, int]:
        """Event counters of the run so far (e.g. saturation, cavitation, end-stop hits)."""
        return {}

    @classmethod
    def parse(cls, joint: str, table: Mapping[str, Any], path: str, source: str, **context) -> Actuator:
        check_keys(table, cls.keys, path, source)
        return cls(joint, cls.validate(table, path, source, **context))

    @classmethod
    def validate(cls, table, path, source, **context) -> dict[str, Any]:
        return {}

    def add_to_spec(self, spec) -> None:
        """Add this actuator's MuJoCo actuator(s) to ``spec`` (an MjSpec) before compilation."""

    def bind(self, model, data) -> None:
        """Resolve ids in the compiled model."""

    def model_key(self) -> tuple:
        """What :meth:`add_to_spec` puts in the model (hashable): the key of the compiled-model cache
        (:mod:`hydrosim.core.model_cache`). By default the kind, the joint and every parameter."""
        return (self.kind, self.joint, tuple(sorted(self.params.items())))

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, **{k: v for k, v in self.params.items() if v is not None}}

    def __eq__(self, other) -> bool:
        return type(other) is type(self) and (other.joint, other.params) == (self.joint, self.params)

    def __hash__(self) -> int:
        return hash((type(self), self.joint, tuple(sorted(self.params.items()))))


@dataclass(frozen=True)
class ActuatorKind:
    """One actuator kind (see the module docstring)."""

    kind: str
    code: int
    cls: type
    params: Layout
    state: Layout
    command: Callable
    step: Callable
    after: Callable
    record: Callable
    signals: Layout | None = None
    coupled: bool = False
    #: builds what the kind's compiled functions call (a compiled kernel), run by the pipeline before it composes
    #: its dispatch, so that loading a scenario (which reads the declarations) imports no numba
    prepare: Callable | None = None


@jitable(inline=True)
def no_step(i, AP, AS, VS, VC, dt, ctrl, ten_length, ten_velocity, ten_J):
    """No per-step work."""
    return True


@jitable(inline=True)
def no_after(i, AP, AS):
    """Nothing after a physics step."""
    return True


@jitable(inline=True)
def no_record(i, AP, AS, PHYS, k, first):
    """No signals."""
    return True


_TABLE: dict[str, ActuatorKind] = {}
_frozen: list[str] = []


def register(decl: ActuatorKind) -> ActuatorKind:
    """Add an actuator kind; ValueError if the pipeline could not run it (see the module docstring)."""
    problems = []
    for name in ("command", "step", "after", "record"):
        if not callable(getattr(decl, name)):
            problems.append(f"its {name} function is missing")
    if decl.kind in _TABLE:
        problems.append("the kind is registered already")
    if isinstance(decl.code, bool) or not isinstance(decl.code, int) or decl.code < 0:
        problems.append(f"code must be an integer >= 0, got {decl.code!r}")
    elif any(k.code == decl.code for k in _TABLE.values()):
        problems.append(f"code {decl.code} is taken")
    if not (isinstance(decl.cls, type) and issubclass(decl.cls, Actuator)) or decl.cls.kind != decl.kind:
        problems.append("cls must be its Actuator subclass, with this kind")
    elif tuple(decl.cls.signal_names) != (decl.signals.names if decl.signals is not None else ()):
        problems.append("the class's signal_names are not its signals layout")
    if (decl.signals is not None) == (decl.record is no_record):
        problems.append("a kind with signals records them (and one without has no record function)")
    if _frozen and not problems:
        problems.append(f"the table is closed ({_frozen[0]}): declare the kind in a module of hydrosim.core.actuators")
    if problems:
        raise ValueError(f"actuator kind {decl.kind!r} refused: " + "; ".join(problems))
    _TABLE[decl.kind] = decl
    return decl


def freeze(reason: str) -> None:
    """Close the table (the compiled dispatch is composed from it): later registrations are refused."""
    if not _frozen:
        _frozen.append(reason)


def kinds() -> tuple[ActuatorKind, ...]:
    """Every registered kind, in code order."""
    return tuple(sorted(_TABLE.values(), key=lambda k: k.code))


def declaration(kind: str) -> ActuatorKind:
    return _TABLE[kind]


def add_motor(spec, name: str, target: str, *, tendon: bool):
    """A MuJoCo motor actuator (force or torque = ctrl) on a joint or a tendon."""
    import mujoco

    act = spec.add_actuator()
    act.name = name
    act.trntype = mujoco.mjtTrn.mjTRN_TENDON if tendon else mujoco.mjtTrn.mjTRN_JOINT
    act.target = target
    act.set_to_motor()
    return act


def cylinder_tendon(table, path: str, source: str, tendons, default_tendon, what: str) -> str:
    """The cylinder tendon an actuator acts on (``tendon`` key or the joint's), checked against the model."""
    tendon = string(table, "tendon", path, source, default_tendon or "")
    if not tendon or tendon not in tendons:
        have = ", ".join(tendons) or "none"
        raise InputError(source, f"{path}.tendon" if "tendon" in table else f"{path}.kind",
                         f"{what} needs a cylinder tendon on this joint; tendons in the model: {have}")
    return tendon


def tendon_jacobian_index(model, tendon: int, dof: int) -> int | None:
    """Index of dL_tendon/dq_dof in MuJoCo's sparse ``data.ten_J``, or None where the entry is not stored.

    The sparsity structure is the model's (``ten_J_rowadr``/``ten_J_rownnz``/``ten_J_colind``) and fixed for a
    run, but which entries it stores is MuJoCo's choice: 4.0 keeps every dof of the tendon's kinematic chain,
    4.1 and later prune the structural zeros (a yaw joint that does not change a cylinder's length). An entry
    that is not stored is zero at every configuration.
    """
    row = int(model.ten_J_rowadr[tendon])
    cols = [int(c) for c in model.ten_J_colind[row: row + int(model.ten_J_rownnz[tendon])]]
    return row + cols.index(dof) if dof in cols else None


def moment_arm_index(model, tendon: int, joint: int) -> int:
    """Index of a cylinder tendon's moment arm about its joint in ``data.ten_J``.

    A tendon whose length does not depend on the joint it is meant to drive has no moment arm about it, on
    any layout MuJoCo chooses: a ValueError naming the tendon and the joint.
    """
    dof = int(model.jnt_dofadr[joint])
    k = tendon_jacobian_index(model, tendon, dof)
    if k is None:
        raise ValueError(f"tendon {model.tendon(tendon).name} does not depend on joint {model.joint(joint).name} "
                         f"(dof {dof}): it has no moment arm about it")
    return k


