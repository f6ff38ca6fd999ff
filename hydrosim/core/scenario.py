"""Scenario files: TOML read with the standard library, validated into an immutable :class:`Scenario`.

A scenario file (all SI: s, rad, N m)::

    name = "elbow_step"          # run name (letters, digits, _ - .)
    duration = 3.0               # s, > 0
    physics_dt = 0.001           # s, > 0 (MuJoCo's timestep)
    seed = 0                     # integer >= 0: every random draw of the run derives from it
    integrator = "implicitfast"  # euler | rk4 | implicit | implicitfast (default implicitfast)

    [plant]
    model = "arm"                # arm | mass_damper; parameters: see hydrosim.core.plants

    [default]                    # joints the file does not name: controller, control_dt, gains
    controller = "pid"

    [joints.elbow]
    controller = "pid"           # a registry name or "package.module:Class"
    control_dt = 0.001           # s, an integer multiple of physics_dt (default physics_dt)
    initial = { q = 0.0, qd = 0.0 }   # rad, rad/s (default: the model's home keyframe)
    [joints.elbow.gains]         # the controller's gains (names as in the controller's Gains)
    [joints.elbow.gains_for.pdsmcspo]  # the gains this joint uses when it is swapped to another controller
    [joints.elbow.observer]      # optional: a sliding perturbation observer (``spo`` gains) watching the
                                 # joint whatever its controller; its signals are logged as obs_<signal>
    [joints.elbow.reference]     # a signal (hydrosim.core.signals); default: constant initial angle
    [joints.elbow.disturbance]   # a signal, torque in N m added at the joint; default none
    [joints.elbow.actuator]      # kind = "torque" | "cylinder" (hydrosim.core.actuators)
    [joints.elbow.sensor]        # noise_sd (rad, >= 0), quantization (rad, >= 0)
    [[joints.elbow.faults]]      # faults injected in time windows: see hydrosim.core.faults
    # joints.elbow.computation_delay = 1   # the command acts d samples late (0 = none, the default; d <= 8)

Overrides (``--set key.path=value``) are applied to the document before validation; values are
parsed as TOML values, and a value that is not valid TOML is taken as a string. Every problem raises
:class:`~hydrosim.errors.InputError` naming the file, the key path and what was expected.

The loaded :class:`Scenario` keeps its resolved document (overrides applied, defaults filled in) as a
TOML string, written next to every run as ``scenario.toml``; re-loading that file gives the same run.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import tomli_w

import controllers as controller_pkg
from controllers.base import GainError, gains_from_mapping
from hydrosim import bundled
from hydrosim.core.actuators import ACTUATORS, Actuator
from hydrosim.core.budget import MAX_STEPS, check_footprint
from hydrosim.core.delay import MAX_COMPUTATION_DELAY
from hydrosim.core.faults import parse_faults
from hydrosim.core.overrides import apply_controller_swaps, set_path
from hydrosim.core.plants import PLANTS, PlantModel
from hydrosim.core.signal_check import check_signal
from hydrosim.core.signals import Constant, Signal, parse_signal, signal_to_dict
from hydrosim.core.validate import boolean, check_choice, check_keys, check_number, number, read_toml, string, table
from hydrosim.errors import InputError

INTEGRATORS = ("euler", "rk4", "implicit", "implicitfast")
TOP_KEYS = ("name", "description", "duration", "physics_dt", "seed", "integrator", "plant", "default", "joints",
            "hydraulics")
JOINT_KEYS = ("controller", "control_dt", "initial", "gains", "gains_for", "observer", "reference", "disturbance",
              "actuator", "sensor", "faults", "computation_delay")
DEFAULT_KEYS = ("controller", "control_dt", "gains")
#: the tables of a joint an environment's variations change: Scenario.replace validates only these again
DERIVED_TABLES = ("initial", "reference", "disturbance", "actuator", "sensor")
#: relative tolerance when checking that a control period is a whole multiple of the physics step
_MULTIPLE_RTOL = 1e-9
#: bounds of what a run may be asked, decided at load (the reliability page, docs/reliability.md, says why;
#: the size of the run itself: hydrosim.core.budget): angles (initial q, reference) in rad, initial velocities
#: in rad/s, the smallest quantization step in rad, the smallest inertia J in kg m^2
MAX_ANGLE = 1e3
MAX_RATE = 1e4
MIN_QUANTUM = 1e-12
MIN_INERTIA = 1e-6


@dataclass(frozen=True)
class SensorSpec:
    """Position sensor of a joint: additive Gaussian noise (sd in rad), then quantization (step in rad)."""

    noise_sd: float = 0.0
    quantization: float = 0.0


@dataclass(frozen=True)
class JointSpec:
    """One joint's part of a scenario (immutable)."""

    name: str
    controller: str
    controller_cls: type
    gains: Any  # the controller's frozen Gains dataclass
    control_dt: float  # s
    steps_per_sample: int  # control_dt / physics_dt
    reference: Signal
    disturbance: Signal
    actuator: Actuator
    sensor: SensorSpec
    initial_q: float  # rad
    initial_qd: float  # rad/s
    named: bool  # True if the file names this joint (else it is held by the default controller)
    observer_gains: Any = None  # SPOGains of an observer attached to the joint, or None
    gains_for: MappingProxyType = field(default_factory=lambda: MappingProxyType({}))  # controller -> gains
    faults: tuple = ()  # hydrosim.core.faults.FaultSpec, in the file's order
    #: samples d between a command's computation and its application (0 to MAX_COMPUTATION_DELAY: the command
    #: of sample k acts from sample k + d, as on a controller that computes during the period; 0 N m until then)
    computation_delay: int = 0

    @property
    def nominal_plant(self) -> tuple[float, float] | None:
        """(J, B) the joint's model-based law or observer assumes (kg m^2, N m s/rad), if any."""
        for g in (self.gains, self.observer_gains):
            if g is not None and hasattr(g, "J") and hasattr(g, "B"):
                return float(g.J), float(g.B)
        return None


@dataclass(frozen=True)
class Scenario:
    """A validated, immutable scenario. ``document`` is the resolved TOML text."""

    name: str
    duration: float
    physics_dt: float
    seed: int
    integrator: str
    plant: PlantModel
    plant_params: MappingProxyType
    joints: tuple[JointSpec, ...]
    source: str
    #: the resolved document (overrides applied, defaults filled in) as plain data: :attr:`document` is its TOML
    _resolved: Mapping = field(repr=False)
    #: the document as given (overrides applied, defaults not filled in): :attr:`origin` is its TOML
    _as_given: Mapping | None = field(repr=False, default=None)
    #: the opt-in to import code the document names (``module:Class`` controllers); kept by :meth:`replace`
    allow_code: bool = False
    #: the ``[hydraulics]`` table (:class:`hydrosim.core.hydraulics.circuit.CircuitParams`): the supply the
    #: valve-driven joints share (default: each valve's ideal constant supply) and the oil temperature
    hydraulics: Any = None

    @functools.cached_property
    def document(self) -> str:
        """The resolved document as TOML text (written next to every run as ``scenario.toml``). Made when first
        read: an environment's episode scenario, drawn at every reset, is never written (docs/envs.md, "Speed")."""
        return tomli_w.dumps(self._resolved)

    @functools.cached_property
    def origin(self) -> str:
        """The document as given as TOML text ("" when it cannot be written as TOML): what :meth:`replace`
        starts from. Made when first read, as :attr:`document`."""
        return "" if self._as_given is None else _dumps_origin(self._as_given)

    def joint(self, name: str) -> JointSpec:
        for j in self.joints:
            if j.name == name:
                return j
        raise KeyError(name)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    def data(self) -> dict:
        """The resolved document as a (fresh, mutable) dict."""
        return tomllib.loads(self.document)

    def given(self) -> dict:
        """The document as it was given (a fresh, mutable dict): what :meth:`replace` starts from."""
        return copy.deepcopy(self._given)

    @functools.cached_property
    def _given(self) -> dict:
        """The given document parsed once (an environment's reset replaces a few values of it every episode);
        :meth:`given` hands out copies."""
        return tomllib.loads(self.origin) if self.origin else self.data()

    def replace(self, overrides: Mapping[str, Any] | None = None,
                controllers: Mapping[str, str] | None = None) -> Scenario:
        """A new Scenario with ``key.path -> value`` overrides and ``joint -> controller`` swaps applied.

        They apply to the document as it was given (not to the resolved one), so ``replace`` is the same as
        loading the file with these overrides added: defaults that depend on other values follow them. Overrides of
        only the seed and a named joint's :data:`DERIVED_TABLES` (an environment's variations) validate only the
        tables they change (:func:`_derive`: the same checks, the same Scenario; docs/envs.md, "Speed").
        """
        # without swaps, only the tables along the override paths are copied (set_path writes nothing else)
        doc = _paths_copied(self._given, overrides or {}) if not controllers else self.given()
        apply_controller_swaps(doc, controllers or {}, self.source, self.plant.joints)
        for key, value in (overrides or {}).items():
            set_path(doc, key, value, self.source)
        # doc is this call's own copy; with plain values set into it, nobody else holds a part of it
        owned = all(isinstance(v, (str, int, float, bool)) for v in (overrides or {}).values())
        derived = _derive(self, doc, overrides) if owned and overrides and not controllers else None
        return derived if derived is not None else from_dict(doc, self.source, allow_code=self.allow_code,
                                                             _owned=owned)

    @functools.cached_property
    def _plant_facts(self) -> tuple[dict[str, float], tuple[str, ...]]:
        """(home angles, tendons) of the plant's model file, read once for this scenario: what a Scenario derived
        from it by :meth:`replace` is validated against (the model file is the base's)."""
        return _keyframe_qpos(self.plant), _model_tendons(self.plant)


def load(path: str | Path, overrides: Mapping[str, Any] | None = None,
         controllers: Mapping[str, str] | None = None, *, allow_code: bool = False) -> Scenario:
    """Read, override and validate a scenario file (or a bundled scenario's name: hydrosim.bundled).

    ``allow_code``: see :func:`from_dict` (without it, a ``module:Class`` controller is refused unimported)."""
    if not Path(path).is_file():
        path = bundled.lookup(str(path), bundled.SCENARIO) or path
    source = str(path)
    doc = read_toml(path)
    apply_controller_swaps(doc, controllers or {}, source, _plant_joints(doc, source))
    for key, value in (overrides or {}).items():
        set_path(doc, key, value, source)
    return from_dict(doc, source, allow_code=allow_code)


def _plant_joints(doc, source) -> tuple[str, ...]:
    plant = doc.get("plant")
    if isinstance(plant, dict) and isinstance(plant.get("model"), str) and plant["model"] in PLANTS:
        return PLANTS[plant["model"]].joints
    return tuple(j for p in PLANTS.values() for j in p.joints)


def controller_class(name: str, keypath: str, source: str, allow_code: bool = False) -> type:
    try:
        return controller_pkg.resolve(name, allow_code=allow_code)
    except (controller_pkg.UnknownController, controller_pkg.CodeNotAllowed) as exc:
        raise InputError(source, keypath, exc.message) from None
    except (Exception, SystemExit) as exc:  # a user's module may fail to import in any way, sys.exit included
        raise InputError(source, keypath, f"cannot load controller '{name}': {type(exc).__name__}: {exc}") from None


def build_gains(cls: type, values: Mapping[str, Any], keypath: str, source: str):
    try:
        if hasattr(cls.Gains, "from_mapping"):
            return cls.Gains.from_mapping(values)
        return gains_from_mapping(cls.Gains, values)
    except GainError as exc:
        raise InputError(source, f"{keypath}.{exc.name}", exc.expected) from None
    except (TypeError, ValueError) as exc:
        raise InputError(source, keypath, f"invalid gains: {exc}") from None


def _keyframe_qpos(plant: PlantModel) -> dict[str, float]:
    """Initial joint angles of the plant's home keyframe (zero where there is none), rad."""
    return plant.home()


def _model_tendons(plant: PlantModel) -> tuple[str, ...]:
    """The tendons of the plant's model (file order), which a cylinder actuator can drive."""
    return tuple(plant.info().tendons)


def from_dict(doc: Mapping[str, Any], source: str = "<scenario>", *, allow_code: bool = False,
              _owned: bool = False) -> Scenario:
    """Validate a scenario document (a dict as read from TOML) into a :class:`Scenario`.

    ``allow_code``: a controller named ``"package.module:Class"`` (also as a ``gains_for`` key) is imported;
    without it such a name is an InputError and nothing is imported (a scenario file is data). The document is
    copied first (the Scenario keeps it) unless ``_owned`` (:meth:`Scenario.replace`'s own fresh copy)."""
    doc = dict(doc) if _owned else copy.deepcopy(dict(doc))
    check_keys(doc, TOP_KEYS, "", source)
    name = string(doc, "name", "", source)
    if not re.fullmatch(r"[A-Za-z0-9_\-][A-Za-z0-9_.\-]*", name):  # not '.', '..' or hidden: it names runs/<name>
        raise InputError(source, "name", f"expected letters, digits, '_', '-' or '.' (not first), got {name!r}")
    duration = number(doc, "duration", "", source, exclusive_minimum=0.0)
    physics_dt = number(doc, "physics_dt", "", source, exclusive_minimum=0.0, maximum=0.1)
    seed = number(doc, "seed", "", source, 0, minimum=0, integer=True)
    integrator = string(doc, "integrator", "", source, "implicitfast", choices=INTEGRATORS)
    if duration / physics_dt > MAX_STEPS:
        raise InputError(source, "duration", f"expected at most 5e7 physics steps, got {duration / physics_dt:.3g}")

    plant_table = table(doc, "plant", "", source)
    model_name = string(plant_table, "model", "plant", source, choices=tuple(PLANTS))
    plant = PLANTS[model_name]
    check_keys(plant_table, ("model", *plant.params), "plant", source)
    params: dict[str, Any] = {}
    for key, default in plant.params.items():
        if key == "lock":
            params[key] = _locked_joints(plant_table, plant, source)
        elif isinstance(default, bool):
            params[key] = boolean(plant_table, key, "plant", source, default)
        elif key == "J":
            params[key] = number(plant_table, key, "plant", source, default, minimum=MIN_INERTIA)
        else:
            params[key] = number(plant_table, key, "plant", source, default, minimum=0.0)
    if not plant.xml.is_file():
        raise InputError(source, "plant.model", f"model file of '{model_name}' not found: {plant.xml}")

    default_table = table(doc, "default", "", source, {})
    check_keys(default_table, DEFAULT_KEYS, "default", source)
    if "controller" in default_table:
        default_cls = controller_class(string(default_table, "controller", "default", source),
                                       "default.controller", source, allow_code)
        if "gains" in default_table:
            build_gains(default_cls, table(default_table, "gains", "default", source), "default.gains", source)
    if "control_dt" in default_table:
        number(default_table, "control_dt", "default", source, exclusive_minimum=0.0)
    circuit = _hydraulics(doc, source)
    joints_table = table(doc, "joints", "", source, {})
    for jname in joints_table:
        check_choice(jname, plant.joints, f"joints.{jname}", source, "joint")
        if jname in params.get("lock", ()):
            raise InputError(source, f"joints.{jname}", f"joint '{jname}' is locked by plant.lock")
    home = _keyframe_qpos(plant)
    tendons = _model_tendons(plant)

    joint_specs = []
    resolved_joints: dict[str, Any] = {}
    for jname in plant.joints:
        if jname in params.get("lock", ()):
            continue
        path = f"joints.{jname}"
        named = jname in joints_table
        jt = table(joints_table, jname, "joints", source, {})
        check_keys(jt, JOINT_KEYS, path, source)
        jdef = plant.defaults[jname]
        fallback = default_table if not named else {}
        ctrl_name = string(jt, "controller", path, source, fallback.get("controller", jdef.controller))
        ctrl_cls = controller_class(ctrl_name, f"{path}.controller", source, allow_code)
        if "gains" in jt:
            gains_values = table(jt, "gains", path, source)
            gains_path = f"{path}.gains"
        elif "gains" in fallback:
            gains_values = table(fallback, "gains", "default", source)
            gains_path = "default.gains"
        else:
            gains_values = dict(jdef.gains) if ctrl_name == jdef.controller else {}
            gains_path = f"{path}.gains"
        gains = build_gains(ctrl_cls, gains_values, gains_path, source)
        gains_for_table = table(jt, "gains_for", path, source, {})
        gains_for = {}
        for other in gains_for_table:
            other_cls = controller_class(other, f"{path}.gains_for.{other}", source, allow_code)
            gains_for[other] = _plain(table(gains_for_table, other, f"{path}.gains_for", source))
            build_gains(other_cls, gains_for[other], f"{path}.gains_for.{other}", source)
        observer_gains = None
        if "observer" in jt:
            observer_values = table(jt, "observer", path, source)
            observer_gains = build_gains(controller_pkg.REGISTRY["spo"], observer_values, f"{path}.observer", source)

        if "control_dt" in jt:
            control_dt = number(jt, "control_dt", path, source, exclusive_minimum=0.0)
            dt_path = f"{path}.control_dt"
        elif "control_dt" in fallback:
            control_dt = number(fallback, "control_dt", "default", source, exclusive_minimum=0.0)
            dt_path = "default.control_dt"
        else:
            control_dt, dt_path = physics_dt, f"{path}.control_dt"
        if control_dt > duration:
            raise InputError(source, dt_path, f"expected at most the duration ({duration:g} s), got {control_dt:g} s")
        ratio = control_dt / physics_dt
        steps = round(ratio)
        if steps < 1 or abs(ratio - steps) > _MULTIPLE_RTOL * max(1.0, ratio):
            raise InputError(source, dt_path, f"expected a whole multiple of physics_dt = {physics_dt:g} s, "
                                              f"got {control_dt:g} s ({ratio:.6g} steps)")

        q0, qd0 = _initial(jt, path, source, home.get(jname, 0.0))
        reference, disturbance = _signals(jt, path, source, q0, duration, physics_dt)
        actuator = _actuator(jt, path, source, jname, jdef, tendons, circuit)
        kind = actuator.kind
        sensor = _sensor(jt, path, source)

        faults = (parse_faults(jt["faults"], f"{path}.faults", source, joint=jname, actuator_kind=kind,
                               controller_cls=ctrl_cls, plant=model_name,
                               hydraulics=actuator.params.get("hydraulics")) if "faults" in jt else ())

        delay = int(number(jt, "computation_delay", path, source, 0, minimum=0,
                           maximum=MAX_COMPUTATION_DELAY, integer=True))
        joint_specs.append(JointSpec(jname, ctrl_name, ctrl_cls, gains, control_dt, steps, reference,
                                     disturbance, actuator, sensor, q0, qd0, named, observer_gains,
                                     MappingProxyType(gains_for), faults, delay))
        resolved_joints[jname] = {
            "controller": ctrl_name,
            "control_dt": control_dt,
            "initial": {"q": q0, "qd": qd0},
            "gains": _plain(gains_values),
            "reference": signal_to_dict(reference),
            "disturbance": signal_to_dict(disturbance),
            "actuator": actuator.to_dict(),
            "sensor": {"noise_sd": sensor.noise_sd, "quantization": sensor.quantization},
        }
        if gains_for:
            resolved_joints[jname]["gains_for"] = gains_for
        if faults:
            resolved_joints[jname]["faults"] = [f.to_dict() for f in faults]
        if delay:
            resolved_joints[jname]["computation_delay"] = delay
        if observer_gains is not None:
            resolved_joints[jname]["observer"] = _plain(observer_values)

    resolved = {"name": name}
    if "description" in doc:
        resolved["description"] = string(doc, "description", "", source)
    resolved.update({"duration": duration, "physics_dt": physics_dt, "seed": seed, "integrator": integrator,
                     "plant": {"model": model_name, **{k: list(v) if isinstance(v, tuple) else v
                                                      for k, v in params.items()}},
                     "joints": resolved_joints})
    if "hydraulics" in doc:
        resolved["hydraulics"] = circuit.to_dict()
    _check_joints(joint_specs, duration, physics_dt, plant, source, circuit)
    return Scenario(name, duration, physics_dt, int(seed), integrator, plant, MappingProxyType(params),
                    tuple(joint_specs), source, resolved, doc, allow_code, circuit)



# -- a joint's tables, each validated on its own: from_dict runs them on every joint, and Scenario.replace on
# -- the tables an override touches (_derive)
def _initial(jt: Mapping, path: str, source: str, home_q: float) -> tuple[float, float]:
    """``[joints.<j>.initial]``: (q0 rad, its default the home keyframe's ``home_q``; qd0 rad/s)."""
    init = table(jt, "initial", path, source, {})
    check_keys(init, ("q", "qd"), f"{path}.initial", source)
    q0 = number(init, "q", f"{path}.initial", source, home_q, minimum=-MAX_ANGLE, maximum=MAX_ANGLE)
    qd0 = number(init, "qd", f"{path}.initial", source, 0.0, minimum=-MAX_RATE, maximum=MAX_RATE)
    return q0, qd0


def _signals(jt: Mapping, path: str, source: str, q0: float, duration: float, physics_dt: float):
    """``reference`` (default: held at q0) and ``disturbance`` (default: none) as checked signals."""
    reference = (parse_signal(jt["reference"], f"{path}.reference", source)
                 if "reference" in jt else Constant(q0))
    disturbance = (parse_signal(jt["disturbance"], f"{path}.disturbance", source)
                   if "disturbance" in jt else Constant(0.0))
    check_signal(reference, f"{path}.reference", source, duration, physics_dt, MAX_ANGLE, "rad")
    check_signal(disturbance, f"{path}.disturbance", source, duration, physics_dt, math.inf, "N m")
    return reference, disturbance


def _actuator(jt: Mapping, path: str, source: str, jname: str, jdef, tendons, circuit) -> Actuator:
    """``[joints.<j>.actuator]`` (default: the plant's actuator of the joint, its parameters filled in)."""
    act_table = table(jt, "actuator", path, source, dict(jdef.actuator))
    if "kind" not in act_table:  # parameters of the joint's default actuator
        act_table = {**jdef.actuator, **act_table}
    kind = string(act_table, "kind", f"{path}.actuator", source, choices=tuple(ACTUATORS))
    return ACTUATORS[kind].parse(jname, act_table, f"{path}.actuator", source, tendons=tendons,
                                 default_tendon=jdef.cylinder_tendon, viscosity_ratio=circuit.viscosity_ratio)


def _sensor(jt: Mapping, path: str, source: str) -> SensorSpec:
    """``[joints.<j>.sensor]``: noise sd and quantization step, rad."""
    sensor_table = table(jt, "sensor", path, source, {})
    check_keys(sensor_table, ("noise_sd", "quantization"), f"{path}.sensor", source)
    sensor = SensorSpec(number(sensor_table, "noise_sd", f"{path}.sensor", source, 0.0, minimum=0.0,
                               maximum=MAX_ANGLE),
                        number(sensor_table, "quantization", f"{path}.sensor", source, 0.0, minimum=0.0))
    if 0.0 < sensor.quantization < MIN_QUANTUM:
        raise InputError(source, f"{path}.sensor.quantization",
                         f"expected 0 (none) or at least {MIN_QUANTUM:g} rad, got {sensor.quantization:g}")
    return sensor


def _paths_copied(given: dict, keys) -> dict:
    """``given`` with the tables and arrays along each ``key.path`` copied and the rest shared: what
    :func:`hydrosim.core.overrides.set_path` writes into (it writes only along the paths) at the cost of a few
    copies instead of a deep copy of the document; the shared parts are read only (a Scenario's given document is
    never written, :meth:`Scenario.given` hands out deep copies)."""
    doc = dict(given)
    fresh = {id(doc)}
    for key in keys:
        node = doc
        for part in key.split(".")[:-1]:
            at = part if isinstance(node, dict) else int(part) if part.isdigit() and int(part) < len(node) else None
            child = node.get(at) if isinstance(node, dict) else None if at is None else node[at]
            if not isinstance(child, (dict, list)):
                break  # a new table (set_path makes it in a copied one) or not a table (set_path refuses it)
            if id(child) not in fresh:
                child = dict(child) if isinstance(child, dict) else list(child)
                fresh.add(id(child))
                node[at] = child
            node = child
    return doc


def _check_joints(joint_specs, duration: float, physics_dt: float, plant: PlantModel, source: str, circuit) -> None:
    """What the joints must satisfy together: a power unit drives a servo_valve joint, no supply_drop fault on a
    power unit, the run's footprint (:func:`hydrosim.core.budget.check_footprint`)."""
    if not circuit.ideal and not any(j.actuator.kind == "servo_valve" for j in joint_specs):
        raise InputError(source, "hydraulics.supply", "a power unit needs at least one servo_valve joint")
    for j in joint_specs:
        for i, f in enumerate(j.faults):
            if f.kind == "supply_drop" and not circuit.ideal:
                raise InputError(source, f"joints.{j.name}.faults.{i}.kind",
                                 "supply_drop scales a valve's own (ideal) supply; on a power unit "
                                 "([hydraulics] supply = \"power_unit\") the valves see the circuit's supply node")
    check_footprint(joint_specs, duration, physics_dt, plant, source, circuit)


def _derive(base: Scenario, doc: dict, overrides: Mapping[str, Any]) -> Scenario | None:
    """The Scenario ``from_dict(doc)`` gives, where ``doc`` is ``base``'s given document with ``overrides`` set
    into it and they change only the seed and :data:`DERIVED_TABLES` of joints ``base`` names and gives no
    faults (an environment's variations): only the changed tables are validated again, by the functions
    from_dict runs on them, then the checks of the joints together; the rest is ``base``'s (its plant's home
    angles and tendons as they were read for ``base``). None: not such overrides (from_dict decides)."""
    touched: dict[str, set[str]] = {}
    for key in overrides:
        parts = key.split(".")
        if parts == ["seed"]:
            continue
        if len(parts) < 3 or parts[0] != "joints" or parts[2] not in DERIVED_TABLES:
            return None
        touched.setdefault(parts[1], set()).add(parts[2])
    specs = list(base.joints)
    index = {j.name: i for i, j in enumerate(specs)}
    if any(n not in index or not specs[index[n]].named or specs[index[n]].faults for n in touched):
        return None
    source, plant, joints_doc = base.source, base.plant, doc["joints"] if touched else {}
    seed = number(doc, "seed", "", source, 0, minimum=0, integer=True)
    resolved_joints = dict(base._resolved["joints"])
    for name in [j.name for j in base.joints if j.name in touched]:  # from_dict's order: its first error first
        tables, spec, path = touched[name], specs[index[name]], f"joints.{name}"
        jt = table(joints_doc, name, "joints", source, {})
        q0, qd0 = (_initial(jt, path, source, base._plant_facts[0].get(name, 0.0)) if "initial" in tables
                   else (spec.initial_q, spec.initial_qd))
        reference, disturbance = (_signals(jt, path, source, q0, base.duration, base.physics_dt)
                                  if tables & {"initial", "reference", "disturbance"}
                                  else (spec.reference, spec.disturbance))
        actuator = (_actuator(jt, path, source, name, plant.defaults[name], base._plant_facts[1], base.hydraulics)
                    if "actuator" in tables else spec.actuator)
        sensor = _sensor(jt, path, source) if "sensor" in tables else spec.sensor
        specs[index[name]] = dataclasses.replace(spec, initial_q=q0, initial_qd=qd0, reference=reference,
                                                 disturbance=disturbance, actuator=actuator, sensor=sensor)
        resolved_joints[name] = {**resolved_joints[name], "initial": {"q": q0, "qd": qd0},
                                 "reference": signal_to_dict(reference), "disturbance": signal_to_dict(disturbance),
                                 "actuator": actuator.to_dict(),
                                 "sensor": {"noise_sd": sensor.noise_sd, "quantization": sensor.quantization}}
    _check_joints(specs, base.duration, base.physics_dt, plant, source, base.hydraulics)
    resolved = {**base._resolved, "seed": seed, "joints": resolved_joints}
    return Scenario(base.name, base.duration, base.physics_dt, int(seed), base.integrator, plant, base.plant_params,
                    tuple(specs), source, resolved, doc, base.allow_code, base.hydraulics)


def _hydraulics(doc, source: str):
    """The ``[hydraulics]`` table as CircuitParams (an InputError naming the key and its unit if bad)."""
    from hydrosim.core.hydraulics import ParamError
    from hydrosim.core.hydraulics.circuit import CircuitParams

    values = table(doc, "hydraulics", "", source, {})
    try:
        return CircuitParams.from_mapping(values)
    except ParamError as exc:
        raise InputError(source, f"hydraulics.{exc.key}", exc.expected) from None


def _dumps_origin(doc: Mapping[str, Any]) -> str:
    try:
        return tomli_w.dumps(doc)
    except (TypeError, ValueError):  # e.g. a TOML date given where it is not valid: keep the resolved one
        return ""


def _locked_joints(plant_table, plant: PlantModel, source: str) -> tuple[str, ...]:
    value = plant_table.get("lock", [])
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise InputError(source, "plant.lock", "expected an array of joint names")
    for name in value:
        check_choice(name, plant.joints, "plant.lock", source, "joint")
    if len(set(value)) == len(plant.joints):
        raise InputError(source, "plant.lock", "expected at least one joint left free")
    return tuple(dict.fromkeys(value))


def _plain(values: Mapping[str, Any]) -> dict:
    return {k: v for k, v in values.items() if not (isinstance(v, float) and math.isnan(v))}


def check_value(value, keypath, source, **bounds):  # re-export for the CLI's flag checks
    return check_number(value, keypath, source, **bounds)
