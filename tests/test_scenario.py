"""Tests of the scenario loader (hydrosim.core.scenario): the bundled files, defaults, the plants, the resolved
document's round trip, what loading imports.

Only loading is exercised (no simulation runs). Overrides: test_scenario_overrides.py; user code:
test_scenario_user_code.py; bad input: test_scenario_errors.py; shared helpers: scenario_support.py.
"""

from __future__ import annotations

import dataclasses
import shutil
import sys
import tomllib

import pytest
from scenario_support import (
    BASE,
    BUNDLED,
    ELBOW_STEP,
    THREE_JOINT,
    joint_summary,
    keyframe_angles,
    load_error,
    load_text,
    round_trip,
)

from controllers.hold import HoldGains
from controllers.pid import PID, PIDGains
from hydrosim.core import scenario as sc
from hydrosim.core.actuators import CylinderActuator, TorqueActuator
from hydrosim.core.plants import PLANTS
from hydrosim.core.signals import Constant, Sine, SmoothStep, Step, parse_signal
from hydrosim.errors import InputError

# --- the bundled scenarios ------------------------------------------------------------------------------


@pytest.mark.parametrize("path", BUNDLED, ids=lambda p: p.stem)
def test_bundled_scenario_values_match_the_file(path):
    raw = tomllib.loads(path.read_text(encoding="utf-8"))
    s = sc.load(path)
    assert s.source == str(path)
    assert (s.name, s.duration, s.physics_dt, s.seed) == (raw["name"], raw["duration"], raw["physics_dt"],
                                                          raw["seed"])
    assert s.integrator == raw.get("integrator", "implicitfast")
    assert s.plant is PLANTS[raw["plant"]["model"]]
    assert s.joint_names == PLANTS["arm"].joints
    for name, jt in raw["joints"].items():
        j = s.joint(name)
        assert j.named
        assert j.controller == jt["controller"]
        assert j.control_dt == jt["control_dt"]
        assert j.steps_per_sample == round(jt["control_dt"] / raw["physics_dt"])
        for gain, value in jt.get("gains", {}).items():
            assert getattr(j.gains, gain) == value, (name, gain)
        if "reference" in jt:
            assert j.reference == parse_signal(jt["reference"], "r", "f")
        if "initial" in jt:
            assert j.initial_q == jt["initial"]["q"]
        if "actuator" in jt:
            table = j.actuator.to_dict()
            for key, value in jt["actuator"].items():
                assert table[key] == value, (name, key)


def test_elbow_step_details():
    s = sc.load(ELBOW_STEP)
    assert s.name == "elbow_step" and s.duration == 3.0 and s.physics_dt == 0.001 and s.seed == 0
    assert s.integrator == "implicitfast"
    assert dict(s.plant_params) == {"gravity": True, "lock": ()}
    elbow = s.joint("elbow")
    assert elbow.controller_cls is PID
    assert elbow.gains == PIDGains(kp=6.0e4, ki=6.0e4, kd=6.0e3, tf=0.005, u_max=17700.0)
    assert elbow.control_dt == 0.002 and elbow.steps_per_sample == 2
    assert elbow.reference == Step(0.3, time=0.2)
    assert elbow.disturbance == Constant(0.0)
    assert isinstance(elbow.actuator, TorqueActuator) and elbow.actuator.params["limit"] == 17700.0
    assert elbow.sensor == sc.SensorSpec(0.0, 0.0)
    assert elbow.reference.step_info() == pytest.approx((0.2, 0.0, 0.3))
    with pytest.raises(KeyError):
        s.joint("wrist")


def test_three_joint_demo_details():
    s = sc.load(THREE_JOINT)
    base, shoulder, elbow = (s.joint(n) for n in ("base", "shoulder", "elbow"))
    assert base.gains == PIDGains(kp=2.0e4, ki=1.0e4, kd=4.0e3, velocity_feedback=True, u_max=2.0e4)
    assert base.reference == Sine(0.4, 0.5)
    assert shoulder.reference == SmoothStep(0.3, 2.0, time=0.5)
    assert shoulder.steps_per_sample == 2
    assert isinstance(shoulder.actuator, CylinderActuator)
    assert shoulder.actuator.params == {"tendon": "shoulder_cyl", "area": 7.85e-3, "timeconst": 0.005,
                                        "pressure_limit": 210e5}
    assert elbow.controller == "pdsmcspo" and elbow.gains.kd == 0.5 and elbow.gains.K == 20.0
    assert elbow.gains.k1 == 60.0 and elbow.gains.k2 == 1200.0 and elbow.gains.J == 303.0
    assert elbow.reference == Sine(0.4, 1.0)
    # no initial angle given: the home keyframe's
    assert elbow.initial_q == 0.0 and elbow.initial_qd == 0.0


def test_unnamed_joints_get_the_plant_defaults():
    s = sc.load(ELBOW_STEP)
    home = keyframe_angles(PLANTS["arm"].xml)
    for name in ("base", "shoulder"):
        j = s.joint(name)
        jdef = PLANTS["arm"].defaults[name]
        assert not j.named
        assert j.controller == jdef.controller == "pid"
        assert j.gains == PIDGains(**jdef.gains)
        assert j.control_dt == s.physics_dt and j.steps_per_sample == 1
        assert j.initial_q == home[name] and j.initial_qd == 0.0
        assert j.reference == Constant(home[name])
        assert j.disturbance == Constant(0.0)
        resolved = j.actuator.to_dict()
        assert all(resolved[k] == v for k, v in jdef.actuator.items())
        assert j.sensor == sc.SensorSpec()


def _arm_with_keyframe(tmp_path, qpos: str, monkeypatch) -> None:
    """A copy of the arm model whose home keyframe is ``qpos``, put in place of PLANTS['arm']."""
    model_dir = tmp_path / "arm"
    shutil.copytree(PLANTS["arm"].xml.parent, model_dir)
    scene = model_dir / PLANTS["arm"].xml.name
    text = scene.read_text(encoding="utf-8")
    assert 'qpos="0 0 0"' in text
    scene.write_text(text.replace('qpos="0 0 0"', f'qpos="{qpos}"'), encoding="utf-8")
    monkeypatch.setitem(PLANTS, "arm", dataclasses.replace(PLANTS["arm"], xml=scene))


def test_initial_angle_comes_from_the_keyframe(tmp_path, monkeypatch):
    _arm_with_keyframe(tmp_path, "0.1 -0.2 0.3", monkeypatch)
    expected = keyframe_angles(PLANTS["arm"].xml)
    assert expected == pytest.approx({"base": 0.1, "shoulder": -0.2, "elbow": 0.3})
    s = load_text(tmp_path, BASE + """
        [joints.elbow]
        initial = { qd = 0.5 }
    """)
    for name in ("base", "shoulder"):
        assert s.joint(name).initial_q == pytest.approx(expected[name])
        assert s.joint(name).reference == Constant(pytest.approx(expected[name]))
    # a named joint without q also starts at the keyframe
    assert s.joint("elbow").initial_q == pytest.approx(0.3)
    assert s.joint("elbow").initial_qd == 0.5


def test_mass_damper_plant(tmp_path):
    s = load_text(tmp_path, """
        name = "md"
        duration = 2
        physics_dt = 0.002
        seed = 4
        integrator = "rk4"
        [plant]
        model = "mass_damper"
        J = 2.5
        B = 0.5
    """)
    assert s.joint_names == ("link",)
    assert dict(s.plant_params) == {"J": 2.5, "B": 0.5}
    assert (s.duration, s.physics_dt, s.seed, s.integrator) == (2.0, 0.002, 4, "rk4")
    assert type(s.seed) is int
    link = s.joint("link")
    assert link.gains == PIDGains(kp=100.0, kd=20.0)
    assert link.initial_q == 0.0 and link.reference == Constant(0.0)  # no keyframe: zero


def test_scenario_is_immutable():
    s = sc.load(THREE_JOINT)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.duration = 10.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.joints[0].controller = "hold"
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.joints[0].sensor.noise_sd = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.joints[0].gains.kp = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.joints[0].reference.amplitude = 1.0
    with pytest.raises(TypeError):
        s.plant_params["gravity"] = False
    assert isinstance(s.joints, tuple)
    # data() is a fresh copy: editing it changes nothing
    d = s.data()
    d["duration"] = 99.0
    assert s.data()["duration"] == 6.0


# --- the resolved document ------------------------------------------------------------------------------

ROUND_TRIP_EXTRA = {
    "defaults": BASE + """
        [default]
        controller = "hold"
        [joints.shoulder]
        actuator = { kind = "cylinder" }
        sensor = { noise_sd = 0.001, quantization = 1e-4 }
        disturbance = { kind = "sum", terms = [{ kind = "ramp", slope = 2.0 }, { kind = "constant", value = 1 }] }
        [joints.elbow]
        initial = { q = 0.2, qd = -0.1 }
        reference = { kind = "chirp", amplitude = 0.1, omega0 = 1, omega1 = 5, duration = 2 }
        gains = { kp = 40 }
    """,
    "mass_damper": """
        name = "md"
        description = "a one-DOF plant"
        duration = 1
        physics_dt = 0.0005
        [plant]
        model = "mass_damper"
        J = 3
        [default]
        control_dt = 0.002
    """,
}


@pytest.mark.parametrize("path", BUNDLED, ids=lambda p: p.stem)
def test_resolved_document_round_trips_bundled(path):
    round_trip(sc.load(path))


@pytest.mark.parametrize("case", list(ROUND_TRIP_EXTRA))
def test_resolved_document_round_trips(tmp_path, case):
    s = load_text(tmp_path, ROUND_TRIP_EXTRA[case])
    round_trip(s)
    # the document written next to a run re-loads to the same run as a file, too
    path = tmp_path / "scenario.toml"
    path.write_text(s.document, encoding="utf-8")
    again = sc.load(path)
    assert [joint_summary(j) for j in again.joints] == [joint_summary(j) for j in s.joints]


def test_resolved_document_is_complete():
    doc = tomllib.loads(sc.load(ELBOW_STEP).document)
    assert set(doc["joints"]) == {"base", "shoulder", "elbow"}
    assert doc["integrator"] == "implicitfast" and doc["plant"] == {"model": "arm", "gravity": True, "lock": []}
    base = doc["joints"]["base"]
    assert base["gains"] == dict(PLANTS["arm"].defaults["base"].gains)
    assert base["reference"] == {"kind": "constant", "value": 0.0}
    assert base["control_dt"] == 0.001 and base["initial"] == {"q": 0.0, "qd": 0.0}


# --- [default] ------------------------------------------------------------------------------------------


def test_default_controller_for_unnamed_joints(tmp_path):
    s = load_text(tmp_path, BASE + """
        [default]
        controller = "hold"
        [joints.elbow]
        reference = { kind = "step", amplitude = 0.1 }
    """)
    assert s.joint("base").controller == "hold" and s.joint("base").gains == HoldGains()
    assert s.joint("shoulder").controller == "hold"
    # a named joint is not affected by [default]
    assert s.joint("elbow").controller == "pid"
    assert s.joint("elbow").gains == PIDGains(**PLANTS["arm"].defaults["elbow"].gains)


def test_default_control_dt_and_gains(tmp_path):
    s = load_text(tmp_path, BASE + """
        [default]
        control_dt = 0.005
        gains = { kp = 1.0, kd = 2.0 }
        [joints.elbow]
    """)
    for name in ("base", "shoulder"):
        j = s.joint(name)
        assert j.control_dt == 0.005 and j.steps_per_sample == 5
        assert j.gains == PIDGains(kp=1.0, kd=2.0)
    assert s.joint("elbow").control_dt == 0.001
    assert s.joint("elbow").gains == PIDGains(**PLANTS["arm"].defaults["elbow"].gains)


def test_default_errors(tmp_path):
    msg = load_error(tmp_path, BASE + "[default]\ncontroler = 'hold'\n")
    assert "default.controler: unknown key (did you mean 'controller'?)" in msg
    msg = load_error(tmp_path, BASE + "[default]\ngains = { kp = -1.0 }\n")
    assert "default.gains.kp: expected >= 0, got -1.0" in msg
    msg = load_error(tmp_path, BASE + "[default]\ncontrol_dt = 0.0025\n")
    assert "default.control_dt: expected a whole multiple of physics_dt = 0.001 s" in msg


def test_plant_lock_removes_joints():
    s = sc.load(ELBOW_STEP, {"plant.lock": ["base", "shoulder"]})
    assert s.joint_names == ("elbow",)
    with pytest.raises(InputError, match="plant.lock: unknown joint 'wrist'"):
        sc.load(ELBOW_STEP, {"plant.lock": ["wrist"]})
    with pytest.raises(InputError, match="plant.lock: expected at least one joint left free"):
        sc.load(ELBOW_STEP, {"plant.lock": ["base", "shoulder", "elbow"]})
    with pytest.raises(InputError, match="joints.elbow: joint 'elbow' is locked"):
        sc.load(ELBOW_STEP, {"plant.lock": ["elbow"]})
    with pytest.raises(InputError, match="plant.lock: expected an array of joint names"):
        sc.load(ELBOW_STEP, {"plant.lock": "base"})


def test_loading_a_scenario_imports_no_compiler():
    # loading reads the components' declarations; their compiled code (numba) is built when the pipeline is
    # composed, so a bad file is refused without paying for the compiler's import (hydrosim.precompile)
    import subprocess

    from tests_support import ROOT

    code = ("import sys, hydrosim; sc = hydrosim.load('elbow_hydraulic_sine_power_unit'); "
            "print(any(j.actuator.kind == 'servo_valve' for j in sc.joints), 'numba' in sys.modules, "
            "'hydrosim.core.pipeline' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.split() == ["True", "False", "False"]
