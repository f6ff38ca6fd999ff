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

from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

MODELS_DIR = Path(__file__).resolve().parents[1] / "models"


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
