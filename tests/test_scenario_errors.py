"""Bad scenario input: one InputError per kind (the file, the key path and what was expected, on one line)."""

from __future__ import annotations

import dataclasses

import pytest
from scenario_support import BASE, ELBOW_STEP, ROOT, load_error, load_text

from hydrosim.core import scenario as sc
from hydrosim.core.plants import PLANTS
from hydrosim.errors import InputError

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


def test_default_table_is_checked_even_when_every_joint_is_named(tmp_path):
    text = sc.load(ELBOW_STEP).document + '\n[default]\ncontroller = "nonsense"\n'
    msg = load_error(tmp_path, text)
    assert "default.controller" in msg and "unknown controller 'nonsense'" in msg
    text = sc.load(ELBOW_STEP).document + "\n[default]\ncontrol_dt = -1.0\n"
    assert "default.control_dt" in load_error(tmp_path, text)


def test_non_finite_seed_says_finite():
    with pytest.raises(InputError, match="seed: expected a finite number"):
        sc.load(ELBOW_STEP, {"seed": float("nan")})
