"""Tests of a scenario's overrides (hydrosim.core.overrides): ``--set`` paths, controller swaps and
``Scenario.replace``, which must equal loading with the same overrides."""

from __future__ import annotations

import tomllib

import pytest
from scenario_support import ELBOW_STEP, THREE_JOINT

from controllers.hold import HoldGains
from controllers.pid import PIDGains
from hydrosim.core import overrides as ov
from hydrosim.core import scenario as sc
from hydrosim.core.plants import PLANTS
from hydrosim.core.signals import Constant, Step
from hydrosim.errors import InputError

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
