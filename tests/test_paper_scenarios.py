"""The paper's controllers end to end through MuJoCo, on the bundled scenarios."""

from __future__ import annotations

import json

import numpy as np
import pytest
from tests_support import ROOT

import hydrosim
from controllers.design import psi_hat_over_disturbance
from hydrosim.cli import main

SC = ROOT / "scenarios"
UNIT = {"name": "unit", "duration": 2.0, "physics_dt": 1e-4, "seed": 0,
        "plant": {"model": "mass_damper", "J": 1.0, "B": 0.0}}


def unit_scenario(controller: str, gains: dict, **joint) -> hydrosim.Scenario:
    return hydrosim.from_dict({**UNIT, "joints": {"link": {"controller": controller, "control_dt": 1e-3,
                                                           "gains": gains, **joint}}})


@pytest.mark.parametrize("controller, extra", [("smcspo", {}), ("pdsmcspo", {"kd": 0.5})])
def test_constant_disturbance_is_estimated_within_1_percent(controller, extra):
    sc = unit_scenario(controller, {"lam": 30.0, "J": 1.0, "B": 0.0, **extra},
                       disturbance={"kind": "constant", "value": 100.0},
                       reference={"kind": "sine", "amplitude": 0.5, "omega": 1.0})
    tr = hydrosim.run(sc)
    d_hat = tr.col("link", "D_hat")[tr.t > 1.0]
    assert np.max(np.abs(d_hat / 100.0 - 1.0)) < 0.01


@pytest.mark.parametrize("omega", [3.0, 10.0, 30.0])
def test_estimate_gain_matches_eq48_through_mujoco(omega):
    # psi = D/J on the unit plant with matched nominal; |psi_hat/psi| within 0.3 dB of lam^3/(p+lam)^3
    lam, a = 30.0, 20.0
    periods = 4
    t_settle = 1.0
    duration = t_settle + periods * 2 * np.pi / omega
    sc = unit_scenario("smcspo", {"lam": lam, "J": 1.0, "B": 0.0},
                       disturbance={"kind": "sine", "amplitude": a, "omega": omega})
    sc = sc.replace({"duration": float(duration)})
    tr = hydrosim.run(sc)
    m = tr.t >= duration - periods * 2 * np.pi / omega
    basis = np.column_stack([np.sin(omega * tr.t[m]), np.cos(omega * tr.t[m]), np.ones(m.sum())])
    coef, *_ = np.linalg.lstsq(basis, tr.col("link", "psi_hat")[m], rcond=None)
    measured_db = 20 * np.log10(np.hypot(coef[0], coef[1]) / a)
    theory_db = 20 * np.log10(abs((lam / (1j * omega + lam)) ** 3))
    assert abs(measured_db - theory_db) < 0.3
    # the same through the design module's transfer function
    g = sc.joint("link").gains
    tf = psi_hat_over_disturbance(1j * omega, g.k1, g.k2, g.alpha3, g.eps0, 0.0)
    assert abs(20 * np.log10(abs(tf)) - theory_db) < 1e-9


def test_sign_switching_with_zero_boundary_layer():
    sc = unit_scenario("smc", {"K": 550.0, "c": 16.0, "eps_c": 0.0, "J": 1.0, "B": 0.0},
                       reference={"kind": "step", "amplitude": 1.0})
    tr = hydrosim.run(sc)
    a_sw = tr.col("link", "a_sw")
    assert set(np.unique(np.abs(a_sw))) <= {0.0, 550.0}
    # the surface reaches its sliding band (|s| <= K*Ts, the discrete sign law's chattering band)
    s = tr.col("link", "s")
    reached = np.argmax(np.abs(s) <= 550.0 * 1e-3)
    assert 0 < tr.t[reached] < 0.2
    assert np.all(np.abs(s[reached:]) <= 2 * 550.0 * 1e-3)


@pytest.mark.parametrize("controller, rms_bound, max_bound", [("pdsmcspo", 6e-3, 0.03), ("smcspo", 6e-3, 0.03),
                                                              ("pid", 1e-2, 0.03)])
def test_elbow_tracks_its_reference_under_each_controller(controller, rms_bound, max_bound):
    # elbow_pdsmcspo.toml: a 0.3 rad sine at 1 rad/s with gravity and the boom moving.
    # Measured: SPO laws 4.5 mrad rms / 21.5 mrad max (lam = 20), PID 7.2 / 18.6 mrad.
    result = hydrosim.run_scenario(SC / "elbow_pdsmcspo.toml", controllers={"elbow": controller})
    m = result.metrics["joints"]["elbow"]
    assert result.trace.status == "complete"
    assert m["rms_error"] < rms_bound and m["max_abs_error"] < max_bound


def test_observer_watches_a_joint_run_by_another_controller():
    sc = hydrosim.from_dict({**UNIT, "duration": 3.0, "joints": {"link": {
        "controller": "pid", "control_dt": 1e-3, "gains": {"kp": 400.0, "ki": 800.0, "kd": 40.0},
        "observer": {"lam": 30.0, "J": 1.0, "B": 0.0},
        "disturbance": {"kind": "constant", "value": 50.0}}}})
    tr = hydrosim.run(sc)
    assert "link/obs_D_hat" in tr.columns and "link/obs_psi_hat" in tr.columns
    assert abs(tr.col("link", "obs_D_hat")[-1] / 50.0 - 1) < 0.01
    metrics = hydrosim.run_scenario(sc).metrics["joints"]["link"]["perturbation"]
    assert metrics["estimate"] == "obs_D_hat" and metrics["D_hat_rms_error"] < 0.2 * metrics["D_true_rms"]


def test_warnings_reach_metrics_json(tmp_path):
    out = tmp_path / "run"
    assert main(["run", str(SC / "paper_spo_step.toml"), "--out", str(out), "--no-record",
                 "--set", "duration=0.1"]) == 0
    doc = json.loads((out / "metrics.json").read_text())
    assert any("Eq. 26" in w and "8100" in w for w in doc["warnings"])


@pytest.mark.parametrize("gain, value, expected", [
    ("lam", 0.0, "lam"), ("lam", -3.0, "lam"), ("kd", 0.0, "kd"), ("eps0", -1.0, "eps0"),
    ("lam", float("nan"), "lam"),
])
def test_invalid_gains_exit_2_naming_the_gain(gain, value, expected, tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["run", str(SC / "paper_spo_step.toml"), "--out", str(out), "--controller", "link=pdsmcspo",
               "--set", f"joints.link.gains.{gain}={value}"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1
    assert f"joints.link.gains.{expected}" in err[0]
    assert not out.exists()


@pytest.mark.parametrize("controller", ["smcspo", "pdsmcspo"])
def test_hydraulic_elbow_tracks_the_sine(controller):
    # elbow_hydraulic_sine.toml: servo_valve elbow and shoulder, 0.5 rad sine at 1 rad/s, boom moving.
    # Measured (lam = 30, plant-aware observer): 0.47 mrad RMS, 1.43 mrad max for both laws (they stay
    # inside their boundary layer, where Table 4's two laws are the same). Bounds: 1 mrad RMS, 3 mrad max.
    result = hydrosim.run_scenario(SC / "elbow_hydraulic_sine.toml", controllers={"elbow": controller})
    m = result.metrics["joints"]["elbow"]
    assert result.trace.status == "complete"
    assert m["rms_error"] < 1e-3 and m["max_abs_error"] < 3e-3
    # the observer's D_hat follows what the nominal model (Table 1) does not explain: gravity, the boom,
    # the valve and the oil; its error is a small part of that perturbation
    pert = m["perturbation"]
    assert pert["D_true_rms"] > 1000.0 and pert["D_hat_rms_error"] < 0.2 * pert["D_true_rms"]
    assert m["actuator_events"] == {"spool_saturated_steps": 0, "cavitation_steps": 0, "end_stop_hits": 0}
    for signal in ("spool", "p1", "p2", "Q_A", "Q_B", "piston_pos", "piston_vel", "force", "moment_arm",
                   "torque", "g", "x0"):
        assert f"elbow/{signal}" in result.trace.columns


def test_saturation_and_end_stop_are_counted_not_raised():
    # a step beyond the elbow's stroke (the stop is at 1.146 rad) with a stiff P loop: the spool saturates
    # and the piston hits its end stop; the run completes and metrics.json counts both
    over = {"duration": 2.0, "joints.elbow.actuator": {"kind": "servo_valve"},
            "joints.elbow.gains": {"kp": 5.0e5},
            "joints.elbow.reference": {"kind": "step", "amplitude": 1.3, "time": 0.1}}
    result = hydrosim.run_scenario(SC / "elbow_step.toml", overrides=over)
    ev = result.metrics["joints"]["elbow"]["actuator_events"]
    assert result.trace.status == "complete"
    assert ev["spool_saturated_steps"] > 0 and ev["end_stop_hits"] >= 1
    q = result.trace.col("elbow", "q")
    # the stop holds the joint at the end of the stroke (1.1458 rad): measured 1.1476 rad at the end
    # (the piston 2 mm into the stop's ramp), 1.1645 rad at the impact
    assert abs(q[-1] - 1.1458) < 5e-3 and q.max() < 1.1458 + 0.03


@pytest.mark.parametrize("key, value, expected", [
    ("bulk_modulus", -1.0, "bulk_modulus"), ("supply_pressure", 1e5, "supply_pressure"),
    ("bore_area", 0.0, "bore_area"), ("spool_frequency", float("nan"), "spool_frequency"),
    ("bulk_modulu", 1e9, "did you mean 'bulk_modulus'"),
])
def test_invalid_valve_parameter_exits_2(key, value, expected, tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["run", str(SC / "elbow_hydraulic_sine.toml"), "--out", str(out),
               "--set", f"joints.elbow.actuator.{key}={value}"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "joints.elbow.actuator." in err[0] and expected in err[0], err
    assert not out.exists()
