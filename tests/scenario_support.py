"""What the scenario tests share: the bundled files, a minimal scenario text and loaders that check the
error's form."""

from __future__ import annotations

import textwrap
import tomllib
from pathlib import Path

import mujoco
import pytest

from hydrosim.core import scenario as sc
from hydrosim.core.plants import PLANTS
from hydrosim.errors import InputError

ROOT = Path(__file__).resolve().parents[1]
ELBOW_STEP = ROOT / "scenarios" / "elbow_step.toml"
THREE_JOINT = ROOT / "scenarios" / "three_joint_demo.toml"
BUNDLED = [ELBOW_STEP, THREE_JOINT]

BASE = """\
name = "t"
duration = 1.0
physics_dt = 0.001

[plant]
model = "arm"
"""


def write(tmp_path: Path, text: str, name: str = "scen.toml") -> Path:
    """Write a scenario file (indented snippets are fine: TOML ignores leading whitespace)."""
    path = tmp_path / name
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def load_text(tmp_path: Path, text: str, **kwargs) -> sc.Scenario:
    return sc.load(write(tmp_path, text), **kwargs)


def load_error(tmp_path: Path, text: str, **kwargs) -> str:
    """The message of the InputError that loading ``text`` raises; it always starts with the file name."""
    path = write(tmp_path, text)
    with pytest.raises(InputError) as info:
        sc.load(path, **kwargs)
    msg = str(info.value)
    assert msg.startswith(f"{path}: "), msg
    assert info.value.source == str(path)
    assert "\n" not in msg
    return msg


def keyframe_angles(xml: Path, key: str = "home") -> dict[str, float]:
    """Independent reading of a keyframe: reset MjData to it and read each joint's qpos."""
    m = mujoco.MjModel.from_xml_path(str(xml))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key(key).id)
    return {j: float(d.qpos[m.joint(j).qposadr[0]]) for j in PLANTS["arm"].joints}


def joint_summary(j: sc.JointSpec) -> tuple:
    """Everything of a JointSpec that defines the run (actuators have no __eq__, compare their tables)."""
    return (j.name, j.controller, j.controller_cls, j.gains, j.control_dt, j.steps_per_sample, j.reference,
            j.disturbance, j.actuator.kind, j.actuator.to_dict(), j.sensor, j.initial_q, j.initial_qd)


def round_trip(s: sc.Scenario) -> None:
    """Loading the resolved document again gives the same scenario (every field that defines the run)."""
    again = sc.from_dict(tomllib.loads(s.document), s.source, allow_code=s.allow_code)
    assert again.document == s.document
    assert (again.name, again.duration, again.physics_dt, again.seed, again.integrator) == \
        (s.name, s.duration, s.physics_dt, s.seed, s.integrator)
    assert again.plant is s.plant and dict(again.plant_params) == dict(s.plant_params)
    assert [joint_summary(j) for j in again.joints] == [joint_summary(j) for j in s.joints]
