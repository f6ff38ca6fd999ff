"""Tests of the scenario loader (hydrosim.core.scenario): bundled files, defaults, overrides, the resolved
document's round trip, and one InputError per kind of bad input (file, key path and what was expected).

Only loading is exercised (no simulation runs).
"""

from __future__ import annotations

import dataclasses
import shutil
import sys
import textwrap
import tomllib
from pathlib import Path

import mujoco
import pytest

from controllers.hold import HoldGains
from controllers.pid import PID, PIDGains
from hydrosim.core import overrides as ov
from hydrosim.core import scenario as sc
from hydrosim.core.actuators import CylinderActuator, TorqueActuator
from hydrosim.core.plants import PLANTS
from hydrosim.core.signals import Constant, Sine, SmoothStep, Step, parse_signal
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


def _round_trip(s: sc.Scenario) -> None:
    again = sc.from_dict(tomllib.loads(s.document), s.source, allow_code=s.allow_code)
    assert again.document == s.document
    assert (again.name, again.duration, again.physics_dt, again.seed, again.integrator) == \
        (s.name, s.duration, s.physics_dt, s.seed, s.integrator)
    assert again.plant is s.plant and dict(again.plant_params) == dict(s.plant_params)
    assert [joint_summary(j) for j in again.joints] == [joint_summary(j) for j in s.joints]


@pytest.mark.parametrize("path", BUNDLED, ids=lambda p: p.stem)
def test_resolved_document_round_trips_bundled(path):
    _round_trip(sc.load(path))


@pytest.mark.parametrize("case", list(ROUND_TRIP_EXTRA))
def test_resolved_document_round_trips(tmp_path, case):
    s = load_text(tmp_path, ROUND_TRIP_EXTRA[case])
    _round_trip(s)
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


# --- overrides ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("text, expected", [
    ("joints.elbow.gains.kp=40", ("joints.elbow.gains.kp", 40)),
    (" duration = 2.5 ", ("duration", 2.5)),
    ("plant.gravity=false", ("plant.gravity", False)),
    ("joints.elbow.controller=hold", ("joints.elbow.controller", "hold")),  # not TOML: kept as a string
    ('name="quoted"', ("name", "quoted")),
    ("description=a b = c", ("description", "a b = c")),
    ("physics_dt=1e-4", ("physics_dt", 1e-4)),
    ("joints.elbow.reference={kind='step', amplitude=0.1}",
     ("joints.elbow.reference", {"kind": "step", "amplitude": 0.1})),
])
def test_parse_override(text, expected):
    key, value = ov.parse_override(text)
    assert (key, value) == expected
    assert type(value) is type(expected[1])


@pytest.mark.parametrize("text", ["duration", "=3", "a..b=1", "a b=1", ".a=1"])
def test_parse_override_rejects_bad_keys(text):
    with pytest.raises(InputError) as info:
        ov.parse_override(text)
    assert str(info.value).startswith(f"--set: {text}: expected KEY.PATH=VALUE")


def test_parse_controller_swap():
    assert ov.parse_controller_swap(" elbow = hold ") == ("elbow", "hold")
    for bad in ("elbow", "=pid", "elbow="):
        with pytest.raises(InputError, match="expected JOINT=CONTROLLER"):
            ov.parse_controller_swap(bad)


def test_load_applies_overrides():
    overrides = dict(ov.parse_override(t) for t in (
        "joints.elbow.gains.kp=40", "duration=1.5", "joints.base.initial.q=0.2",
        "joints.shoulder.sensor.noise_sd=0.01", "plant.gravity=false"))
    s = sc.load(ELBOW_STEP, overrides=overrides)
    assert s.joint("elbow").gains.kp == 40.0
    assert s.joint("elbow").gains.ki == 6.0e4  # the other gains of the file stay
    assert s.duration == 1.5
    assert s.joint("base").initial_q == 0.2 and s.joint("base").reference == Constant(0.2)
    assert s.joint("base").named  # an override names the joint; it keeps the plant's default controller
    assert s.joint("base").gains == PIDGains(**PLANTS["arm"].defaults["base"].gains)
    assert s.joint("shoulder").sensor.noise_sd == 0.01
    assert s.plant_params["gravity"] is False
    assert tomllib.loads(s.document)["joints"]["elbow"]["gains"]["kp"] == 40
    # the file itself is untouched
    assert sc.load(ELBOW_STEP).joint("elbow").gains.kp == 6.0e4


def test_override_errors_name_the_file():
    with pytest.raises(InputError) as info:
        sc.load(ELBOW_STEP, overrides={"durration": 2.0})
    assert str(info.value).startswith(f"{ELBOW_STEP}: durration: unknown key (did you mean 'duration'?)")
    with pytest.raises(InputError) as info:
        sc.load(ELBOW_STEP, overrides={"name.first": "x"})
    assert str(info.value) == f"{ELBOW_STEP}: name: cannot set name.first: this key is not a table"
    with pytest.raises(InputError) as info:
        sc.load(ELBOW_STEP, overrides={"joints.elbow.gains.kp": -5})
    assert str(info.value) == f"{ELBOW_STEP}: joints.elbow.gains.kp: expected >= 0, got -5.0"


def test_controller_swap_resets_gains():
    s = sc.load(ELBOW_STEP, controllers={"elbow": "hold"})
    assert s.joint("elbow").controller == "hold" and s.joint("elbow").gains == HoldGains()
    # everything else of the joint stays
    assert s.joint("elbow").reference == Step(0.3, time=0.2)
    assert s.joint("elbow").control_dt == 0.002
    # swapping to the controller already there keeps the file's gains
    same = sc.load(ELBOW_STEP, controllers={"elbow": "pid"})
    assert same.joint("elbow").gains.u_max == 17700.0
    # back to pid from hold: the plant's default pid gains (the file had none for pid)
    s = sc.load(THREE_JOINT, controllers={"elbow": "pid"})
    assert s.joint("elbow").gains == PIDGains(**PLANTS["arm"].defaults["elbow"].gains)
    # an unnamed joint can be swapped as well
    s = sc.load(ELBOW_STEP, controllers={"base": "hold"})
    assert s.joint("base").controller == "hold" and s.joint("shoulder").controller == "pid"


def test_controller_swap_then_override_of_new_gains():
    s = sc.load(THREE_JOINT, controllers={"base": "pid"}, overrides={"joints.base.gains.kp": 1.0})
    # the swap is to the same controller, so the file's other gains are kept
    assert s.joint("base").gains.kp == 1.0 and s.joint("base").gains.velocity_feedback is True


def test_controller_swap_unknown_joint():
    with pytest.raises(InputError) as info:
        sc.load(ELBOW_STEP, controllers={"elbw": "hold"})
    msg = str(info.value)
    assert msg.startswith(f"{ELBOW_STEP}: joints.elbw: unknown joint 'elbw' (did you mean 'elbow'?)")


def test_scenario_replace():
    s = sc.load(ELBOW_STEP)
    r = s.replace(overrides={"duration": 1.5, "joints.elbow.gains.kd": 100.0}, controllers={"base": "hold"})
    assert r.duration == 1.5
    assert r.joint("elbow").gains.kd == 100.0 and r.joint("elbow").gains.kp == 6.0e4
    assert r.joint("base").controller == "hold" and r.joint("base").gains == HoldGains()
    assert r.source == s.source
    # the original is unchanged
    assert s.duration == 3.0 and s.joint("base").controller == "pid" and s.joint("elbow").gains.kd == 6.0e3
    # no change: the same document
    assert s.replace().document == s.document
    with pytest.raises(InputError, match=r"joints\.elbow\.gains\.kp: expected >= 0"):
        s.replace(overrides={"joints.elbow.gains.kp": -1.0})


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


# --- user controllers -----------------------------------------------------------------------------------

USER_MODULE = '''
from dataclasses import dataclass

from controllers.base import Controller


@dataclass(frozen=True)
class SpringGains:
    k: float = 1.0
    invert: bool = False


class Spring(Controller):
    name = "spring"
    Gains = SpringGains

    def __init__(self, gains, dt):
        super().__init__()
        self.gains, self.dt = gains, dt

    def reset(self, t0, y0, y_dot0=0.0):
        pass

    def update(self, t, y, xd, xd_dot, xd_ddot, y_dot=0.0):
        return self.gains.k * (xd - y)
'''


@pytest.fixture
def user_module(tmp_path, monkeypatch):
    name = "hydrosim_test_user_ctl"
    pkg = tmp_path / "user"
    pkg.mkdir()
    (pkg / f"{name}.py").write_text(USER_MODULE, encoding="utf-8")
    monkeypatch.syspath_prepend(str(pkg))
    yield name
    sys.modules.pop(name, None)


def test_user_controller_by_module_and_class(tmp_path, user_module):
    s = load_text(tmp_path, BASE + f"""
        [joints.elbow]
        controller = "{user_module}:Spring"
        gains = {{ k = 2.5, invert = true }}
    """, allow_code=True)
    elbow = s.joint("elbow")
    assert elbow.controller == f"{user_module}:Spring"
    assert elbow.controller_cls.__name__ == "Spring"
    assert elbow.controller_cls.__module__ == user_module
    assert elbow.gains == elbow.controller_cls.Gains(k=2.5, invert=True)
    assert elbow.controller_cls(elbow.gains, 0.001).update(0.0, 0.1, 0.3, 0.0, 0.0) == pytest.approx(0.5)
    _round_trip(s)


def test_user_controller_gain_errors(tmp_path, user_module):
    msg = load_error(tmp_path, BASE + f"[joints.elbow]\ncontroller = '{user_module}:Spring'\ngains = {{ kk = 1 }}\n",
                     allow_code=True)
    assert "joints.elbow.gains.kk: unknown gain (did you mean 'k'?)" in msg
    msg = load_error(tmp_path, BASE + f"[joints.elbow]\ncontroller = '{user_module}:Spring'\n"
                                      "gains = { invert = 1 }\n", allow_code=True)
    assert "joints.elbow.gains.invert: expected true or false" in msg


# --- bad input: one InputError each ---------------------------------------------------------------------


def test_file_not_found(tmp_path):
    path = tmp_path / "nope.toml"
    with pytest.raises(InputError) as info:
        sc.load(path)
    assert str(info.value) == f"{path}: file not found"


def test_malformed_toml(tmp_path):
    msg = load_error(tmp_path, 'name = "t"\nduration = \n')
    assert "malformed TOML" in msg and "line 2" in msg


def test_unknown_top_level_key_suggests(tmp_path):
    msg = load_error(tmp_path, BASE.replace("duration", "durration"))
    assert ": durration: unknown key (did you mean 'duration'?)" in msg
    assert "expected one of: name, description, duration" in msg


@pytest.mark.parametrize("line, key, expected", [
    ('duration = "3"', "duration", "expected a number, got string '3'"),
    ("duration = true", "duration", "expected a number, got boolean true"),
    ("duration = -1", "duration", "expected a number > 0.0, got -1"),
    ("duration = 0", "duration", "expected a number > 0.0, got 0"),
    ("physics_dt = 0", "physics_dt", "expected a number > 0.0, got 0"),
    ("physics_dt = 0.5", "physics_dt", "expected a number <= 0.1, got 0.5"),
    ("duration = nan", "duration", "expected a finite number, got nan"),
    ("duration = inf", "duration", "expected a finite number, got inf"),
    ("physics_dt = -inf", "physics_dt", "expected a finite number, got -inf"),
    ("seed = -1", "seed", "expected a number >= 0"),
    ("seed = 1.5", "seed", "expected a whole number, got 1.5"),
    ('integrator = "rk45"', "integrator", "unknown value 'rk45' (did you mean 'rk4'?)"),
    ('name = "my run"', "name", "expected letters, digits, '_', '-' or '.' (not first), got 'my run'"),
    ("name = 3", "name", "expected a non-empty string, got int 3"),
    ("duration = 1e5", "duration", "expected at most 5e7 physics steps, got 1e+08"),
])
def test_top_level_values(tmp_path, line, key, expected):
    key_name = line.split(" ")[0]
    text = "\n".join(line if ln.startswith(f"{key_name} =") else ln for ln in BASE.splitlines())
    if f"{key_name} =" not in BASE:
        text = line + "\n" + BASE
    msg = load_error(tmp_path, text)
    assert f": {key}: {expected}" in msg


@pytest.mark.parametrize("drop, key, expected", [
    ('name = "t"', "name", "missing value"),
    ("duration = 1.0", "duration", "missing value"),
    ("physics_dt = 0.001", "physics_dt", "missing value"),
    ('model = "arm"', "plant.model", "missing value"),
    ('[plant]\nmodel = "arm"', "plant", "missing table"),
])
def test_missing_required_keys(tmp_path, drop, key, expected):
    assert drop in BASE
    msg = load_error(tmp_path, BASE.replace(drop, ""))
    assert msg.endswith(f": {key}: {expected}")


@pytest.mark.parametrize("plant, key, expected", [
    ('model = "arms"', "plant.model", "unknown value 'arms' (did you mean 'arm'?)"),
    ('model = "arm"\ngravty = false', "plant.gravty", "unknown key (did you mean 'gravity'?)"),
    ('model = "arm"\ngravity = 1', "plant.gravity", "expected true or false, got int 1"),
    ('model = "mass_damper"\nJ = 0', "plant.J", "expected a number >= 1e-06, got 0"),
    ('model = "mass_damper"\nJ = 1e-300', "plant.J", "expected a number >= 1e-06, got 1e-300"),
    ('model = "mass_damper"\nB = -0.1', "plant.B", "expected a number >= 0.0, got -0.1"),
    ('model = "mass_damper"\nJ = nan', "plant.J", "expected a finite number, got nan"),
])
def test_plant_errors(tmp_path, plant, key, expected):
    msg = load_error(tmp_path, BASE.replace('model = "arm"', plant))
    assert f": {key}: {expected}" in msg


def test_missing_model_file(tmp_path, monkeypatch):
    missing = tmp_path / "gone" / "scene.xml"
    monkeypatch.setitem(PLANTS, "arm", dataclasses.replace(PLANTS["arm"], xml=missing))
    msg = load_error(tmp_path, BASE)
    assert ": plant.model: model file of 'arm' not found" in msg
    assert str(missing) in msg


def test_missing_model_file_is_restored():
    """monkeypatch.setitem above is undone: the real model is back (guards against a leaking patch)."""
    assert PLANTS["arm"].xml == ROOT / "models" / "arm" / "scene.xml"
    assert PLANTS["arm"].xml.is_file()


JOINT_CASES = [
    # (joint table lines, key path, expected substring)
    ("[joints.wrist]", "joints.wrist", "unknown joint 'wrist'; expected one of: base, shoulder, elbow"),
    ("[joints.elbw]", "joints.elbw", "(did you mean 'elbow'?)"),
    ("[joints.elbow]\ncontroler = 'pid'", "joints.elbow.controler", "unknown key (did you mean 'controller'?)"),
    ("[joints.elbow]\ncontroller = 'pdi'", "joints.elbow.controller",
     "unknown controller 'pdi' (did you mean 'pid'?); expected one of: hold, pid"),
    ("[joints.elbow]\ncontroller = 'no_such_module_xyz:Ctl'", "joints.elbow.controller",
     "cannot load controller 'no_such_module_xyz:Ctl'"),
    ("[joints.elbow]\ncontroller = 'controllers.pid:Nope'", "joints.elbow.controller",
     "cannot load controller 'controllers.pid:Nope'"),
    ("[joints.elbow]\ncontroller = 'fractions:Fraction'", "joints.elbow.controller",
     "is not a controller class"),
    ("[joints.elbow]\ncontroller = 3", "joints.elbow.controller", "expected a non-empty string, got int 3"),
    ("[joints.elbow]\nactuator = { kind = 'valve' }", "joints.elbow.actuator.kind",
     "unknown value 'valve' (did you mean 'servo_valve'?); "
     "expected one of: torque, servo_motor, cylinder, servo_valve"),
    ("[joints.elbow]\nactuator = { kind = 'torque', limit = 0 }", "joints.elbow.actuator.limit",
     "expected a number > 0.0, got 0"),
    ("[joints.elbow]\nactuator = { kind = 'torque', limmit = 5 }", "joints.elbow.actuator.limmit",
     "unknown key (did you mean 'limit'?)"),
    ("[joints.base]\nactuator = { kind = 'cylinder' }", "joints.base.actuator.kind",
     "a cylinder needs a cylinder tendon on this joint"),
    ("[joints.elbow]\nactuator = { kind = 'cylinder', tendon = 'nope' }", "joints.elbow.actuator.tendon",
     "a cylinder needs a cylinder tendon on this joint; tendons in the model: shoulder_cyl, elbow_cyl"),
    ("[joints.elbow]\nactuator = { kind = 'cylinder', area = -1 }", "joints.elbow.actuator.area",
     "expected a number > 0.0"),
    ("[joints.elbow]\nreference = { kind = 'sinus', amplitude = 1, omega = 1 }", "joints.elbow.reference.kind",
     "unknown value 'sinus' (did you mean 'sine'?)"),
    ("[joints.elbow]\nreference = { kind = 'smooth_step', amplitude = 1, duration = 0 }",
     "joints.elbow.reference.duration", "expected a number > 0.0, got 0"),
    ("[joints.elbow]\nreference = { kind = 'step', amplitude = 1, time = -0.1 }", "joints.elbow.reference.time",
     "expected a number >= 0.0, got -0.1"),
    ("[joints.elbow]\nreference = { kind = 'sine', amplitude = nan, omega = 1 }",
     "joints.elbow.reference.amplitude", "expected a finite number, got nan"),
    ("[joints.elbow]\ndisturbance = { kind = 'sum', terms = [{ kind = 'constant', value = 1 }, "
     "{ kind = 'sine', amplitude = 1, omega = -1 }] }", "joints.elbow.disturbance.terms[1].omega",
     "expected a number >= 0.0, got -1"),
    ("[joints.elbow]\nreference = 0.3", "joints.elbow.reference", "expected a signal table with a 'kind'"),
    ("[joints.elbow]\ncontrol_dt = 0", "joints.elbow.control_dt", "expected a number > 0.0, got 0"),
    ("[joints.elbow]\ncontrol_dt = 0.0015", "joints.elbow.control_dt",
     "expected a whole multiple of physics_dt = 0.001 s, got 0.0015 s (1.5 steps)"),
    ("[joints.elbow]\ncontrol_dt = 0.0005", "joints.elbow.control_dt",
     "expected a whole multiple of physics_dt = 0.001 s, got 0.0005 s (0.5 steps)"),
    ("[joints.elbow]\ngains = { kpp = 1.0 }", "joints.elbow.gains.kpp",
     "unknown gain (did you mean 'kp'?); expected one of: kp, ki, kd, tf, u_max, velocity_feedback"),
    ("[joints.elbow]\ngains = { kp = -1 }", "joints.elbow.gains.kp", "expected >= 0, got -1"),
    ("[joints.elbow]\ngains = { u_max = 0 }", "joints.elbow.gains.u_max", "expected > 0, got 0"),
    ("[joints.elbow]\ngains = { kd = inf }", "joints.elbow.gains.kd", "expected a finite number, got inf"),
    ("[joints.elbow]\ngains = { kp = '40' }", "joints.elbow.gains.kp", "expected a number"),
    ("[joints.elbow]\ngains = { velocity_feedback = 1 }", "joints.elbow.gains.velocity_feedback",
     "expected true or false"),
    ("[joints.elbow]\ncontroller = 'hold'\ngains = { kp = 1 }", "joints.elbow.gains.kp", "unknown gain"),
    ("[joints.elbow]\ngains = 3", "joints.elbow.gains", "expected a table, got int 3"),
    ("[joints.elbow]\ninitial = { q = 0.1, qdd = 0 }", "joints.elbow.initial.qdd",
     "unknown key (did you mean 'qd'?)"),
    ("[joints.elbow]\ninitial = { q = inf }", "joints.elbow.initial.q", "expected a finite number, got inf"),
    ("[joints.elbow]\nsensor = { noise_sd = -0.1 }", "joints.elbow.sensor.noise_sd",
     "expected a number >= 0.0, got -0.1"),
    ("[joints.elbow]\nsensor = { quantisation = 0.1 }", "joints.elbow.sensor.quantisation",
     "unknown key (did you mean 'quantization'?)"),
    ("[joints]\nelbow = 3", "joints.elbow", "expected a table, got int 3"),
]


@pytest.mark.parametrize("lines, key, expected", JOINT_CASES, ids=[c[1] + ":" + c[2][:25] for c in JOINT_CASES])
def test_joint_errors(tmp_path, lines, key, expected):
    msg = load_error(tmp_path, BASE + "\n" + lines + "\n", allow_code=True)  # some name code: allowed here
    assert f": {key}: " in msg, msg
    assert expected in msg, msg


def test_valid_edge_values_load(tmp_path):
    """The accepted side of the bounds checked above."""
    text = BASE.replace("physics_dt = 0.001", "physics_dt = 0.1")
    s = load_text(tmp_path, "seed = 7.0\n" + text + """
        [joints.elbow]
        control_dt = 0.30000000000000004
        sensor = { noise_sd = 0, quantization = 0 }
        reference = { kind = "sine", amplitude = 1, omega = 0 }
        actuator = { kind = "cylinder", timeconst = 0 }
    """)
    assert s.physics_dt == 0.1  # the maximum is inclusive
    assert s.seed == 7 and type(s.seed) is int  # a whole float is an integer seed
    assert s.joint("elbow").steps_per_sample == 3  # 0.3 / 0.1 within the rounding tolerance
    assert s.joint("elbow").sensor == sc.SensorSpec(0.0, 0.0)
    assert s.joint("elbow").reference.value(1.0)[0] == 0.0  # omega = 0 is allowed: sin(0)
    assert s.joint("elbow").actuator.params["tendon"] == "elbow_cyl"  # the joint's default tendon
    assert s.joint("elbow").actuator.params["timeconst"] == 0.0


def test_replace_equals_loading_with_the_same_overrides():
    # defaults that follow other values (the held reference follows the initial angle, a default
    # control period follows physics_dt) follow them through replace as through load
    base = sc.load(ELBOW_STEP)
    over = {"joints.base.initial.q": 0.2, "physics_dt": 0.002}
    replaced = base.replace(overrides=over)
    loaded = sc.load(ELBOW_STEP, over)
    assert replaced.document == loaded.document
    assert replaced.joint("base").reference == Constant(0.2)
    assert replaced.joint("base").control_dt == 0.002
    assert replaced.joints == loaded.joints  # actuators compare by value


def test_default_table_is_checked_even_when_every_joint_is_named(tmp_path):
    text = sc.load(ELBOW_STEP).document + '\n[default]\ncontroller = "nonsense"\n'
    msg = load_error(tmp_path, text)
    assert "default.controller" in msg and "unknown controller 'nonsense'" in msg
    text = sc.load(ELBOW_STEP).document + "\n[default]\ncontrol_dt = -1.0\n"
    assert "default.control_dt" in load_error(tmp_path, text)


def test_user_module_that_fails_to_import_is_an_input_error(tmp_path, monkeypatch):
    (tmp_path / "broken_law.py").write_text("def oops(:\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(InputError, match="cannot load controller 'broken_law:Law': SyntaxError"):
        sc.load(ELBOW_STEP, controllers={"elbow": "broken_law:Law"}, allow_code=True)


def test_non_finite_seed_says_finite():
    with pytest.raises(InputError, match="seed: expected a finite number"):
        sc.load(ELBOW_STEP, {"seed": float("nan")})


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


def test_code_named_by_a_file_is_not_imported_without_the_opt_in(tmp_path, user_module):
    """A scenario file is data: a module:Class controller (or gains_for key) is refused, unimported, unless
    the person running it allows code; the refusal comes before any other check of the file."""
    for text in (f"[joints.elbow]\ncontroller = '{user_module}:Spring'\n",
                 f"[joints.elbow]\ncontroller = 'pid'\n[joints.elbow.gains_for.'{user_module}:Spring']\nk = 1.0\n"):
        msg = load_error(tmp_path, BASE + text)
        assert "names Python code outside the registry" in msg and "--allow-code" in msg
        assert user_module not in sys.modules  # nothing was imported
    s = load_text(tmp_path, BASE + f"[joints.elbow]\ncontroller = '{user_module}:Spring'\n", allow_code=True)
    assert user_module in sys.modules and s.allow_code
    assert s.replace({"duration": 0.5}).joint("elbow").controller_cls.__name__ == "Spring"  # replace keeps it


def test_loading_a_scenario_imports_no_compiler():
    # loading reads the components' declarations; their compiled code (numba) is built when the pipeline is
    # composed, so a bad file is refused without paying for the compiler's import (hydrosim.precompile)
    import subprocess
    import sys

    from tests_support import ROOT

    code = ("import sys, hydrosim; sc = hydrosim.load('elbow_hydraulic_sine_power_unit'); "
            "print(any(j.actuator.kind == 'servo_valve' for j in sc.joints), 'numba' in sys.modules, "
            "'hydrosim.core.pipeline' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.split() == ["True", "False", "False"]
