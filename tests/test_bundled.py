"""Shipped data (hydrosim.bundled) and the scenario layer's reading of model files (hydrosim.core.plants.model_info).

Checked here: bundled names resolve to the right files (a file on disk wins, an unknown name lists the close
matches); the joints, tendons and keyframes read from the parsed MjSpec equal what the compiled model says; and
loading or replacing any bundled scenario never compiles a model.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import mujoco
import numpy as np
import pytest

import hydrosim
from hydrosim import bundled
from hydrosim.cli import main
from hydrosim.core import plants
from hydrosim.core.plants import PLANTS, model_info
from hydrosim.errors import InputError
from hydrosim.studies.sweep import load_sweep

ROOT = Path(__file__).resolve().parents[1]
SCENARIO_NAMES = sorted(bundled.bundled())


# --- where the data is -----------------------------------------------------------------------------------


def test_data_folders_hold_the_models_and_every_scenario_file():
    assert (bundled.models_dir() / "arm" / "scene.xml").is_file()
    assert (bundled.models_dir() / "mass_damper" / "mass_damper.xml").is_file()
    folder = ROOT / "scenarios"
    on_disk = {p.relative_to(folder).with_suffix("").as_posix() for p in folder.rglob("*.toml")}
    names = set(bundled.bundled(bundled.SCENARIO)) | set(bundled.bundled(bundled.SWEEP))
    assert names == on_disk
    assert set(bundled.bundled(bundled.SWEEP)) == {n for n in on_disk if n.startswith("sweeps/")}
    for plant in PLANTS.values():
        assert plant.xml.is_relative_to(bundled.models_dir())


# --- bundled names ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["elbow_step", "elbow_step.toml"])
def test_top_level_name_resolves_to_its_file(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # no file of that name here
    assert bundled.resolve(name) == bundled.scenarios_dir() / "elbow_step.toml"


@pytest.mark.parametrize("name", ["faults/sensor_faults", "sensor_faults", "sensor_faults.toml"])
def test_folder_name_or_unique_stem_resolves(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert bundled.resolve(name) == bundled.scenarios_dir() / "faults" / "sensor_faults.toml"


def test_an_existing_file_wins_over_a_bundled_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "elbow_step").write_text("name = 'mine'\n")
    assert bundled.resolve("elbow_step") == Path("elbow_step")


def test_sweeps_and_scenarios_are_separate_kinds(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    grid = bundled.scenarios_dir() / "sweeps" / "lambda_grid.toml"
    assert bundled.resolve("lambda_grid", bundled.SWEEP) == grid
    assert bundled.resolve("sweeps/lambda_grid", bundled.SWEEP) == grid
    with pytest.raises(InputError):
        bundled.resolve("lambda_grid", bundled.SCENARIO)
    with pytest.raises(InputError):
        bundled.resolve("elbow_step", bundled.SWEEP)


def test_unknown_name_lists_close_matches(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError) as info:
        bundled.resolve("elbow_stpe")
    msg = str(info.value)
    assert msg.startswith("elbow_stpe: file not found")
    assert "elbow_step" in msg and "`hydrosim list`" in msg and "\n" not in msg
    with pytest.raises(InputError) as info:
        bundled.resolve("sensor_fault")  # close to a stem in a folder: the full name is suggested
    assert "faults/sensor_faults" in str(info.value)


def test_a_stem_shared_by_two_files_is_ambiguous(tmp_path, monkeypatch):
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "same.toml").write_text("")
    monkeypatch.setattr(bundled, "scenarios_dir", lambda: tmp_path)
    monkeypatch.chdir(tmp_path / "a")
    with pytest.raises(InputError) as info:
        bundled.resolve("same")
    assert "a/same, b/same" in str(info.value)
    assert bundled.resolve("b/same") == tmp_path / "b" / "same.toml"


def test_cli_unknown_name_is_exit_2_with_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "three_joint_dem", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: three_joint_dem: file not found")
    assert "three_joint_demo" in err[0] and "hydrosim list" in err[0]
    assert not (tmp_path / "out").exists()
    assert main(["sweep", "lambda_gird"]) == 2
    assert "sweeps/lambda_grid" in capsys.readouterr().err


def test_cli_list_names_every_bundled_scenario_and_sweep(capsys):
    assert main(["list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    listed = {line.split()[0] for line in lines if line.startswith("  ")}
    assert listed == set(SCENARIO_NAMES) | set(bundled.bundled(bundled.SWEEP))


def test_load_takes_a_bundled_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    sc = hydrosim.load("faults/sensor_faults", {"duration": 0.5})
    assert sc.source == str(bundled.scenarios_dir() / "faults" / "sensor_faults.toml")
    assert sc.name == "sensor_faults" and sc.duration == 0.5


def test_sweep_base_scenario_may_be_a_bundled_name(tmp_path):
    text = (bundled.scenarios_dir() / "sweeps" / "lambda_grid.toml").read_text()
    sweep = tmp_path / "grid.toml"
    sweep.write_text(text.replace('scenario = "../paper_spo_sine.toml"', 'scenario = "paper_spo_sine"'))
    assert 'scenario = "paper_spo_sine"' in sweep.read_text()
    spec = load_sweep(sweep)
    assert Path(spec.scenario_source) == bundled.scenarios_dir() / "paper_spo_sine.toml"
    assert spec.base_doc == load_sweep(bundled.scenarios_dir() / "sweeps" / "lambda_grid.toml").base_doc


# --- model files read without compiling ------------------------------------------------------------------


def _compiled_home(xml: Path, key: str | None) -> dict[str, float]:
    model = mujoco.MjModel.from_xml_path(str(xml))
    data = mujoco.MjData(model)
    if key is not None:
        mujoco.mj_resetDataKeyframe(model, data, model.key(key).id)
    names = [model.joint(i).name for i in range(model.njnt)]
    hinge_slide = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    return {n: float(data.qpos[model.jnt_qposadr[i]]) for i, n in enumerate(names) if model.jnt_type[i] in hinge_slide}


@pytest.mark.parametrize("name", sorted(PLANTS))
def test_parsed_model_matches_the_compiled_one(name):
    plant = PLANTS[name]
    info = plant.info()
    model = mujoco.MjModel.from_xml_path(str(plant.xml))
    assert info.joints == tuple(model.joint(i).name for i in range(model.njnt))
    assert set(plant.joints) <= set(info.joints)
    assert tuple(info.tendons) == tuple(model.tendon(i).name for i in range(model.ntendon))
    for i, (tendon, stroke) in enumerate(info.tendons.items()):
        assert (stroke is not None) == bool(model.tendon_limited[i]), tendon
        if stroke is not None:
            np.testing.assert_allclose(stroke, model.tendon_range[i], rtol=0, atol=1e-12)
    for key in info.keyframes:
        assert dict(info.keyframes[key]) == pytest.approx(_compiled_home(plant.xml, key), abs=1e-12)
    if plant.keyframe is not None:
        assert plant.home() == pytest.approx(_compiled_home(plant.xml, plant.keyframe), abs=1e-12)


MIXED = """<mujoco>
  <compiler angle="{angle}"/>
  <worldbody>
    <body name="floating"><freejoint name="free"/><geom size="0.1" mass="1"/>
      <body name="a" pos="0 0 1"><joint name="ball" type="ball"/><geom size="0.1" mass="1"/>
        <body name="b" pos="0 0 1"><joint name="hinge1" type="hinge" ref="{ref}"/><geom size="0.1" mass="1"/></body>
      </body>
      <body name="c" pos="1 0 0"><joint name="slide" type="slide" ref="0.25"/>
        <joint name="hinge2" type="hinge"/><geom size="0.1" mass="1"/></body>
    </body>
  </worldbody>
  <keyframe>
    <key name="posed" qpos="1 2 3 1 0 0 0  0.6 0.8 0 0  0.7  -0.3 1.1"/>
    <key name="zero"/>
  </keyframe>
</mujoco>
"""


@pytest.mark.parametrize("angle, ref", [("radian", 0.5), ("degree", 30.0)])
def test_keyframe_addresses_follow_joint_types(tmp_path, angle, ref):
    """Free (7), ball (4), hinge and slide (1) qpos entries, depth first through the tree; an empty key is qpos0."""
    xml = tmp_path / "mixed.xml"
    xml.write_text(MIXED.format(angle=angle, ref=ref))
    info = model_info(xml)
    assert info.joint_types == ("mjJNT_FREE", "mjJNT_BALL", "mjJNT_HINGE", "mjJNT_SLIDE", "mjJNT_HINGE")
    assert dict(info.keyframes["posed"]) == {"hinge1": 0.7, "slide": -0.3, "hinge2": 1.1}
    assert dict(info.keyframes["posed"]) == pytest.approx(_compiled_home(xml, "posed"), abs=1e-12)
    zero = _compiled_home(xml, "zero")
    assert zero["hinge1"] == pytest.approx(0.5 if angle == "radian" else math.radians(30.0), abs=1e-12)
    assert dict(info.keyframes["zero"]) == pytest.approx(zero, abs=1e-12)


def test_model_info_is_cached_until_a_model_file_changes(tmp_path):
    shutil.copytree(bundled.models_dir() / "arm", tmp_path / "arm")
    scene = tmp_path / "arm" / "scene.xml"
    first = model_info(scene)
    assert model_info(scene) is first
    assert first.keyframes["home"]["elbow"] == 0.0
    text = scene.read_text()
    assert '<key name="home" qpos="0 0 0"' in text
    scene.write_text(text.replace('<key name="home" qpos="0 0 0"', '<key name="home" qpos="0 0.1 0.2"'))
    second = model_info(scene)
    assert second is not first
    assert dict(second.keyframes["home"]) == {"base": 0.0, "shoulder": 0.1, "elbow": 0.2}
    assert dict(second.keyframes["home"]) == _compiled_home(scene, "home")


def test_the_scenario_layer_never_compiles_a_model(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("the scenario layer compiled a model")

    plants.clear_model_info_cache()  # parse again under the patch
    monkeypatch.setattr(mujoco.MjSpec, "compile", refuse)
    for name in ("from_xml_path", "from_xml_string", "from_binary_path"):
        monkeypatch.setattr(mujoco.MjModel, name, staticmethod(refuse))
    with pytest.raises(AssertionError):
        mujoco.MjModel.from_xml_path(str(PLANTS["arm"].xml))  # the patch holds
    for name in SCENARIO_NAMES:
        sc = hydrosim.load(name)
        again = sc.replace({"duration": sc.duration / 2})
        assert again.duration == sc.duration / 2 and again.joint_names == sc.joint_names
        for joint in sc.joints:
            assert again.joint(joint.name).initial_q == joint.initial_q
