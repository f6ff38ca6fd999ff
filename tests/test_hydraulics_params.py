"""The valve-cylinder's parameters (hydrosim.core.hydraulics.params): the elbow and shoulder tables, the
checks of each field and key, errors carrying their key."""

from __future__ import annotations

import dataclasses
import math

import pytest
from hydraulics_support import P

from hydrosim.core import hydraulics as hy
from hydrosim.core.hydraulics import (
    BAR,
    ValveCylinderParams,
    linearise,
)

# ---------------------------------------------------------------------------------------------------
# parameters
# ---------------------------------------------------------------------------------------------------

INVALID = [
    ("bulk_modulus", 0.0),
    ("bulk_modulus", -1e9),
    ("supply_pressure", 3e5),          # == tank
    ("supply_pressure", 1e5),          # < tank
    ("tank_pressure", -2e5),           # below vacuum
    ("bore_area", 0.0),
    ("rod_side_area", 0.0),
    ("rod_side_area", 4e-3),           # > bore area
    ("stroke", 0.0),
    ("stroke", -0.1),
    ("internal_leakage", -1e-14),
    ("external_leakage", -1e-14),
    ("bleed", -1e-12),
    ("coulomb_friction", -1.0),
    ("breakaway_friction", 500.0),     # < Coulomb
    ("breakaway_velocity", 0.0),
    ("viscous_friction", -1.0),
    ("stop_stiffness", -1.0),
    ("stop_damping", -1.0),
    ("stop_transition", -1e-3),
    ("spool_frequency", 0.0),
    ("spool_damping", 0.0),
    ("spool_limit", 0.0),
    ("transition_pressure", 0.0),
    ("dead_volume_a", 0.0),
    ("dead_volume_b", -1e-4),
    ("min_volume", 0.0),
    ("rated_flow", 0.0),
    ("rated_pressure_drop", 0.0),
    ("air_fraction", -1e-4),
    ("cavitation_pressure", -1.0),
    ("max_substep", 0.0),
    ("bulk_modulus", float("nan")),
    ("supply_pressure", float("inf")),
    ("stroke", float("nan")),
    ("bleed", float("-inf")),
    ("viscous_friction", "2000"),
    ("stop_damping", True),
]


@pytest.mark.parametrize(("name", "value"), INVALID)
def test_invalid_parameter_names_the_field(name, value):
    with pytest.raises(ValueError, match=rf"^{name}: expected"):
        ValveCylinderParams(**{name: value})
    with pytest.raises(ValueError, match=rf"^{name}: expected"):
        ValveCylinderParams.from_mapping({name: value})


def test_defaults_are_the_elbow_table():
    p = ValveCylinderParams.elbow()
    assert p == ValveCylinderParams()
    assert p.bore_area == pytest.approx(math.pi / 4 * 0.063**2)
    assert p.rod_side_area == pytest.approx(math.pi / 4 * (0.063**2 - 0.036**2))
    assert (p.supply_pressure, p.tank_pressure, p.stroke) == (210e5, 3e5, 0.47)
    assert p.rated_flow == pytest.approx(40e-3 / 60)
    assert p.cross_leakage == pytest.approx(1e-14 + 1.25e-11)
    assert p.spool_omega == pytest.approx(2 * math.pi * 200)


def test_from_mapping_rejects_unknown_key_with_suggestion():
    known = ", ".join([f.name for f in dataclasses.fields(ValveCylinderParams)] + ["bore_diameter", "rod_diameter"])
    with pytest.raises(ValueError) as info:
        ValveCylinderParams.from_mapping({"supply_presure": 200e5})
    assert str(info.value) == ("supply_presure: unknown parameter (did you mean 'supply_pressure'?); "
                               f"expected one of: {known}")
    with pytest.raises(ValueError) as info:
        ValveCylinderParams.from_mapping({"zzz": 1.0})
    assert str(info.value) == f"zzz: unknown parameter; expected one of: {known}"


def test_every_parameter_table_checks_its_keys_with_the_one_check():
    """Gains (both builders), the valve, the circuit and the scenario's own tables: one message, from
    controllers.keys.check_known (python-control's keyword check), with the error class of the place."""
    from controllers.base import GainError, gains_from_mapping
    from controllers.design import SMCSPOGains
    from controllers.pid import PIDGains
    from hydrosim.core.hydraulics.circuit import CircuitParams
    from hydrosim.core.validate import check_keys
    from hydrosim.errors import InputError

    def names(cls):
        return ", ".join(f.name for f in dataclasses.fields(cls))

    cases = [
        (lambda: gains_from_mapping(PIDGains, {"kpp": 1.0}), GainError, "kpp: unknown gain (did you mean 'kp'?); "
         f"expected one of: {names(PIDGains)}"),
        (lambda: SMCSPOGains.from_mapping({"lamm": 30}), GainError, "lamm: unknown gain (did you mean 'lam'?); "
         f"expected one of: {names(SMCSPOGains)}"),
        (lambda: CircuitParams.from_mapping({"tank_presure": 1e5}), ValueError, "tank_presure: unknown parameter "
         f"(did you mean 'tank_pressure'?); expected one of: {names(CircuitParams)}"),
        (lambda: check_keys({"q": 0, "qdd": 0}, ("q", "qd"), "joints.elbow.initial", "f.toml"), InputError,
         "f.toml: joints.elbow.initial.qdd: unknown key (did you mean 'qd'?); expected one of: q, qd"),
    ]
    for build, error, message in cases:
        with pytest.raises(error) as info:
            build()
        assert str(info.value) == message


def test_from_mapping_values_and_diameters():
    p = ValveCylinderParams.from_mapping({"supply_pressure": 200e5, "stroke": 1, "bore_diameter": 0.1,
                                          "rod_diameter": 0.056})
    assert p.supply_pressure == 200e5 and p.stroke == 1.0 and isinstance(p.stroke, float)
    assert p.bore_area == pytest.approx(math.pi / 4 * 0.01)
    assert p.rod_side_area == pytest.approx(math.pi / 4 * (0.01 - 0.056**2))
    base = ValveCylinderParams.shoulder()
    assert ValveCylinderParams.from_mapping({}, base=base) == base
    assert ValveCylinderParams.from_mapping(base.to_dict()) == base
    with pytest.raises(ValueError, match=r"^rod_diameter: expected"):
        ValveCylinderParams.from_mapping({"bore_diameter": 0.1})
    with pytest.raises(ValueError, match=r"^rod_diameter: expected < bore_diameter"):
        ValveCylinderParams.from_mapping({"bore_diameter": 0.05, "rod_diameter": 0.06})
    with pytest.raises(ValueError, match=r"^bore_area: give either"):
        ValveCylinderParams.from_mapping({"bore_diameter": 0.1, "rod_diameter": 0.05, "bore_area": 1e-3})


def test_shoulder_is_valid_and_holds_like_the_elbow():
    s = ValveCylinderParams.shoulder()
    assert s.stroke == 0.85 and s.bore_area == pytest.approx(math.pi / 4 * 0.1**2)
    lin = linearise(s, 0.5 * s.stroke)
    assert lin.x0 == pytest.approx(-0.06, abs=0.01)
    assert 80 * BAR < lin.p1 < 95 * BAR and 120 * BAR < lin.p2 < 135 * BAR
    # scaled valve: about the elbow's no-load piston speed at full opening
    v_elbow, v_shoulder = hy.no_load_speed(P), hy.no_load_speed(s)
    assert v_shoulder == pytest.approx(v_elbow, rel=0.1)
    assert 0.4 < v_elbow < 0.9
    assert -v_elbow < hy.no_load_speed(P, -1.0) < -0.5 * v_elbow  # retracting: the bore outflow limits
    assert hy.no_load_speed(P, lin_x0 := linearise(P, 0.5 * P.stroke).x0) == pytest.approx(0.0, abs=1e-9)
    assert lin_x0 < 0


def test_a_parameter_error_carries_its_key_as_data():
    from hydrosim.core.hydraulics import ParamError

    with pytest.raises(ParamError) as err:
        ValveCylinderParams.from_mapping({"bleed": -1.0})
    assert (err.value.key, err.value.expected) == ("bleed", "expected >= 0 m^3/(s Pa), got -1.0")
    with pytest.raises(ParamError) as err:
        ValveCylinderParams.from_mapping({"spool_frequncy": 100.0})
    assert err.value.key == "spool_frequncy" and "did you mean 'spool_frequency'" in err.value.expected
