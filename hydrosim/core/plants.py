"""The plant models a scenario can name in ``[plant] model = ...``, their parameters and joint defaults.

- ``arm``: the three-link hydraulic manipulator (``models/arm/scene.xml``): joints ``base`` (yaw),
  ``shoulder`` and ``elbow`` (pitch). Parameters: ``gravity`` (bool, default true); ``lock`` (an array of
  joint names, default none): those joints are removed, their bodies welded at the joint's initial
  angle 0 (e.g. ``lock = ["base", "shoulder"]`` leaves the elbow alone on a fixed boom).
- ``mass_damper``: the paper's one-DOF plant J*th'' + B*th' = u + D (``models/mass_damper/``), joint
  ``link``. Parameters ``J`` (kg m^2, > 0, default 1) and ``B`` (N m s/rad, >= 0, default 0).

Each joint has defaults that apply where a scenario is silent: the controller of a joint the file does
not name (a PID holding the joint's initial angle, gains sized for the joint's load) and its actuator:
on the arm, ``servo_motor`` on the base and ``servo_valve`` on the shoulder and the elbow.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from types import MappingProxyType
from typing import Any

from hydrosim.bundled import models_dir

MODELS_DIR = models_dir()
#: qpos entries of each joint type (mjtJoint): free 7 (position, quaternion), ball 4 (quaternion), slide and
#: hinge 1
_QPOS_SIZE = {"mjJNT_FREE": 7, "mjJNT_BALL": 4, "mjJNT_SLIDE": 1, "mjJNT_HINGE": 1}


@dataclass(frozen=True)
class ModelInfo:
    """What the scenario layer reads from a model file, parsed without compiling it.

    ``joints`` in the compiled model's order (depth first through the body tree, each body's joints in
    file order, as MuJoCo numbers them); ``joint_types`` their mjtJoint names; ``tendons`` each tendon's
    ``(low, high)`` length range in m, or None where it is not limited; ``keyframes`` each keyframe's angle
    of every hinge and slide joint (rad or m).
    """

    joints: tuple[str, ...]
    joint_types: tuple[str, ...]
    tendons: MappingProxyType
    keyframes: MappingProxyType


def model_info(xml: Path) -> ModelInfo:
    """The :class:`ModelInfo` of an MJCF file, cached until a model file of its folder changes."""
    stamp = tuple((p.name, p.stat().st_mtime_ns, p.stat().st_size) for p in sorted(Path(xml).parent.glob("*.xml")))
    return _model_info(str(xml), stamp)


def clear_model_info_cache() -> None:
    """Forget every parsed model (the next :func:`model_info` parses again)."""
    _model_info.cache_clear()


@lru_cache(maxsize=16)
def _model_info(xml: str, stamp: tuple) -> ModelInfo:
    del stamp  # part of the cache key only
    import mujoco

    spec = mujoco.MjSpec.from_file(xml)  # parsed (includes resolved), never compiled
    joints = []

    def walk(body):
        joints.extend(body.joints)
        for child in body.bodies:
            walk(child)

    walk(spec.worldbody)
    names = tuple(j.name for j in joints)
    types = tuple(j.type.name for j in joints)
    degree = bool(spec.compiler.degree)
    # qpos0 of a hinge or slide is its reference position (a hinge's in degrees if the compiler says so)
    ref = [j.ref * (math.pi / 180 if degree and t == "mjJNT_HINGE" else 1.0)
           for j, t in zip(joints, types, strict=True)]
    keyframes = {}
    for key in spec.keys:
        qpos = list(key.qpos)
        values, adr = {}, 0
        for i, (name, t) in enumerate(zip(names, types, strict=True)):
            if t in ("mjJNT_HINGE", "mjJNT_SLIDE"):
                values[name] = float(qpos[adr]) if qpos else float(ref[i])
            adr += _QPOS_SIZE[t]
        if qpos and len(qpos) != adr:
            raise ValueError(f"{xml}: keyframe {key.name!r} has {len(qpos)} qpos values, the joints need {adr}")
        keyframes[key.name] = MappingProxyType(values)
    tendons = {}
    for t in spec.tendons:
        lo, hi = (float(v) for v in t.range)
        limited = (t.limited == mujoco.mjtLimited.mjLIMITED_TRUE
                   or (t.limited == mujoco.mjtLimited.mjLIMITED_AUTO and spec.compiler.autolimits and lo < hi))
        tendons[t.name] = (lo, hi) if limited else None
    return ModelInfo(names, types, MappingProxyType(tendons), MappingProxyType(keyframes))


@dataclass(frozen=True)
class JointDefaults:
    """Where a scenario is silent about a joint: its held controller, gains and actuator."""

    controller: str = "pid"
    gains: MappingProxyType = field(default_factory=lambda: MappingProxyType({}))
    actuator: MappingProxyType = field(default_factory=lambda: MappingProxyType({"kind": "torque"}))
    cylinder_tendon: str | None = None


@dataclass(frozen=True)
class PlantModel:
    name: str
    xml: Path
    joints: tuple[str, ...]
    defaults: MappingProxyType  # joint -> JointDefaults
    params: MappingProxyType  # parameter -> default value
    keyframe: str | None = None

    def build_spec(self, params: dict[str, Any]):
        """The MjSpec of this plant with its parameters applied (not yet compiled)."""
        import mujoco

        if not self.xml.is_file():
            raise FileNotFoundError(str(self.xml))
        spec = mujoco.MjSpec.from_file(str(self.xml))
        if self.name == "mass_damper":
            # J is the axis (z) component of the rotor's diagonal inertia (a flat disc keeps the
            # compiler's triangle inequality); B is the linear term of MuJoCo 4's 3-vector damping.
            j = float(params["J"])
            spec.body("rotor").inertia = [j / 2, j / 2, j]
            spec.joint("link").damping = [float(params["B"]), 0.0, 0.0]
        elif self.name == "arm":
            if not params["gravity"]:
                spec.option.gravity = [0.0, 0.0, 0.0]
            if params["lock"]:
                for name in params["lock"]:
                    spec.delete(spec.joint(name))
                for key in list(spec.keys):  # keyframes hold every joint's qpos
                    spec.delete(key)
        return spec

    def info(self) -> ModelInfo:
        """Joint and tendon names, tendon ranges and keyframes of the model file (parsed, not compiled)."""
        return model_info(self.xml)

    def home(self) -> dict[str, float]:
        """Each joint's angle in the plant's keyframe (0 where the plant has none), rad."""
        if self.keyframe is None or not self.xml.is_file():
            return {}
        key = self.info().keyframes[self.keyframe]
        return {j: key[j] for j in self.joints}

    def free_joints(self, params: dict[str, Any]) -> tuple[str, ...]:
        """The joints left after ``lock``."""
        return tuple(j for j in self.joints if j not in params.get("lock", ()))


def _frozen(d):
    return MappingProxyType(dict(d))


PLANTS: dict[str, PlantModel] = {
    "arm": PlantModel(
        name="arm",
        xml=MODELS_DIR / "arm" / "scene.xml",
        joints=("base", "shoulder", "elbow"),
        # The base is an electric servo motor; shoulder and elbow are valve-controlled cylinders, whose
        # equivalent-torque command behaves like a flow (speed) source: th' ~ (g/B) x. The held joints' PI
        # gains put the hold loop near 10 rad/s against each joint's linearised B (elbow 15,356, shoulder
        # 246,350 N m s/rad at mid-stroke).
        defaults=_frozen({
            "base": JointDefaults(gains=_frozen({"kp": 2.0e4, "ki": 2.0e4, "kd": 4.0e3, "tf": 0.005}),
                                  actuator=_frozen({"kind": "servo_motor", "limit": 2.0e4,
                                                    "time_constant": 0.005})),
            "shoulder": JointDefaults(gains=_frozen({"kp": 2.5e6, "ki": 5.0e6}),
                                      actuator=_frozen({"kind": "servo_valve"}), cylinder_tendon="shoulder_cyl"),
            "elbow": JointDefaults(gains=_frozen({"kp": 1.5e5, "ki": 3.0e5}),
                                   actuator=_frozen({"kind": "servo_valve"}), cylinder_tendon="elbow_cyl"),
        }),
        params=_frozen({"gravity": True, "lock": ()}),
        keyframe="home",
    ),
    "mass_damper": PlantModel(
        name="mass_damper",
        xml=MODELS_DIR / "mass_damper" / "mass_damper.xml",
        joints=("link",),
        defaults=_frozen({"link": JointDefaults(gains=_frozen({"kp": 100.0, "kd": 20.0}))}),
        params=_frozen({"J": 1.0, "B": 0.0}),
    ),
}
