"""Fault injection (hydrosim.core.faults): each kind against an independent expectation, the loader's checks,
the shipped scenarios/faults/ files with SMCSPO and PDSMCSPO, the guarded error bounds, determinism."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from hydrosim.core import scenario as scenario_mod
from hydrosim.core import simulation
from hydrosim.errors import InputError
from hydrosim.outputs.rundir import run_metrics

ROOT = Path(__file__).resolve().parents[1]
FAULTS_DIR = ROOT / "scenarios" / "faults"
ELBOW = ROOT / "scenarios" / "elbow_hydraulic_sine.toml"
DT = 0.001


def md_doc(faults, *, controller="pid", amplitude=0.5, duration=1.0, seed=3):
    """A 1-DOF mass-damper with an ideal torque motor, tracking a sine."""
    return {"name": "faults_md", "duration": duration, "physics_dt": DT, "seed": seed,
            "plant": {"model": "mass_damper", "J": 1.0, "B": 0.5},
            "joints": {"link": {"controller": controller,
                                "reference": {"kind": "sine", "amplitude": amplitude, "omega": 3.0},
                                "faults": faults}}}


def run_md(faults, **kw):
    sc = scenario_mod.from_dict(md_doc(faults, **kw), "md.toml")
    tr = simulation.run(sc)
    assert tr.status == "complete", tr.message
    return tr


def run_elbow(faults, controller=None, duration=3.0):
    sc = scenario_mod.load(ELBOW, overrides={"joints.elbow.faults": faults, "duration": duration},
                           controllers={"elbow": controller} if controller else None)
    sim = simulation.Simulation(sc)
    tr = sim.run()
    assert tr.status == "complete", tr.message
    return sim, tr


def window(tr, start, end=math.inf):
    return (tr.t >= start - 1e-9) & (tr.t < end - 1e-9)


# -- sensor faults ------------------------------------------------------------------------------------
def test_sensor_bias_only_in_window_and_logged():
    tr = run_md([{"kind": "sensor_bias", "start": 0.3, "end": 0.6, "value": 0.01}])
    y, q = tr.col("link", "y"), tr.col("link", "q")
    w = window(tr, 0.3, 0.6)
    np.testing.assert_allclose((y - q)[w], 0.01, atol=1e-12)
    assert np.all((y - q)[~w] == 0.0)
    col = tr.col("link", "fault_0_sensor_bias")
    assert np.all(col[w] == 0.01) and np.all(col[~w] == 0.0)
    np.testing.assert_array_equal(tr.col("link", "faults_active"), w.astype(float))


def test_sensor_stuck_holds_the_value_at_start():
    tr = run_md([{"kind": "sensor_stuck", "start": 0.4, "end": 0.7}])
    y, q = tr.col("link", "y"), tr.col("link", "q")
    w = window(tr, 0.4, 0.7)
    k0 = int(np.argmax(w))
    assert np.all(y[w] == q[k0])
    assert np.all(y[~w] == q[~w])


def test_sensor_delay_n_samples():
    n = 7
    tr = run_md([{"kind": "sensor_delay", "start": 0.2, "end": 0.8, "value": n}])
    y, q = tr.col("link", "y"), tr.col("link", "q")
    idx = np.nonzero(window(tr, 0.2, 0.8))[0]
    np.testing.assert_array_equal(y[idx], q[idx - n])
    assert np.all(y[~window(tr, 0.2, 0.8)] == q[~window(tr, 0.2, 0.8)])


def test_sensor_dropout_fraction_within_binomial_bound():
    p = 0.3
    tr = run_md([{"kind": "sensor_dropout", "start": 0.5, "end": 2.5, "value": p}], duration=3.0)
    y = tr.col("link", "y")
    idx = np.nonzero(window(tr, 0.5, 2.5))[0]
    held = y[idx] == y[idx - 1]  # q moves at every sample, so an equal y is a dropped sample
    n = idx.size
    assert abs(held.mean() - p) < 4.0 * math.sqrt(p * (1 - p) / n)
    outside = np.nonzero(~window(tr, 0.5, 2.5))[0]
    outside = outside[outside > 10]  # the first samples: at rest
    assert not np.any(y[outside] == y[outside - 1])


def test_sensor_noise_sd_and_quantization():
    tr = run_md([{"kind": "sensor_noise", "start": 0.0, "value": 0.002}], duration=2.0)
    e = tr.col("link", "y") - tr.col("link", "q")
    assert abs(e.std() / 0.002 - 1.0) < 0.1 and abs(e.mean()) < 4 * 0.002 / math.sqrt(e.size)
    tr = run_md([{"kind": "sensor_quantization", "start": 0.5, "value": 0.01}])
    y = tr.col("link", "y")[window(tr, 0.5)]
    np.testing.assert_allclose(y / 0.01, np.round(y / 0.01), atol=1e-9)


# -- actuator faults ------------------------------------------------------------------------------------
def test_torque_limit_clips_the_applied_torque_in_window():
    tr = run_md([{"kind": "torque_limit", "start": 0.3, "end": 0.9, "value": 2.0}], amplitude=2.0)
    applied = tr.col("link", "applied")
    w = window(tr, 0.3, 0.9)
    assert np.all(np.abs(applied[w]) <= 2.0 + 1e-9)
    assert np.abs(applied[~w]).max() > 2.5  # the limit is what bounds it
    assert np.abs(tr.col("link", "u")[w]).max() > 2.5  # the command itself is logged unclipped


def test_supply_drop_keeps_pressures_below_the_reduced_supply():
    _, tr = run_elbow([{"kind": "supply_drop", "start": 1.0, "value": 0.8}])
    ps = 210e5 * 0.8
    w = window(tr, 1.05)  # the pressures settle from the old supply within a few ms
    for c in ("p1", "p2"):
        assert tr.col("elbow", c)[w].max() < ps


def test_valve_stick_holds_the_spool():
    _, tr = run_elbow([{"kind": "valve_stick", "start": 1.0, "end": 1.1}])
    spool = tr.col("elbow", "spool")
    w = window(tr, 1.0, 1.1)
    assert np.ptp(spool[w]) == 0.0
    assert np.ptp(spool[window(tr, 1.1, 1.2)]) > 0.0


def test_spool_saturation_caps_the_command():
    _, tr = run_elbow([{"kind": "spool_saturation", "start": 0.5, "value": 0.05}])
    assert np.abs(tr.col("elbow", "spool_cmd")[window(tr, 0.5)]).max() <= 0.05 + 1e-12


# -- plant faults ------------------------------------------------------------------------------------
def _gravity_torque(model, qpos):
    d = mujoco.MjData(model)
    d.qpos[:] = qpos
    mujoco.mj_forward(model, d)
    return d


def test_payload_adds_mass_to_link_three_and_its_gravity_torque():
    m_add = 50.0
    sim, tr = run_elbow([{"kind": "payload", "start": 1.0, "value": m_add}], duration=1.5)
    body = sim.model.body("link3").id
    assert sim.model.body_mass[body] == pytest.approx(462.0 + m_add)
    assert tr.col("elbow", "fault_0_payload")[window(tr, 1.0)].min() == m_add
    # gravity torque about the elbow: grows by axis . (r x m g), r from the joint anchor to link three's COM
    ref = simulation.build_model(sim.scenario)
    qpos = sim.data.qpos.copy()
    d0, d1 = _gravity_torque(ref, qpos), _gravity_torque(sim.model, qpos)
    dof = sim.model.jnt_dofadr[sim.model.joint("elbow").id]
    jid = sim.model.joint("elbow").id
    r = d1.xipos[body] - d1.xanchor[jid]
    expected = float(np.dot(d1.xaxis[jid], np.cross(r, m_add * ref.opt.gravity)))
    assert -(d1.qfrc_bias[dof] - d0.qfrc_bias[dof]) == pytest.approx(expected, rel=1e-6)
    assert abs(expected) > 0.1 * m_add * 9.81 * 0.7


def test_payload_reverts_between_runs():
    sc = scenario_mod.load(ELBOW, overrides={"duration": 0.5, "joints.elbow.faults": [
        {"kind": "payload", "start": 0.1, "value": 50.0}]})
    sim = simulation.Simulation(sc)
    a = sim.run()
    b = sim.run()
    np.testing.assert_array_equal(a.col("elbow", "q"), b.col("elbow", "q"))


def test_nominal_mismatch_changes_the_laws_J_at_start():
    sim, tr = run_elbow([{"kind": "nominal_mismatch", "start": 1.0, "J_factor": 1.3, "B_factor": 0.9}],
                        controller="smcspo", duration=1.5)
    params = sim.program.law_params("elbow")  # the run's law parameters at its end
    assert params["J"] == pytest.approx(303.0 * 1.3) and params["B"] == pytest.approx(15355.0 * 0.9)
    assert sim.controllers["elbow"].gains.J == 303.0  # the controller object keeps its nominal gains
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = tr.col("elbow", "D_hat") / tr.col("elbow", "psi_hat")  # D_hat = J * psi_hat
    np.testing.assert_allclose(ratio[window(tr, 0.1, 1.0)], 303.0, rtol=1e-9)
    np.testing.assert_allclose(ratio[window(tr, 1.0)], 303.0 * 1.3, rtol=1e-9)
    k0 = int(np.argmax(window(tr, 1.0)))
    dd = np.abs(np.diff(tr.col("elbow", "D_hat")))
    assert dd[k0 - 1] > 20 * np.median(dd[k0 - 200: k0 - 1])  # D_hat jumps at start


def test_friction_on_a_torque_joint_is_frictionloss():
    sc = scenario_mod.from_dict(md_doc([{"kind": "friction", "start": 0.5, "value": 0.7}]), "md.toml")
    sim = simulation.Simulation(sc)
    sim.run()
    assert sim.model.dof_frictionloss[0] == pytest.approx(0.7)


def test_faults_round_trip_the_document():
    faults = [{"kind": "sensor_bias", "start": 0.1, "end": 0.2, "value": 0.01},
              {"kind": "sensor_delay", "start": 0.3, "value": 2}]
    sc = scenario_mod.from_dict(md_doc(faults), "md.toml")
    again = scenario_mod.from_dict(sc.data(), "resolved.toml")
    assert again.joint("link").faults == sc.joint("link").faults


# -- loader checks ------------------------------------------------------------------------------------
@pytest.mark.parametrize(("faults", "key"), [
    ({"kind": "sensor_bias", "start": 1.0}, "joints.link.faults[0].value"),
    ({"kind": "sensor_biass", "value": 1.0}, "joints.link.faults[0].kind"),
    ({"kind": "sensor_bias", "value": "x"}, "joints.link.faults[0].value"),
    ({"kind": "sensor_dropout", "value": 1.5}, "joints.link.faults[0].value"),
    ({"kind": "sensor_delay", "value": 0}, "joints.link.faults[0].value"),
    ({"kind": "sensor_delay", "value": 1.5}, "joints.link.faults[0].value"),
    ({"kind": "sensor_bias", "value": 0.1, "start": 2.0, "end": 1.0}, "joints.link.faults[0].end"),
    ({"kind": "sensor_bias", "value": 0.1, "start": -1.0}, "joints.link.faults[0].start"),
    ({"kind": "sensor_stuck", "value": 0.1}, "joints.link.faults[0].value"),
    ({"kind": "supply_drop", "value": 0.8}, "joints.link.faults[0].kind"),  # torque actuator
    ({"kind": "valve_stick"}, "joints.link.faults[0].kind"),
    ({"kind": "payload", "value": 10.0}, "joints.link.faults[0].kind"),  # not the arm
    ({"kind": "nominal_mismatch", "J_factor": 1.3}, "joints.link.faults[0].kind"),  # pid has no J, B
    ({"kind": "torque_limit", "value": -1.0}, "joints.link.faults[0].value"),
])
def test_bad_fault_specs_name_the_key(faults, key):
    doc = md_doc([{"kind": "sensor_bias", "value": 0.0}, faults])
    key = key.replace("[0]", "[1]")
    with pytest.raises(InputError) as exc:
        scenario_mod.from_dict(doc, "bad.toml")
    assert exc.value.key == key, str(exc.value)
    assert "bad.toml" in str(exc.value)


def test_bad_fault_specs_on_the_elbow():
    for faults, key in [
        ([{"kind": "supply_drop", "value": 0.0}], "joints.elbow.faults[0].value"),
        ([{"kind": "supply_drop", "value": 0.01}], "joints.elbow.faults[0].value"),  # below the tank pressure
        ([{"kind": "leakage", "value": 0.5}], "joints.elbow.faults[0].value"),
        ([{"kind": "friction", "value": 0.5}], "joints.elbow.faults[0].value"),
        ([{"kind": "nominal_mismatch", "J_factor": 0.0}], "joints.elbow.faults[0].J_factor"),
        ({"kind": "payload"}, "joints.elbow.faults"),
    ]:
        with pytest.raises(InputError) as exc:
            scenario_mod.load(ELBOW, overrides={"joints.elbow.faults": faults})
        assert exc.value.key == key, str(exc.value)
    with pytest.raises(InputError) as exc:  # payload on a joint other than the elbow
        scenario_mod.load(ELBOW, overrides={"joints.shoulder.faults": [{"kind": "payload", "value": 5.0}]})
    assert exc.value.key == "joints.shoulder.faults[0].kind"


# -- the shipped scenarios ------------------------------------------------------------------------------
FILES = sorted(p.name for p in FAULTS_DIR.glob("*.toml"))


def test_the_fault_scenarios_are_shipped():
    assert {"sensor_faults.toml", "actuator_faults.toml", "plant_faults.toml", "j_mismatch_30.toml",
            "supply_drop_20.toml"} <= set(FILES)


@pytest.mark.parametrize("law", ["smcspo", "pdsmcspo"])
@pytest.mark.parametrize("name", FILES)
def test_fault_scenarios_run_with_both_laws(name, law):
    sc = scenario_mod.load(FAULTS_DIR / name, controllers={"elbow": law})
    assert sc.joint("elbow").faults
    sim = simulation.Simulation(sc)
    tr = sim.run()
    assert tr.status == "complete", tr.message
    metrics = run_metrics(sc, tr, sim.wall_time_s)
    m = metrics["joints"]["elbow"]
    assert m["controller"] == law
    assert math.isfinite(m["rms_error"]) and math.isfinite(m["max_abs_error"])
    assert tr.col("elbow", "faults_active").max() >= 1


# Guarded bounds on the elbow (0.5 rad sine at 1 rad/s, 8 s, boom moving), measured on this tree
# (both laws give the same numbers: their gains are matched):
#   no fault (elbow_hydraulic_sine):  RMS 0.00047 rad, max 0.00143 rad
#   j_mismatch_30 (J x1.3 from 0 s):  RMS 0.00038 rad, max 0.00138 rad
#   supply_drop_20 (Ps x0.8 from 2 s): RMS 0.00057 rad, max 0.00195 rad
# Asserted with a margin of about 1.5x: RMS <= 0.0008 rad and max <= 0.003 rad for both.
BOUNDS = {"j_mismatch_30.toml": (0.0008, 0.003), "supply_drop_20.toml": (0.0008, 0.003)}


@pytest.mark.parametrize("law", ["smcspo", "pdsmcspo"])
@pytest.mark.parametrize("name", sorted(BOUNDS))
def test_guarded_error_bounds(name, law):
    sc = scenario_mod.load(FAULTS_DIR / name, controllers={"elbow": law})
    tr = simulation.run(sc)
    assert tr.status == "complete", tr.message
    e = tr.col("elbow", "error")
    rms, peak = float(np.sqrt(np.mean(e ** 2))), float(np.abs(e).max())
    rms_bound, max_bound = BOUNDS[name]
    assert rms <= rms_bound, f"{name} {law}: RMS error {rms:.5f} rad > {rms_bound}"
    assert peak <= max_bound, f"{name} {law}: max error {peak:.5f} rad > {max_bound}"
    # the fault is in effect: the logged fault column is on
    assert tr.col("elbow", "faults_active")[-1] == 1.0


def test_sensor_faults_runs_are_bit_identical():
    sc = scenario_mod.load(FAULTS_DIR / "sensor_faults.toml")
    a, b = simulation.run(sc), simulation.run(sc)
    assert a.columns.keys() == b.columns.keys()
    for k in a.columns:
        np.testing.assert_array_equal(a.columns[k], b.columns[k], err_msg=k)
    seed_changed = simulation.run(sc.replace({"seed": 1}))
    assert not np.array_equal(seed_changed.col("elbow", "y"), a.col("elbow", "y"))


# -- the mechanism -----------------------------------------------------------------------------------
@pytest.mark.parametrize("jit", [False, None])
def test_valve_cylinder_set_params_matches_a_fresh_cylinder(jit):
    import dataclasses

    from hydrosim.core.hydraulics import ValveCylinder, ValveCylinderParams

    base = ValveCylinderParams.elbow()
    changed = dataclasses.replace(base, supply_pressure=0.8 * base.supply_pressure, bleed=3 * base.bleed,
                                  coulomb_friction=2 * base.coulomb_friction,
                                  breakaway_friction=2 * base.breakaway_friction)
    a = ValveCylinder(base, 0.2, jit=jit)
    for _ in range(50):
        a.step(1e-3, 0.2, 0.0, 0.3)
    a.set_params(changed)
    b = ValveCylinder(changed, 0.2, jit=jit)
    b.set_state(*a.state)
    b.counts = a.counts
    a.resync()
    for _ in range(100):
        a.step(1e-3, 0.2, 0.01, -0.2)
        b.step(1e-3, 0.2, 0.01, -0.2)
    assert a.state == b.state and a.force(0.2, 0.01) == b.force(0.2, 0.01)


def test_hydraulic_faults_switch_the_valve_params_and_revert():
    sim, tr = run_elbow([{"kind": "leakage", "start": 0.5, "value": 3.0},
                         {"kind": "friction", "start": 0.6, "end": 0.9, "value": 2.0},
                         {"kind": "supply_drop", "start": 0.7, "value": 0.5}], duration=1.0)
    base = sim.actuators["elbow"].params["hydraulics"]
    now = sim.actuators["elbow"].cylinder.params
    assert now.internal_leakage == pytest.approx(3 * base.internal_leakage) and now.bleed == pytest.approx(
        3 * base.bleed)
    assert now.supply_pressure == pytest.approx(0.5 * base.supply_pressure)
    assert now.coulomb_friction == base.coulomb_friction  # the friction window ended at 0.9 s
    np.testing.assert_array_equal(tr.col("elbow", "faults_active")[window(tr, 0.65, 0.7)], 2.0)
    np.testing.assert_array_equal(tr.col("elbow", "faults_active")[window(tr, 0.75, 0.9)], 3.0)
    np.testing.assert_array_equal(tr.col("elbow", "faults_active")[window(tr, 0.9)], 2.0)


def test_recording_blueprint_has_a_faults_view():
    import rerun.blueprint as rrb

    from hydrosim.outputs.recording import blueprint

    tr = run_md([{"kind": "sensor_bias", "start": 0.3, "value": 0.01}])

    def views(container):
        out = {}
        for item in container.contents:
            out.update({str(item.name): item} if isinstance(item, rrb.View) else views(item))
        return out

    v = views(blueprint(tr).root_container)
    assert [str(c) for c in v["faults [value while on, 0 = off]"].contents] == ["+ /run/joints/link/faults"]
    # elsewhere only the fault windows on the tracking plots (the line again, where a fault is active)
    assert all("fault" not in str(c) or str(c) == f"+ /run/joints/link/{plot}/faults" and plot in ("angle", "error")
               for name, view in v.items() if "faults" not in name for c in getattr(view, "contents", None) or []
               for plot in [str(c).split("/")[-2]])
