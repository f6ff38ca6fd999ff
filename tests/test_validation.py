"""Cross-tool validation against Hopsan (docs/validation.md): the rule, the components, the cases, the command
and the committed report that the docs quote."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from hydrosim.cli import main
from hydrosim.core.hydraulics.lumped import (
    Chambers,
    EdgeValve43,
    FixedPump,
    ReliefValve,
    ros2_step,
    ros2_step_floor,
    volume_rate,
)
from hydrosim.core.hydraulics.tlm import MechPort, Port, TLMMass, TLMVolume, orifice_flow_tlm
from hydrosim.validation.cases import (
    PUMP_CASE,
    RELIEF_CASE,
    VALVE43_CASE,
    reference,
    tlm_relief_model,
    tustin_second_order,
)
from hydrosim.validation.cylinder_q import CYLINDER_Q_CASE, tlm_cylinder_q_model
from hydrosim.validation.rule import judge
from hydrosim.validation.servo import SERVO_CASE
from hydrosim.validation.servo_tlm import tlm_servo_model
from hydrosim.validation.validate import (
    CASES,
    experiments_table,
    hunting,
    parameter_table,
    relief_table,
    report_markdown,
    results_table,
    run_case,
    servo_table,
)

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "docs" / "validation" / "report.json"


# ---------------------------------------------------------------------------------------------- the rule
def test_the_rule_is_hopsans_pointwise_relative_error_with_its_exemptions():
    t = np.linspace(0.0, 1.0, 11)
    ref = np.linspace(1.0, 2.0, 11)
    assert judge(t, ref * 1.0099, t, ref).passed
    bad = ref.copy()
    bad[4] *= 1.0101  # one sample just over 1 %
    v = judge(t, bad, t, ref)
    assert not v.passed and v.failing == 1 and math.isclose(v.worst, 0.0101, rel_tol=1e-9) and v.worst_time == 0.4
    # |ref| < 1e-10 or |sim| < 1e-100 is not tested, however large the relative error
    ref0 = ref.copy()
    ref0[3] = 5e-11
    sim0 = ref.copy()
    sim0[3] = 1.0
    sim0[6] = 0.0
    v = judge(t, sim0, t, ref0)
    assert v.passed and v.exempt == 2
    # the reference is interpolated linearly at the simulation's times and held at its ends
    v = judge([-1.0, 0.5, 3.0], [1.0, 1.5, 2.0], [0.0, 1.0], [1.0, 2.0])
    assert v.passed and v.worst == 0.0
    # a NaN fails
    assert not judge(t, np.where(t > 0.5, np.nan, ref), t, ref).passed


# -------------------------------------------------------------------------------------------- components
def test_an_open_edge_follows_the_square_root_law_with_its_geometry():
    valve = EdgeValve43(c_q=0.7, rho=870.0, d=0.008, x_pa=2e-4, x_pb=2e-4, x_at=2e-4, x_bt=2e-4, x_vmax=0.005)
    x, pp, pt, pa, pb = 1.2e-3, 2.1e7, 3e5, 1.1e7, 4e6
    q_p, q_t, q_a, q_b = valve.flows(x, pp, pt, pa, pb)
    open_ = x - 2e-4
    expected_pa = 0.7 * math.pi * 0.008 * open_ * math.sqrt(2.0 * (pp - pa) / 870.0)
    expected_bt = 0.7 * math.pi * 0.008 * open_ * math.sqrt(2.0 * (pb - pt) / 870.0)
    assert math.isclose(q_a, expected_pa, rel_tol=1e-12) and math.isclose(q_p, expected_pa, rel_tol=1e-12)
    assert math.isclose(q_b, -expected_bt, rel_tol=1e-12) and math.isclose(q_t, expected_bt, rel_tol=1e-12)
    # inside the overlap every edge is shut; a command past x_vmax opens no further
    assert valve.flows(1.5e-4, pp, pt, pa, pb) == (0.0, 0.0, 0.0, 0.0)
    assert valve.flows(1.0, pp, pt, pa, pb) == valve.flows(0.005, pp, pt, pa, pb)
    # an underlap opens all four edges at x = 0
    under = EdgeValve43(x_pa=-1e-4, x_pb=-1e-4, x_at=-1e-4, x_bt=-1e-4)
    q_p, q_t, _, _ = under.flows(0.0, pp, pt, pa, pb)
    assert q_p > 0 and q_t > 0


def test_the_spool_is_the_second_order_system_it_names():
    valve = EdgeValve43(omega_h=300.0, delta_h=0.5)
    assert valve.spool_rates(0.001, 0.2, 0.004) == (0.2, 300.0 ** 2 * 0.003 - 2 * 0.5 * 300.0 * 0.2)
    assert valve.spool_rates(0.0, 0.0, 1.0)[1] == 300.0 ** 2 * valve.x_vmax  # the command is clamped


def test_pump_relief_volume_and_chambers_against_their_closed_forms():
    pump = FixedPump(displacement=5e-5, leakage=1e-12)
    assert math.isclose(pump.flow(100.0, 1e5, 1e7), 5e-5 * 100.0 / (2 * math.pi) - 1e-12 * (1e7 - 1e5))
    # a cavitating inlet gives the pump only what flows into it
    assert pump.flow_cavitating(100.0, 0.0, 1e7, feed_in=1e-4, feed_out=0.0, p_min=0.0) == 1e-4
    relief = ReliefValve(p_max=2e7, k_cs=1e-8, k_cf=1e-8, q_nom=0.01)
    p = 2.1e7
    expected = (p - 2e7) / (math.sqrt(7e6) / 1e-8 + (p - 1e5) / (1e-8 * math.sqrt(7e6)))
    assert math.isclose(relief.target(p, 1e5), expected, rel_tol=1e-12)
    assert relief.target(1.9e7, 1e5) == 0.0 and relief.target(1e12, 1e5) == relief.x_max
    assert math.isclose(relief.flow(1e-6, p, 1e5), 1e-6 * math.sqrt(p - 1e5))
    assert volume_rate(1e9, 1e-3, 2e-4, 1e6) == 2e8
    assert volume_rate(1e9, 1e-3, -2e-4, 0.0, p_min=0.0) == 0.0  # held at the floor
    cyl = Chambers(a_1=2e-3, a_2=1e-3, stroke=0.5, v_01=1e-4, v_02=2e-4, bulk=1e9, c_leak=1e-12)
    d1, d2 = cyl.rates(1e7, 2e6, 1e-4, -5e-5, 0.2, 0.01)
    leak = 1e-12 * 8e6
    assert math.isclose(d1, 1e9 / (1e-4 + 2e-3 * 0.2) * (1e-4 - 2e-3 * 0.01 - leak))
    assert math.isclose(d2, 1e9 / (2e-4 + 1e-3 * 0.3) * (-5e-5 + 1e-3 * 0.01 + leak))
    assert cyl.force(1e7, 2e6, 0.01) == 2e-3 * 1e7 - 1e-3 * 2e6


def test_ros2_is_second_order_and_lands_a_state_on_its_floor():
    def rhs(y):
        return np.array([-50.0 * y[0] + 10.0 * y[1], -y[1]])

    a = np.array([[-50.0, 10.0], [0.0, -1.0]])
    w, v = np.linalg.eig(a)
    exact = (v @ np.diag(np.exp(w * 0.5)) @ np.linalg.inv(v) @ np.array([1.0, 1.0])).real
    errors = []
    for n in (50, 100, 200):
        y = np.array([1.0, 1.0])
        for _ in range(n):
            y = ros2_step(rhs, y, 0.5 / n)
        errors.append(np.max(np.abs(y - exact)))
    assert 3.5 < errors[0] / errors[1] < 4.5 and 3.5 < errors[1] / errors[2] < 4.5
    # a volume drained at a constant rate onto its floor: the step is split where it lands, no oil is made
    drained = ros2_step_floor(lambda y: np.array([volume_rate(1.0, 1.0, -1.0, y[0], 0.0), 1.0]),
                              np.array([0.3, 0.0]), 1.0, floor=np.array([0.0, -np.inf]))
    assert drained[0] == 0.0 and math.isclose(drained[1], 1.0)


def test_the_bilinear_spool_converges_to_the_continuous_one():
    # unit step response of a critically damped 2nd-order system: 1 - (1 + w t) exp(-w t)
    w, h = 200.0, 1e-5
    t = h * np.arange(2001)
    x = tustin_second_order(np.where(t > 0, 1.0, 0.0), w, 1.0, h, 0.0)
    exact = 1.0 - (1.0 + w * t) * np.exp(-w * t)
    assert np.max(np.abs(x - exact)) < 5e-3


def test_the_slide_model_is_the_servo_load():
    from hydrosim.validation.servo import slide_model

    model = slide_model(1e-4)
    data = mujoco.MjData(model)
    assert model.body_mass[1] == 100.0 and model.jnt_stiffness[0] == 100.0 and model.opt.timestep == 1e-4
    assert list(model.jnt_range[0]) == [0.0, 1.0] and model.jnt_limited[0]
    data.qpos[0], data.qfrc_applied[0] = 0.3, 50.0
    mujoco.mj_forward(model, data)
    assert math.isclose(data.qacc[0], (50.0 - 100.0 * 0.3) / 100.0, rel_tol=1e-9)


# ------------------------------------------------------------------------------------------ TLM components
@pytest.mark.parametrize("c_1, c_2", [(2e7, 1e7), (1e6, 5e6)])
def test_the_tlm_orifice_solves_the_square_root_law_between_two_impedances(c_1, c_2):
    k, z_1, z_2 = 3e-7, 4e9, 1e9
    q = orifice_flow_tlm(k, c_1, c_2, z_1, z_2)
    p_1, p_2 = c_1 - z_1 * q, c_2 + z_2 * q  # the ports' pressures with that flow leaving 1, entering 2
    assert math.isclose(q, k * math.copysign(math.sqrt(abs(p_1 - p_2)), p_1 - p_2), rel_tol=1e-9)


@pytest.mark.parametrize("alpha", [0.0, 0.3])
def test_a_tlm_volume_integrates_its_inflow(alpha):
    # a constant inflow into one port of a 3-port volume, the others closed: p rises at beta/V q
    beta, vol, dt, q = 1e9, 1e-3, 1e-4, 1e-4
    ports = [Port(), Port(), Port()]
    volume = TLMVolume(vol, beta, dt, ports, alpha=alpha)
    n = 2000
    for _ in range(n):
        volume.step()
        ports[0].q = q  # the Q side: a flow source at port 0, closed ports 1 and 2
        for pt in ports:
            pt.p = pt.c + pt.zc * pt.q
    rise = beta / vol * q * n * dt
    assert abs(ports[2].p - 1e5 - rise) < 0.01 * rise


def test_a_tlm_mass_under_a_constant_force_follows_the_parabola():
    end_1, end_2 = MechPort(c=0.0), MechPort(c=-50.0)  # c_1 - c_2 = 50 N pushes port 2 outwards
    mass = TLMMass(10.0, 1e-3, end_1, end_2)
    for _ in range(1000):
        mass.step()
    # the bilinear transform (trapezoidal) sees the force, 0 before t = 0, start halfway through the first step
    # (the position then lags the parabola by that half step, to O(dt^2))
    t = 1.0 - 0.5e-3
    assert math.isclose(end_2.x, 50.0 / 10.0 / 2.0 * t ** 2, rel_tol=1e-6)
    assert math.isclose(end_2.v, 50.0 / 10.0 * t, rel_tol=1e-9) and end_1.x == -end_2.x


def test_the_tlm_servo_rebuild_reproduces_hopsans_trace_and_its_hunting():
    run = run_case(SERVO_CASE, 1e-4, tlm_servo_model)
    for name in ("Position_Sensor#out#Value", "Step#out#Value", "Pressure_Relief_Valve#xv#Value"):
        assert run["verdicts"][name].passed, (name, run["verdicts"][name])
    spool = run["verdicts"]["4_3_Servo_Valve#xv#Value"]
    assert spool.median < 1e-3  # fails only at a few zero crossings (docs/validation.md)
    pos, stp = "Position_Sensor#out#Value", "Step#out#Value"
    for w in ((0.3, 0.99), (1.5, 3.0)):
        a = hunting(run["time"], run["reference"][pos], run["signals"][stp], w)
        b = hunting(run["time"], run["signals"][pos], run["signals"][stp], w)
        assert math.isclose(a["rms_error"], b["rms_error"], rel_tol=1e-4)
        assert a["crossings_per_s"] == b["crossings_per_s"]


@pytest.mark.slow  # the Position Servo through MuJoCo twice
def test_chambers_that_keep_their_vapour_hunt_as_hopsan_does():
    ref = reference("position_servo")
    w = (0.3, 0.99)
    t_ref = np.asarray(ref["time"])
    hopsan = hunting(t_ref, ref["columns"]["Position_Sensor#out#Value"], ref["columns"]["Step#out#Value"], w)
    t, held = SERVO_CASE.model(1e-4, duration=1.0)
    t, void = SERVO_CASE.model(1e-4, duration=1.0, chamber_void=True)
    rms = {k: hunting(t, v["position"], v["step"], w)["rms_error"] for k, v in (("held", held), ("void", void))}
    assert abs(rms["void"] / hopsan["rms_error"] - 1) < 0.05 < 0.25 < abs(rms["held"] / hopsan["rms_error"] - 1)


def test_the_tlm_relief_rebuild_follows_hopsans_trace_one_step_behind_at_the_start():
    name = "Turbulent_Orifice#P2#Pressure"
    as_is = run_case(RELIEF_CASE, 1e-3, tlm_relief_model)["verdicts"][name]
    earlier = run_case(RELIEF_CASE, 1e-3, tlm_relief_model, advance=1)["verdicts"][name]
    assert as_is.median < 1e-5 and not as_is.passed and as_is.worst_time < 0.1
    assert earlier.passed and earlier.median < 1e-5


def test_the_tlm_cylinder_q_rebuild_passes_hopsans_rule():
    run = run_case(CYLINDER_Q_CASE, 1e-3, tlm_cylinder_q_model)
    for name, v in run["verdicts"].items():
        assert v.passed and v.worst < 1e-4, (name, v)


def test_the_lumped_cylinder_q_and_the_fine_tlm_rebuild_agree():
    # two independent implementations of the same equations: hydrosim's (ROS2 at 1e-4) and TLM at 1e-5
    t_a, a = CYLINDER_Q_CASE.model(1e-4, duration=0.2)
    t_b, b = tlm_cylinder_q_model(1e-5, duration=0.2)
    ts = np.linspace(0.01, 0.19, 37)  # the first stroke, before the end stop at about 0.21 s
    for key in ("position", "velocity"):
        x_a, x_b = np.interp(ts, t_a, a[key]), np.interp(ts, t_b, b[key])
        assert np.max(np.abs(x_a - x_b)) < 0.01 * np.max(np.abs(x_b)), key


# ------------------------------------------------------------------------------------------------ cases
@pytest.fixture(scope="module")
def pump_run():
    return run_case(PUMP_CASE)


@pytest.mark.slow  # seconds of a real process or many runs: make test, not make check
def test_the_pump_case_conserves_oil_and_meets_the_quasi_static_balance(pump_run):
    run = pump_run
    t = run["time"]
    p_in, p_out = run["signals"]["Pressure_Transducer_2#out#Value"], run["signals"]["Pressure_Transducer_3#out#Value"]
    # two equal volumes with one bulk modulus: the sum of their pressures is the oil, started at 2 x 1e5 Pa
    assert np.max(np.abs(p_in + p_out - 2e5)) < 1e-6 * 2e5
    # between the cavitating ends the speed ramps slowly: the orifice carries the pump's flow
    mid = (t > 3.0) & (t < 7.0)
    speed = -10.0 + 2.0 * t[mid]
    dp = (5e-5 * speed / (2 * np.pi)) / (3e-10 + 1e-12)
    assert np.max(np.abs((p_out - p_in)[mid] - dp)) < 0.01 * 2e5


def test_the_valve_case_with_hopsans_discretisation_reproduces_hopsan():
    run = run_case(VALVE43_CASE, 1e-3, spool="tustin", command_delay=1e-3)
    for name, v in run["verdicts"].items():
        assert v.passed, (name, v)
    # and hydrosim's own (continuous) spool fails where the underlapped edges carry almost no flow
    own = run_case(VALVE43_CASE)
    assert not own["verdicts"]["Hydraulic43ValveTest$Flow_Sensor#out#Value"].passed


def test_every_case_maps_every_reference_variable_and_lists_its_parameters():
    for key, case in CASES.items():
        ref = reference(key)
        assert {v["name"] for v in ref["variables"]} == set(case.signals)
        assert ref["source"]["repository"] == "Hopsan/hopsan" and len(ref["source"]["commit"]) == 40
        assert len(ref["time"]) == ref["source"]["rows_in_reference"]
        assert case.parameters


# --------------------------------------------------------------------------------------------- command
@pytest.mark.slow  # seconds of a real process or many runs: make test, not make check
def test_validate_writes_its_report_and_exits_1_when_a_case_fails(tmp_path, capsys):
    out = tmp_path / "val"
    rc = main(["validate", "--case", "valve43", "--case", "fixed_pump", "--out", str(out)])
    printed = capsys.readouterr().out
    report = json.loads((out / "report.json").read_text())
    verdicts = {key: all(v["passed"] for v in c["variables"].values()) for key, c in report["cases"].items()}
    assert {key: c["passed"] for key, c in report["cases"].items()} == verdicts
    assert not verdicts["valve43"]  # hydrosim's continuous spool fails Hopsan's rule (docs/validation.md)
    assert rc == (0 if all(verdicts.values()) else 1) == 1 and report["passed"] is False
    assert (out / "figures" / "valve43.png").stat().st_size > 10_000 and (out / "report.md").is_file()
    # the numbers written are the rule applied to the case run independently here
    again = run_case(VALVE43_CASE)
    for name, v in again["verdicts"].items():
        written = report["cases"]["valve43"]["variables"][name]
        assert written["failing"] == v.failing and math.isclose(written["worst"], v.worst, rel_tol=1e-12)
        assert f"{name}: worst" in printed
    # an existing output is refused without --force (exit 2, one line), kept as it was
    assert main(["validate", "--case", "valve43", "--out", str(out)]) == 2
    assert json.loads((out / "report.json").read_text()) == report


def test_validate_rejects_an_unknown_case_in_one_line(tmp_path, capsys):
    assert main(["validate", "--case", "nope", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "nope" in err and not (tmp_path / "x").exists()


@pytest.mark.slow
def test_the_whole_command_reproduces_the_committed_report(tmp_path):
    out = tmp_path / "val"
    assert main(["validate", "--out", str(out), "--experiments"]) == 1
    fresh, committed = json.loads((out / "report.json").read_text()), json.loads(COMMITTED.read_text())
    assert results_table(fresh) == results_table(committed)
    assert experiments_table(fresh) == experiments_table(committed)
    assert servo_table(fresh) == servo_table(committed)
    assert relief_table(fresh) == relief_table(committed)


# ------------------------------------------------------------------------------------------------- docs
def test_the_docs_page_is_generated_from_the_committed_report(pump_run):
    sys.path.insert(0, str(ROOT / "docs" / "tools"))
    import write_validation

    assert (ROOT / "docs" / "validation.md").read_text() == write_validation.render()
    report = json.loads(COMMITTED.read_text())
    doc = (ROOT / "docs" / "validation.md").read_text()
    for table in (results_table(report), servo_table(report), experiments_table(report), relief_table(report),
                  *(parameter_table(c) for c in CASES.values())):
        assert table in doc
    assert (ROOT / "docs" / "validation" / "report.md").read_text() == report_markdown(report)
    for key in report["cases"]:
        assert f"validation/figures/{key}.png" in doc
        assert (ROOT / "docs" / "validation" / "figures" / f"{key}.png").is_file()
    # the quick cases in the committed report are what the code gives now
    for run, case in ((run_case(VALVE43_CASE), VALVE43_CASE), (pump_run, PUMP_CASE)):
        for name, v in run["verdicts"].items():
            written = report["cases"][case.key]["variables"][name]
            assert written["failing"] == v.failing and math.isclose(written["worst"], v.worst, rel_tol=1e-9)
