"""An episode's scenario derived from the task's (Scenario.replace validating only the tables the variations
change, hydrosim.core.scenario._derive) is the Scenario the loader gives for the same overrides, field for field,
and a drawn value out of range is refused as the loader refuses it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import hydrosim
from hydrosim.core import scenario as sc
from hydrosim.core.overrides import set_path
from hydrosim.envs.variations import DEFAULTS, Variations
from hydrosim.errors import InputError

ENVS = {"hydrosim/ElbowTracking-v0": "elbow_hydraulic_sine", "hydrosim/ThreeJoint-v0": "three_joint_demo"}


def _validated(base: sc.Scenario, overrides) -> sc.Scenario:
    """The whole validation (from_dict) of base's given document with the overrides set: what the loader runs."""
    doc = base.given()
    for key, value in overrides.items():
        set_path(doc, key, value, base.source)
    return sc.from_dict(doc, base.source, allow_code=base.allow_code)


def _assert_same(got: sc.Scenario, want: sc.Scenario) -> None:
    for f in dataclasses.fields(sc.Scenario):
        if f.name == "joints":
            continue
        assert getattr(got, f.name) == getattr(want, f.name), f.name
    assert got.joint_names == want.joint_names
    for a, b in zip(got.joints, want.joints, strict=True):
        for f in dataclasses.fields(sc.JointSpec):
            assert getattr(a, f.name) == getattr(b, f.name), (a.name, f.name)
    assert got.document == want.document and got.origin == want.origin  # the text, key order included
    assert got == want


@pytest.fixture
def whole_validations(monkeypatch):
    """Counts the calls of the whole validation (from_dict) that Scenario.replace makes."""
    calls = []
    real = sc.from_dict

    def counted(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(sc, "from_dict", counted)
    return calls


@pytest.mark.parametrize("env_id", list(ENVS))
def test_an_episode_scenario_derived_is_the_whole_validations_field_for_field(env_id, whole_validations):
    base = hydrosim.load(ENVS[env_id])
    variations = Variations.parse(DEFAULTS[env_id])
    whole_validations.clear()  # the load's
    for seed in range(40):
        draws = variations.draw(np.random.default_rng(seed))
        got = base.replace(draws)
        assert not whole_validations  # derived: the whole document was not validated again
        _assert_same(got, _validated(base, draws))
        whole_validations.clear()
    _assert_same(got, hydrosim.load(ENVS[env_id], draws))  # and the file loaded with the draws


def test_the_derived_tables_follow_their_defaults():
    """A reference that the file does not give follows the drawn initial angle (held there); a sensor or an
    actuator table given in part keeps its other defaults; a seed alone is derived too."""
    base = sc.from_dict({"name": "t", "duration": 0.2, "physics_dt": 0.001, "plant": {"model": "arm"},
                         "joints": {"elbow": {"controller": "pid", "initial": {"q": 0.1}}}})
    for ov in ({"joints.elbow.initial.q": 0.3}, {"joints.elbow.initial.qd": 0.2},
               {"joints.elbow.sensor.quantization": 1e-4}, {"seed": 5},
               {"joints.elbow.actuator.kind": "torque", "joints.elbow.actuator.limit": 80.0},
               {"joints.elbow.disturbance.kind": "sine", "joints.elbow.disturbance.amplitude": 2.0,
                "joints.elbow.disturbance.omega": 3.0}):
        got = base.replace(ov)
        _assert_same(got, _validated(base, ov))
    assert base.replace({"joints.elbow.initial.q": 0.3}).joint("elbow").reference == sc.Constant(0.3)


@pytest.mark.parametrize("ov", [
    {"joints.elbow.initial.q": 2e3},
    {"joints.elbow.initial.qd": float("nan")},
    {"joints.elbow.initial.foo": 1.0},
    {"joints.elbow.reference.amplitude": 1e6},
    {"joints.elbow.reference.omega": float("inf")},
    {"joints.elbow.disturbance.value": float("nan")},
    {"joints.elbow.sensor.noise_sd": -1e-4},
    {"joints.elbow.sensor.quantization": 1e-15},
    {"joints.elbow.actuator.bulk_modulus": -1.0},
    {"joints.elbow.actuator.supply_pressure": 0.0},
    {"joints.elbow.actuator.rated_flow": "fast"},
    {"joints.elbow.reference": "sine"},
    {"seed": -1},
])
def test_a_drawn_value_out_of_range_is_refused_as_the_loader_refuses_it(ov, whole_validations):
    base = hydrosim.load("elbow_hydraulic_sine")
    with pytest.raises(InputError) as loaded:
        _validated(base, ov)
    whole_validations.clear()
    with pytest.raises(InputError) as derived:
        base.replace(ov)
    assert not whole_validations
    assert str(derived.value) == str(loaded.value)


@pytest.mark.parametrize("ov", [
    {"joints.elbow.gains.k": 5.0},                  # another table of the joint
    {"duration": 1.0},                              # a top-level value the tables depend on
    {"joints.base.initial.q": 0.1},                 # a joint the file does not name (held by the default)
    {"joints.elbow.gains.lam": 20.0, "joints.elbow.initial.q": 0.1},  # a derived table beside another
])
def test_other_overrides_are_validated_whole(ov, whole_validations):
    base = hydrosim.load("elbow_hydraulic_sine")
    try:
        want = _validated(base, ov)
    except InputError as exc:
        whole_validations.clear()
        with pytest.raises(InputError, match=str(exc).split(": ", 1)[0]):
            base.replace(ov)
        assert whole_validations
        return
    whole_validations.clear()
    _assert_same(base.replace(ov), want)
    assert whole_validations == [1]


def test_a_joint_with_faults_is_validated_whole(whole_validations):
    """A joint's faults are parsed against its actuator: a joint with faults is not derived."""
    base = sc.from_dict({"name": "t", "duration": 0.2, "physics_dt": 0.001, "plant": {"model": "arm"},
                         "joints": {"elbow": {"controller": "pid", "faults": [
                             {"kind": "sensor_bias", "start": 0.05, "end": 0.1, "value": 0.01}]}}})
    whole_validations.clear()
    ov = {"joints.elbow.initial.q": 0.2}
    _assert_same(base.replace(ov), _validated(base, ov))
    assert whole_validations == [1, 1]


def test_replace_leaves_the_scenarios_given_document_as_it_was():
    """replace copies only the tables along its override paths (the rest shared with the base, read only): the
    base's given document and text are unchanged by any replace, an array index included."""
    base = hydrosim.load("elbow_hydraulic_sine")
    before, text = base.given(), base.origin
    ov = {"joints.shoulder.reference.terms.1.amplitude": -0.1, "joints.elbow.initial.q": 0.02,
          "joints.elbow.actuator.bulk_modulus": 1.3e9, "joints.elbow.gains.lam": 25.0, "seed": 3}
    for keys in (list(ov), ["joints.shoulder.reference.terms.1.amplitude"], ["joints.elbow.gains.lam"]):
        part = {k: ov[k] for k in keys}
        _assert_same(base.replace(part), _validated(base, part))
    with pytest.raises(InputError, match="not a table"):
        base.replace({"joints.elbow.controller.x": 1.0})
    assert base.given() == before and base.origin == text
    assert base.replace(ov).joint("shoulder").reference.terms[1].amplitude == -0.1
