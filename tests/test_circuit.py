"""The hydraulic circuit (issue 14): a power unit and lines shared by the valve-driven joints.

Analytic cases on the circuit's own step (the relief valve, the compensated pump, the accumulator's gas law),
conservation of the oil over a run of the arm with both cylinders moving, the elbow alone on the power unit
against a scipy Radau reference of the continuous equations (valve, chambers, nodes, line, accumulator,
relief, mechanics), the valve's imperfections, the oil temperature, validation, and the figures the docs
quote (docs/circuit_figures.json, written by docs/tools/write_circuit_figures.py; each test checks its own).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import hydrosim
from hydrosim.core.hydraulics import ValveCylinder, ValveCylinderParams, hydraulic_rhs
from hydrosim.core.hydraulics import circuit as hc
from hydrosim.core.hydraulics import kernel as hk
from hydrosim.core.hydraulics.physics import cylinder_force, edge_openings, orifice_flow, valve_consts
from hydrosim.core.simulation import Simulation
from hydrosim.errors import InputError

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ROOT / "docs" / "circuit_figures.json"
BAR = 1e5


def _figures(update: dict) -> None:
    """Check ``update`` against docs/circuit_figures.json (the numbers docs/hydraulics.md quotes), or write it there
    when ``HYDROSIM_WRITE_FIGURES`` is set (``python docs/tools/write_circuit_figures.py`` does that).

    A figure is fresh when it agrees to 1e-4 relative (1e-9 absolute for round-off-level errors): its digits
    beyond that move with scipy's Radau and the platform's libm, never with what the figure says.
    """
    doc = json.loads(FIGURES.read_text()) if FIGURES.exists() else {}
    if os.environ.get("HYDROSIM_WRITE_FIGURES"):
        doc.update(update)
        FIGURES.write_text(json.dumps(doc, indent=2, sort_keys=True) + "\n")
        return
    for key, value in update.items():
        assert key in doc, f"{key} is not in {FIGURES.name}: python docs/tools/write_circuit_figures.py"
        assert value == pytest.approx(doc[key], rel=1e-4, abs=1e-9), (
            f"{FIGURES.name}: {key} is {doc[key]!r}, the code gives {value!r}: "
            "python docs/tools/write_circuit_figures.py")


def _run_circuit(params: hc.CircuitParams, t_end: float, load, p0: float, h: float = 1e-3 / 3):
    """The circuit alone, stepped as the pipeline steps it; ``load(z) -> (qp, gp, qt, gt)`` stands for the
    valves. Returns the times and the states (rows: t, z, Q_pump, Q_relief, Q_acc)."""
    k = params.constants(3)
    z = hc.initial_state(params, p0, params.tank_pressure, 0.0)
    w = np.zeros((hc.WORK_ROWS, hc.NZ))
    n = int(round(t_end / h))
    out = np.zeros((n + 1, hc.NZ + 3))

    def row(i):
        out[i, : hc.NZ] = z[: hc.NZ]
        out[i, hc.NZ: hc.NZ + 3] = hc.element_flows(z, k)[:3]

    row(0)
    for i in range(n):
        hc.circuit_substep(z, k, h, *load(z), w, i % 3 == 0)
        row(i + 1)
    return np.arange(n + 1) * h, out


EXTRA: dict = {}  # extra [hydraulics] keys of the Radau case (a scheme option under study)
def NO_LOAD(z):
    return 0.0, 0.0, 0.0, 0.0


# -- analytic cases -------------------------------------------------------------------------------------
def test_walther_fit_passes_its_two_points_and_thins_with_temperature():
    for t, nu in hc.VG46:
        assert hc.walther_viscosity(t) * 1e6 == pytest.approx(nu, rel=1e-12)
    temps = np.linspace(273.15, 393.15, 13)
    nus = [hc.walther_viscosity(t) for t in temps]
    assert all(a > b for a, b in zip(nus, nus[1:], strict=False))
    assert hc.CircuitParams().viscosity_ratio == 1.0


@pytest.mark.parametrize("poppet", [0.0, 0.005])
def test_relief_settles_at_cracking_pressure_plus_flow_over_its_gradient(poppet):
    p = hc.CircuitParams(supply="power_unit", pump="fixed", accumulator_volume=0.0, relief_time_constant=poppet)
    t, z = _run_circuit(p, 1.0, NO_LOAD, p0=200e5)
    q = p.fixed_flow
    # steady: D n eta - C_pump p = K_rv (p - p_crack), solved for p (the case drain is part of the pump)
    expect = (q + p.relief_gradient * p.relief_cracking_pressure) / (p.relief_gradient + p.pump_leakage)
    got = z[-1, hc.Z_PU]
    print(f"relief (tau {poppet}): {got / BAR:.4f} bar, expected {expect / BAR:.4f} bar")
    assert got == pytest.approx(expect, rel=1e-6)
    assert z[-1, hc.NZ + 1] == pytest.approx(q - p.pump_leakage * expect, rel=1e-6)
    _figures({f"relief_steady_rel_error_tau{poppet:g}": abs(got - expect) / expect})


@pytest.mark.slow  # seconds of a real process or many runs: make test, not make check
def test_compensated_pump_holds_its_setting_until_its_flow_limit():
    p = hc.CircuitParams(supply="power_unit", pump="compensated", accumulator_volume=0.0)
    qmax, pc, dpc, c = p.pump_max_flow, p.compensator_pressure, p.compensator_band, p.pump_leakage
    rl = p.line_resistance
    errors = []
    for frac in (0.2, 0.5, 0.9, 1.3):
        g = frac * qmax / pc  # a laminar load that takes frac * Q_max at p_c
        t, z = _run_circuit(p, 1.5, lambda z, g=g: (g * z[hc.Z_PS], g, 0.0, 0.0), p0=pc)
        pu, ps = z[-1, hc.Z_PU], z[-1, hc.Z_PS]
        # independent steady state: a Q_max - C p_U = g p_S, p_S = p_U - R_L g p_S, a = clamp((pc + dpc - p_U)/dpc)
        ratio = 1.0 / (1.0 + rl * g)  # p_S / p_U
        pu_band = (qmax * (pc + dpc) / dpc) / (qmax / dpc + c + g * ratio)
        if pu_band <= pc:  # a = 1: at the flow limit
            expect = qmax / (c + g * ratio)
            assert expect < pc
        else:
            expect = pu_band
            assert pc < expect < pc + dpc
        errors.append(abs(pu - expect) / expect)
        print(f"demand {frac:.1f} Q_max: p_U {pu / BAR:.3f} bar, expected {expect / BAR:.3f}, p_S {ps / BAR:.3f}")
        assert pu == pytest.approx(expect, rel=1e-5)
    _figures({"compensator_steady_max_rel_error": max(errors)})


def test_accumulator_charged_at_constant_flow_follows_the_gas_law():
    # a fixed pump into the accumulator alone (no case drain, relief out of the way), from the precharge
    n_poly = 1.4
    p = hc.CircuitParams(supply="power_unit", pump="fixed", pump_leakage=0.0, relief_cracking_pressure=400e5,
                         relief_full_pressure=420e5, accumulator_precharge=100e5, polytropic_index=n_poly,
                         accumulator_volume=4e-3)
    t, z = _run_circuit(p, 1.5, NO_LOAD, p0=p.accumulator_precharge)
    q_acc = z[:, hc.NZ + 2]
    # the oil stored: the trapezoid integral of the logged accumulator flow (not the model's gas volume)
    stored = np.concatenate([[0.0], np.cumsum(0.5 * (q_acc[1:] + q_acc[:-1]) * np.diff(t))])
    assert stored[-1] > 0.5 * p.fixed_flow * t[-1]
    vg = p.accumulator_volume - stored
    # the gas pressure seen from the port: node pressure less the orifice's drop
    pg_abs = z[:, hc.Z_PU] - q_acc / p.accumulator_conductance + p.atmospheric_pressure
    invariant = pg_abs * vg ** n_poly
    ref = (p.accumulator_precharge + p.atmospheric_pressure) * p.accumulator_volume ** n_poly
    err = np.max(np.abs(invariant[10:] / ref - 1.0))
    print(f"p V^n: max relative deviation {err:.2e} (gas pressure up to {pg_abs.max() / BAR:.1f} bar abs)")
    assert err < 5e-3
    _figures({"accumulator_gas_law_max_rel_error": float(err)})


# -- the arm on the power unit ---------------------------------------------------------------------------
def _stored(p: hc.CircuitParams, pressures: np.ndarray, volume: float) -> float:
    """Oil stored by compressibility in a node of ``volume`` between its first and last pressure:
    int V/beta_e(p) dp by the trapezoid rule on a fine grid."""
    k = p.constants(1)
    grid = np.linspace(pressures[0], pressures[-1], 401)
    inv = [1.0 / hc.effective_bulk_modulus(v, k[hc.K_E], k[hc.K_C1], k[hc.K_C2], k[hc.K_PA], k[hc.K_INVKH])
           for v in grid]
    return volume * float(np.trapezoid(inv, grid))


def test_conservation_over_a_run_with_both_cylinders_moving():
    sc = hydrosim.load(ROOT / "scenarios" / "circuit" / "boom_elbow_fast.toml", {"duration": 3.0})
    p = sc.hydraulics
    tr = Simulation(sc).run()
    assert tr.status == "complete"
    for j in ("shoulder", "elbow"):
        assert np.ptp(tr.col(j, "piston_pos")) > 0.02  # both cylinders move
    c = {n: tr.columns[f"circuit/{n}"] for n in hc.SIGNALS}
    t = tr.t

    def integral(x):
        return float(np.trapezoid(x, t))

    pumped = integral(c["Q_pump"])
    relief, valves, acc = integral(c["Q_relief"]), integral(c["Q_valves_P"]), integral(c["Q_acc"])
    gas = c["V_gas"][0] - c["V_gas"][-1]
    stored = _stored(p, c["p_pump"], p.pump_volume) + _stored(p, c["p_supply"], p.supply_volume)
    # the line's momentum holds no oil; the pump's case drain is already outside Q_pump
    residual = pumped - relief - valves - acc - stored
    rel = abs(residual) / pumped
    print(f"pumped {pumped * 1e3:.4f} L: relief {relief * 1e3:.4f}, valves {valves * 1e3:.4f}, accumulator "
          f"{acc * 1e3:.4f} (gas volume change {gas * 1e3:.4f}), stored {stored * 1e3:.5f} L; residual {rel:.2e}")
    assert rel < 5e-3
    assert abs(acc - gas) < 5e-3 * pumped  # the accumulator's flow is its gas volume change
    # the return node: what the valves and the relief return goes to the tank, less what its volume stores
    back = integral(c["Q_valves_T"]) + relief - integral(c["Q_tank"]) - _stored(p, c["p_return"], p.return_volume)
    assert abs(back) < 5e-3 * pumped
    _figures({"conservation_rel_error": rel, "conservation_pumped_L": pumped * 1e3})


def _radau_scenario():
    return hydrosim.from_dict({
        "name": "circuit_radau", "duration": 2.5 + 1e-3, "physics_dt": 1e-3, "seed": 0,
        "plant": {"model": "arm", "lock": ["base", "shoulder"]},
        "hydraulics": {"supply": "power_unit", "pump": "fixed", "relief_rated_flow": 1e-3, **EXTRA},
        "joints": {"elbow": {"controller": "hold", "initial": {"q": 0.0}, "actuator": {"kind": "servo_valve"}}}})


@pytest.mark.slow  # a scipy Radau reference: seconds of CPU each (make test runs it, make check does not)
@pytest.mark.parametrize("gamma", [0.5, 1.0])
def test_elbow_on_the_power_unit_matches_a_radau_reference(gamma, monkeypatch):
    # the elbow alone, open loop: hold, full opening out into the extended end stop and a stall there with the
    # pump's surplus over the relief, full reversal, hold. The testbed (MuJoCo at 1 ms, valves and circuit
    # coupled at every sub-step) against Radau on the continuous equations of valve, chambers, nodes, line,
    # accumulator, relief and the 1-DOF link (tests/test_hydraulics.py's geometry).
    from hydraulics_support import MGL, J, geometry
    from test_actuators import SpoolProfile

    monkeypatch.setitem(EXTRA, "implicitness", gamma)
    sc = _radau_scenario()
    sim = Simulation(sc)
    valve = sim.actuators["elbow"]
    spec = [(0.1, None), (1.5, 1.0), (1.8, -1.0), (2.5, None)]

    def cmd(t):
        for t1, u in spec:
            if t < t1:
                return valve.x0 if u is None else u
        return valve.x0

    sim.controllers["elbow"] = SpoolProfile(valve, cmd)
    tr = sim.run()
    assert tr.status == "complete"
    assert tr.events["circuit"]["relief_open_s"] > 0.2 and tr.events["elbow"]["end_stop_hits"] >= 1
    cp = sc.hydraulics
    kc = cp.constants(1)
    cyl = valve.cylinder
    P = cyl.params
    k0 = valve_consts(P)
    s_v, c_v = cyl.storage
    ct = c_v[hk.N_CONSTS:]
    rates = np.zeros(hc.NZ)
    zc = np.zeros(hc.NZ)

    def rhs(t, z, u):
        th, om, x, w, p1, p2 = z[:6]
        zc[:] = z[6:]
        ps, pr = zc[hc.Z_PS], zc[hc.Z_PR]
        k = k0._replace(ps=ps, pt=pr)
        y, r = geometry(th)
        v = r * om
        dx, dw, dp1, dp2 = hydraulic_rhs(P, (x, w, p1, p2), y, v, u, k)
        qp, qt, *_slopes = hk.port_slopes(k, ct, x, p1, p2)  # no dead band, no hysteresis here
        hc.circuit_rates(zc, kc, qp, 0.0, ps, qt, 0.0, pr, rates)
        f = cylinder_force(P, p1, p2, y, v)
        return [om, (r * f - MGL * math.sin(th)) / J, dx, dw, dp1, dp2, *rates]

    c = {n: tr.columns[f"circuit/{n}"] for n in hc.SIGNALS}
    z = np.array([0.0, 0.0, tr.col("elbow", "spool")[0], 0.0, tr.col("elbow", "p1")[0], tr.col("elbow", "p2")[0],
                  c["p_pump"][0], c["Q_line"][0], c["p_supply"][0], c["p_return"][0], c["V_gas"][0],
                  c["swash"][0], 0.0])
    ts = tr.t
    ref = np.empty((len(ts), len(z)))
    ref[0] = z
    t0 = 0.0
    atol = [1e-9, 1e-8, 1e-9, 1e-6, 1e-1, 1e-1, 1e-1, 1e-10, 1e-1, 1e-1, 1e-12, 1e-9, 1e-10]
    for t1, u in spec:
        u = valve.x0 if u is None else u
        idx = np.nonzero((ts > t0 + 1e-12) & (ts <= t1 + 1e-12))[0]
        sol = solve_ivp(rhs, (t0, t1), z, method="Radau", rtol=1e-8, atol=atol, t_eval=ts[idx], args=(u,))
        assert sol.success, sol.message
        ref[idx] = sol.y.T
        z, t0 = sol.y[:, -1], t1
    angle = np.max(np.abs(tr.col("elbow", "q") - ref[:, 0]))
    chambers = max(np.max(np.abs(tr.col("elbow", "p1") - ref[:, 4])), np.max(np.abs(tr.col("elbow", "p2") - ref[:, 5])))
    supply = np.max(np.abs(c["p_supply"] - ref[:, 6 + hc.Z_PS]))
    pump = np.max(np.abs(c["p_pump"] - ref[:, 6 + hc.Z_PU]))
    print(f"angle {angle * 1e3:.3f} mrad, chambers {chambers / BAR:.3f} bar, supply {supply / BAR:.3f} bar, "
          f"pump node {pump / BAR:.3f} bar; supply peak {c['p_supply'].max() / BAR:.1f} bar")
    for name, a, b in (("q", tr.col("elbow", "q"), ref[:, 0]), ("p1", tr.col("elbow", "p1"), ref[:, 4]),
                       ("p2", tr.col("elbow", "p2"), ref[:, 5]), ("ps", c["p_supply"], ref[:, 6 + hc.Z_PS]),
                       ("pu", c["p_pump"], ref[:, 6 + hc.Z_PU]), ("pr", c["p_return"], ref[:, 6 + hc.Z_PR])):
        i = int(np.argmax(np.abs(a - b)))
        print(f"  {name}: worst at t = {ts[i]:.3f} s: {a[i]:.6g} vs {b[i]:.6g}")
    tag = "" if gamma == 0.5 else f"_gamma{gamma:g}"
    _figures({f"radau{tag}_angle_mrad": angle * 1e3, f"radau{tag}_chamber_bar": chambers / BAR,
              f"radau{tag}_supply_bar": supply / BAR, f"radau{tag}_pump_node_bar": pump / BAR})
    if gamma != 0.5:  # the L-stable first-order alternative, measured for the docs' comparison
        assert angle <= 2e-3
        return
    assert angle <= 2e-3
    assert chambers <= 5 * BAR
    assert supply <= 5 * BAR and pump <= 5 * BAR


def test_sag_and_tracking_on_the_shared_supply():
    """The supply's sag with the boom and the elbow moving fast together, and what it does to SMCSPO and
    PDSMCSPO (elbow RMS error on the power unit and on the ideal supply); the figures go to the docs."""
    base = hydrosim.load(ROOT / "scenarios" / "circuit" / "boom_elbow_fast.toml")
    out = {}
    for law in ("pdsmcspo", "smcspo"):
        for supply in ("power_unit", "ideal"):
            sc = base.replace({"hydraulics.supply": supply}, controllers={"elbow": law})
            tr = Simulation(sc).run()
            assert tr.status == "complete"
            e = tr.col("elbow", "q") - tr.col("elbow", "ref")
            out[f"sag_{law}_{supply}_elbow_rms_mrad"] = float(np.sqrt(np.mean(e * e)) * 1e3)
            out[f"sag_{law}_{supply}_elbow_max_mrad"] = float(np.max(np.abs(e)) * 1e3)
            if supply == "power_unit":
                ps = tr.columns["circuit/p_supply"]
                out[f"sag_{law}_supply_min_bar"] = float(ps.min() / BAR)
                out[f"sag_{law}_supply_max_bar"] = float(ps.max() / BAR)
                out[f"sag_{law}_pump_at_limit_s"] = tr.events["circuit"]["pump_at_flow_limit_s"]
                assert ps.min() < base.hydraulics.compensator_pressure - 10 * BAR  # it does sag
    rest = Simulation(hydrosim.load(ROOT / "scenarios" / "circuit" / "elbow_hydraulic_sine_power_unit.toml",
                                    {"duration": 0.01})).run()
    out["rest_valve_flow_L_per_s"] = float(rest.columns["circuit/Q_valves_P"][0] * 1e3)
    assert out["rest_valve_flow_L_per_s"] > 2.0  # the underlapped valves' null flow
    print(json.dumps(out, indent=1))
    _figures(out)


# -- valve imperfections, temperature, validation ---------------------------------------------------------
def test_dead_band_shifts_the_openings_and_hysteresis_is_a_play():
    db = 0.05
    p0 = ValveCylinderParams.elbow(underlap=0.0)
    p = ValveCylinderParams.elbow(underlap=0.0, dead_band=db)
    cyl = ValveCylinder(p, jit=False)
    s, c = cyl.storage
    ct = c[hk.N_CONSTS:]
    for x in (-0.5, -0.06, -0.03, 0.0, 0.02, 0.049, 0.07, 0.8):
        xo = hk.open_position(s, ct, x)
        assert xo == pytest.approx(0.0 if abs(x) <= db else x - math.copysign(db, x), abs=1e-15)
        # inside the band every metering edge is at its leakage opening
        o = edge_openings(xo, p.underlap, p.leakage_opening)
        if abs(x) <= db:
            assert o == pytest.approx((p.leakage_opening,) * 4)
        # the flows are the dead-band-free valve's at the shifted position
        q = orifice_flow(p.valve_coefficient, o[0], 100e5, p.transition_pressure)
        q0 = orifice_flow(p0.valve_coefficient, edge_openings(xo, 0.0, p0.leakage_opening)[0], 100e5,
                          p0.transition_pressure)
        assert q == q0
    hyst = 0.02
    cyl = ValveCylinder(ValveCylinderParams.elbow(hysteresis=hyst), jit=False)
    s, c = cyl.storage
    ct = c[hk.N_CONSTS:]
    s[hk.VS_XP] = 0.0
    path = np.concatenate([np.linspace(0, 0.1, 11), np.linspace(0.1, -0.1, 21), np.linspace(-0.1, 0.05, 16)])
    follow = [hk.open_position(s, ct, x) for x in path]
    # the play: the output lags the input by half the width while it moves, and holds when it turns back
    np.testing.assert_allclose(follow[1:11], path[1:11] - hyst / 2, atol=1e-15)
    assert follow[11] == follow[10]  # turned back by 0.01 < the width: holds
    np.testing.assert_allclose(follow[14:31], path[14:31] + hyst / 2, atol=1e-15)
    assert max(abs(a - b) for a, b in zip(follow, path, strict=True)) <= hyst / 2 + 1e-15


def test_imperfections_off_keep_the_valve_bit_identical_and_on_change_the_run():
    path = ROOT / "scenarios" / "elbow_hydraulic_sine.toml"
    base = Simulation(hydrosim.load(path, {"duration": 0.5})).run()
    off = Simulation(hydrosim.load(path, {"duration": 0.5, "joints.elbow.actuator.dead_band": 0.0,
                                          "joints.elbow.actuator.hysteresis": 0.0,
                                          "hydraulics.supply": "ideal"})).run()
    for name, col in base.columns.items():
        np.testing.assert_array_equal(col, off.columns[name], err_msg=name)
    on = Simulation(hydrosim.load(path, {"duration": 0.5, "joints.elbow.actuator.dead_band": 0.02,
                                         "joints.elbow.actuator.hysteresis": 0.01})).run()
    assert on.status == "complete"
    assert not np.array_equal(on.col("elbow", "q"), base.col("elbow", "q"))


def test_oil_temperature_scales_the_laminar_paths():
    path = ROOT / "scenarios" / "elbow_hydraulic_sine.toml"
    cold = hydrosim.load(path, {"hydraulics.oil_temperature": 293.15})
    ref = hydrosim.load(path)
    pc, pr = cold.joint("elbow").actuator.params["hydraulics"], ref.joint("elbow").actuator.params["hydraulics"]
    ratio = hc.walther_viscosity(293.15) / hc.walther_viscosity(313.15)
    assert ratio > 2.0  # VG 46 is about 2.5 times thicker at 20 degC than at 40 degC
    assert pc.bleed == pytest.approx(pr.bleed / ratio, rel=1e-12)
    assert pc.internal_leakage == pytest.approx(pr.internal_leakage / ratio, rel=1e-12)
    assert pc.transition_pressure == pytest.approx(pr.transition_pressure * ratio ** 2, rel=1e-12)
    hot = hc.CircuitParams(oil_temperature=353.15)
    assert hot.line_resistance < hc.CircuitParams().line_resistance


@pytest.mark.parametrize("key,value,expect", [
    ("relief_full_pressure", 200e5, "relief_cracking_pressure"),
    ("supply", "pumped", "ideal"),
    ("accumulator_volume", -1.0, "m^3"),
    ("pump_max_flw", 1.0, "pump_max_flow"),
    ("oil_temperature", 40.0, "K"),
])
def test_a_bad_hydraulics_key_is_an_input_error_naming_it(key, value, expect):
    with pytest.raises(InputError) as info:
        hydrosim.load(ROOT / "scenarios" / "circuit" / "boom_elbow_fast.toml", {f"hydraulics.{key}": value})
    assert f"hydraulics.{key}" in str(info.value) and expect in str(info.value)


def test_a_bad_dead_band_names_its_key():
    with pytest.raises(InputError) as info:
        hydrosim.load(ROOT / "scenarios" / "elbow_hydraulic_sine.toml", {"joints.elbow.actuator.dead_band": -0.1})
    assert "joints.elbow.actuator.dead_band" in str(info.value)


def test_a_power_unit_too_small_for_the_valves_at_rest_is_an_input_error():
    sc = hydrosim.load(ROOT / "scenarios" / "circuit" / "boom_elbow_fast.toml", {"hydraulics.pump_max_flow": 1e-4})
    with pytest.raises(InputError) as info:
        Simulation(sc).run()
    assert "hydraulics.supply" in str(info.value)


def test_the_stall_scenario_relieves_and_metrics_json_counts_it(tmp_path, capsys):
    from hydrosim.cli import main
    from hydrosim.outputs.rundir import run_metrics

    path = ROOT / "scenarios" / "circuit" / "elbow_relief_stall.toml"
    sc = hydrosim.load(path)
    tr = Simulation(sc).run()
    doc = run_metrics(sc, tr, 0.0)["circuit"]
    assert doc["relief_open_s"] > 1.0 and doc["relief_volume"] > 0.0
    # on the stop, with the spool wide open, the pump node sits on the relief's static characteristic
    p = sc.hydraulics
    pu, qr = tr.columns["circuit/p_pump"][-1], tr.columns["circuit/Q_relief"][-1]
    assert pu == pytest.approx(p.relief_cracking_pressure + qr / p.relief_gradient, rel=1e-9)
    assert p.relief_cracking_pressure < pu < p.relief_full_pressure
    # a bad key of the table: exit 2, naming it
    assert main(["run", str(path), "--out", str(tmp_path / "bad"), "--set", "hydraulics.polytropic_index=3"]) == 2
    assert "hydraulics.polytropic_index" in capsys.readouterr().err


def test_a_supply_drop_fault_on_a_power_unit_is_refused():
    with pytest.raises(InputError) as info:
        hydrosim.load(ROOT / "scenarios" / "faults" / "supply_drop_20.toml", {"hydraulics.supply": "power_unit"})
    assert "faults.0.kind" in str(info.value) and "power unit" in str(info.value)


def _doc_table(heading: str) -> list[list[str]]:
    text = (ROOT / "docs" / "hydraulics.md").read_text()
    part = text[text.index(heading):]
    rows = []
    for line in part.splitlines()[1:]:
        if line.startswith("#"):
            break
        if line.startswith("| `"):
            rows.append([c.strip().strip("`") for c in line.strip("|").split("|")])
    return rows


def test_the_docs_parameter_table_is_the_defaults():
    rows = _doc_table("## Parameters")
    defaults = hc.CircuitParams().to_dict()
    assert [r[0] for r in rows] == list(defaults)
    for key, value, *_ in rows:
        want = defaults[key]
        assert (value == want) if isinstance(want, str) else (float(value) == want), key


def test_the_docs_signal_table_is_the_trace_group():
    rows = _doc_table("## What a run records")
    assert [r[0] for r in rows] == [f"circuit/{n}" for n in hc.SIGNALS]


def test_an_accumulator_that_runs_empty_closes_and_the_supply_falls_below_its_precharge():
    # a fixed pump below a laminar load's demand: the accumulator gives its oil, then its port closes
    p = hc.CircuitParams(supply="power_unit", pump="fixed", pump_leakage=0.0, accumulator_volume=1e-3,
                         accumulator_precharge=150e5)
    g = 2.0 * p.fixed_flow / 200e5  # takes twice the pump's flow at 200 bar
    t, z = _run_circuit(p, 2.0, lambda z: (g * z[hc.Z_PS], g, 0.0, 0.0), p0=200e5)
    vg, q_acc, pu = z[:, hc.Z_VG], z[:, hc.NZ + 2], z[:, hc.Z_PU]
    assert np.all(vg <= p.accumulator_volume)
    assert vg[0] < p.accumulator_volume and p.accumulator_volume - vg[-1] < 1e-3 * p.accumulator_volume
    assert abs(q_acc[-1]) < 1e-3 * p.fixed_flow  # closed
    # then the pump alone feeds the load: p_S = Q / g, below the precharge
    assert z[-1, hc.Z_PS] == pytest.approx(p.fixed_flow / g, rel=1e-4) and pu[-1] < p.accumulator_precharge
    # and in a run: counted in the circuit's events
    sc = hydrosim.load(ROOT / "scenarios" / "circuit" / "boom_elbow_fast.toml",
                       {"duration": 3.0, "hydraulics.accumulator_precharge": 200e5,
                        "hydraulics.accumulator_volume": 0.5e-3})
    tr = Simulation(sc).run()
    assert tr.status == "complete"
    assert tr.events["circuit"]["accumulator_empty_s"] > 0.1
    assert np.all(tr.columns["circuit/V_gas"] <= 0.5e-3)
