"""The valve-controlled cylinder (hydrosim.core.hydraulics): parameters, physics pieces, scheme, linearisation."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm
from scipy.optimize import fsolve

from hydrosim.core import hydraulics as hy
from hydrosim.core.hydraulics import (
    BAR,
    ValveCylinder,
    ValveCylinderParams,
    bulk_modulus,
    cylinder_force,
    hydraulic_rhs,
    linearise,
    orifice_flow,
    orifice_flow_slope,
    pressure_rates,
    stop_force,
)
from hydrosim.core.hydraulics import kernel as hy_kernel

P = ValveCylinderParams()

# 1-DOF elbow link of hydraulics.md: link J about the joint, gravity -MGL sin(theta) (theta = 0 hanging),
# cylinder between a base pin at A from the joint and a rod eye at B, angle PHI0 between them at theta = 0.
J = 303.0
MGL = 3172.5
A, B, PHI0, L_RETRACTED = 0.85, 0.28, math.radians(83.6), 0.63


def geometry(theta: float) -> tuple[float, float]:
    """Piston position y (m) and moment arm r = dL/dtheta (m) at joint angle theta."""
    length = math.sqrt(A * A + B * B - 2 * A * B * math.cos(PHI0 + theta))
    return length - L_RETRACTED, A * B * math.sin(PHI0 + theta) / length


Y_MID, R_MID = geometry(0.0)


@pytest.fixture(params=["jit", "plain"])
def kernel_path(request, monkeypatch):
    """Run a test with ValveCylinder on the numba-compiled kernel and on the plain Python one."""
    if request.param == "jit":
        if hy.jit_kernel() is None:
            pytest.skip(f"numba kernel unavailable: {hy._jit_error}")
        monkeypatch.delenv("HYDROSIM_NO_JIT", raising=False)
    else:
        monkeypatch.setenv("HYDROSIM_NO_JIT", "1")
    assert ValveCylinder(P).jit == (request.param == "jit")
    yield request.param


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


# ---------------------------------------------------------------------------------------------------
# physics pieces
# ---------------------------------------------------------------------------------------------------


def test_orifice_regularisation():
    kv, o, pcr = P.valve_coefficient, 0.7, P.transition_pressure
    dps = np.linspace(-5 * pcr, 5 * pcr, 2001)
    q = np.array([orifice_flow(kv, o, d, pcr) for d in dps])
    # odd, continuous (bounded increments on a fine grid), monotone
    assert np.allclose(q, -q[::-1], rtol=0, atol=1e-18)
    assert orifice_flow(kv, o, 0.0, pcr) == 0.0
    assert np.all(np.diff(q) > 0)
    slope0 = kv * o / math.sqrt(pcr)
    assert np.max(np.abs(np.diff(q))) <= 1.01 * slope0 * (dps[1] - dps[0])
    # slope: analytic vs central difference, continuous through 0
    for d in (-3 * pcr, -1.0, 0.0, 1.0, 0.3 * pcr, 7 * pcr):
        h = 1e-3 * pcr
        fd = (orifice_flow(kv, o, d + h, pcr) - orifice_flow(kv, o, d - h, pcr)) / (2 * h)
        assert orifice_flow_slope(kv, o, d, pcr) == pytest.approx(fd, rel=1e-5)
    assert orifice_flow_slope(kv, o, 0.0, pcr) == pytest.approx(slope0)
    # turbulent law far from 0
    for d in (100 * pcr, 35e5 * 10):
        assert orifice_flow(kv, o, d, pcr) == pytest.approx(kv * o * math.sqrt(d), rel=1e-4)
        assert orifice_flow(kv, o, -d, pcr) == pytest.approx(-kv * o * math.sqrt(d), rel=1e-4)
    # rated: one full edge at dp_N passes Q_N
    assert orifice_flow(kv, 1.0, P.rated_pressure_drop, pcr) == pytest.approx(P.rated_flow, rel=2e-3)


def test_bulk_modulus_limits():
    e, a, pa = P.bulk_modulus, P.air_fraction, P.atmospheric_pressure
    assert bulk_modulus(200 * BAR, e, a, pa) == pytest.approx(e, rel=1e-3)
    assert bulk_modulus(50 * BAR, e, a, pa) == pytest.approx(e, rel=1e-2)
    assert bulk_modulus(0.0, e, a, pa) < 0.5 * e
    near_vacuum = -pa + 10.0
    assert bulk_modulus(near_vacuum, e, a, pa) < 100.0          # ~ the absolute pressure (ideal gas)
    assert bulk_modulus(-pa, e, a, pa) == 0.0
    ps = np.linspace(-pa + 1.0, 300 * BAR, 5000)
    b = np.array([bulk_modulus(p, e, a, pa) for p in ps])
    assert np.all(np.diff(b) > 0) and np.all(b > 0)
    # Psi is the integral of 1/beta
    s0, s1 = 2e4, 3e5
    num = np.trapezoid(1.0 / np.array([bulk_modulus(s - pa, e, a, pa) for s in np.geomspace(s0, s1, 20001)]),
                       np.geomspace(s0, s1, 20001))
    c1 = a * pa
    assert hy.compressibility_potential(s1, e, c1) - hy.compressibility_potential(s0, e, c1) == pytest.approx(
        num, rel=1e-6)


def test_end_stop_pushes_never_pulls():
    s = P.stroke
    rng = np.random.default_rng(0)
    for _ in range(2000):
        v = rng.uniform(-2.0, 2.0)
        pen = rng.uniform(0.0, 5e-3) * rng.choice([1e-3, 1.0])
        assert stop_force(P, -pen, v) >= 0.0
        assert stop_force(P, s + pen, v) <= 0.0
        assert stop_force(P, rng.uniform(0.0, s), v) == 0.0
    # spring only when at rest; moving out of the stop fast: the damping does not pull
    assert stop_force(P, -1e-3, 0.0) == pytest.approx(P.stop_stiffness * 1e-3)
    assert stop_force(P, -1e-4, 5.0) == 0.0
    assert stop_force(P, s + 1e-4, -5.0) == 0.0
    # full damping beyond the transition, continuous at contact
    assert stop_force(P, -2e-3, -0.1) == pytest.approx(P.stop_stiffness * 2e-3 + P.stop_damping * 0.1)
    assert stop_force(P, -1e-9, -1.0) < 1.0
    assert stop_force(P, 0.0, -1.0) == 0.0


def test_spool_transition_is_the_matrix_exponential():
    for zeta in (0.3, 0.7, 1.0, 2.0):
        w, h = 2 * math.pi * 200, 2.5e-4
        phi = hy.spool_transition(w, zeta, h)
        ref = expm(np.array([[0.0, 1.0], [-w * w, -2 * zeta * w]]) * h)
        assert np.allclose(np.array(phi).reshape(2, 2), ref, rtol=1e-9, atol=1e-12)


def test_step_integrates_the_public_rhs(kernel_path):
    """One implementation: a tiny step moves the state along hydraulic_rhs."""
    c = ValveCylinder(P, Y_MID)
    c.set_state(0.3, 50.0, 120 * BAR, 60 * BAR)
    assert c.force(0.2, 0.0) == pytest.approx(P.bore_area * 120 * BAR - P.rod_side_area * 60 * BAR)
    y, v, cmd, dt = 0.2, 0.05, 0.5, 1e-9
    before = np.array(c.state)
    rhs = np.array(hydraulic_rhs(P, tuple(before), y, v, cmd))
    c.step(dt, y, v, cmd)
    assert np.allclose((np.array(c.state) - before) / dt, rhs, rtol=1e-4, atol=1e-6)
    assert pressure_rates(P, 0.3, 120 * BAR, 60 * BAR, y, v) == pytest.approx(tuple(rhs[2:]), rel=1e-3)


# ---------------------------------------------------------------------------------------------------
# equilibrium, events
# ---------------------------------------------------------------------------------------------------


def test_static_equilibrium_holds(kernel_path):
    c = ValveCylinder(P)
    eq = c.reset(Y_MID)
    assert c.force(Y_MID, 0.0) == pytest.approx(0.0, abs=1e-6)
    for _ in range(1000):
        c.step(1e-3, Y_MID, 0.0, eq.x0)
    assert abs(c.p1 - eq.p1) < 0.1 * BAR and abs(c.p2 - eq.p2) < 0.1 * BAR
    assert abs(c.force(Y_MID, 0.0)) < 1.0
    assert c.counts.steps == 1000 and c.counts.saturated_steps == c.counts.cavitation_steps == 0
    # holding a load at another position
    eq = c.reset(0.1, load_force=20e3)
    assert c.force(0.1, 0.0) == pytest.approx(20e3, rel=1e-9)
    for _ in range(500):
        c.step(5e-4, 0.1, 0.0, eq.x0)
    assert c.force(0.1, 0.0) == pytest.approx(20e3, abs=50.0)
    with pytest.raises(ValueError, match=r"^load_force: expected within"):
        c.reset(0.1, load_force=1e6)


def test_reset_with_given_spool_and_steady_velocity(kernel_path):
    c = ValveCylinder(P)
    eq = c.reset(Y_MID, x_v=0.1)
    assert eq.x0 == 0.1 and c.x_v == 0.1
    assert pressure_rates(P, 0.1, c.p1, c.p2, Y_MID, 0.0) == pytest.approx((0.0, 0.0), abs=1e-3)
    eq = c.reset(Y_MID, v=0.1, load_force=5e3)
    assert pressure_rates(P, eq.x0, eq.p1, eq.p2, Y_MID, 0.1) == pytest.approx((0.0, 0.0), abs=1e-3)
    assert c.force(Y_MID, 0.1) == pytest.approx(5e3, rel=1e-6)


def test_event_counters_and_signals(kernel_path):
    c = ValveCylinder(P, Y_MID)
    c.step(1e-3, Y_MID, 0.0, 1.5)
    c.step(1e-3, Y_MID, 0.0, -3.0)
    c.step(1e-3, Y_MID, 0.0, 1.0)
    assert c.counts.saturated_steps == 2
    sig = c.signals()
    assert sig["spool_saturated"] is False and sig["x_cmd"] == 1.0
    assert set(sig) >= {"x_v", "x_v_dot", "p1", "p2", "Q_A", "Q_B", "friction_force", "stop_force",
                        "cavitating", "spool_saturated", "applied_force", "hydraulic_force"}
    assert (sig["Q_A"], sig["Q_B"]) == c.flows()
    # two entries into the retracted stop and one into the extended: three hits
    for y in (0.1, -1e-4, -2e-4, 0.1, -1e-4, 0.2, P.stroke + 1e-4, P.stroke + 2e-4):
        c.step(1e-3, y, 0.0, 0.0)
    assert c.counts.stop_hits == 3
    with pytest.raises(ValueError, match=r"^dt: expected"):
        c.step(0.0, 0.1, 0.0, 0.0)
    with pytest.raises(ValueError, match=r"^x_cmd: expected"):
        c.step(1e-3, 0.1, 0.0, float("nan"))


def test_force_timing_and_displacement_bookkeeping(kernel_path):
    c = ValveCylinder(P, Y_MID)
    eq = c.reset(Y_MID)
    before = P.bore_area * c.p1 - P.rod_side_area * c.p2
    c.step(1e-3, Y_MID, 0.0, 1.0)
    # the force held over the step is that of the pressures at its start
    assert c.held_hydraulic_force == pytest.approx(before)
    assert c.force(Y_MID, 0.0) == pytest.approx(before)
    assert c.signals()["hydraulic_force"] != pytest.approx(before)
    # a jump of the piston larger than sync_tolerance is not fed back as flow
    c.reset(Y_MID)
    c.step(1e-3, Y_MID, 0.0, eq.x0)
    c.step(1e-3, Y_MID + 0.01, 0.0, eq.x0)
    assert abs(c.p1 - eq.p1) < 0.1 * BAR and abs(c.p2 - eq.p2) < 0.1 * BAR
    # a small one is: extending by 10 um expands the bore side by A1*dy (beta*A1*dy/V1 = 0.38 bar)
    c.reset(Y_MID)
    c.step(1e-3, Y_MID, 0.0, eq.x0)
    c.step(1e-3, Y_MID + 1e-5, 0.0, eq.x0)
    v1, v2 = hy.chamber_volumes(P, Y_MID)
    assert eq.p1 - c.p1 == pytest.approx(P.bulk_modulus * P.bore_area * 1e-5 / v1, rel=0.1)
    assert c.p2 - eq.p2 == pytest.approx(P.bulk_modulus * P.rod_side_area * 1e-5 / v2, rel=0.1)


# ---------------------------------------------------------------------------------------------------
# the discrete scheme against a Radau reference (1-DOF elbow, MuJoCo-like coupling)
# ---------------------------------------------------------------------------------------------------

T_END = 3.0
SCENARIOS = {
    # full opening out for 1 s (hits the extended stop and bounces on it), fast reversal, reversal again
    # while moving fast (the bore side cavitates), then hold
    "extend": [(0.1, None), (1.1, 1.0), (1.45, -1.0), (1.7, 1.0), (T_END, None)],
    # saturated commands: into the retracted stop, reversal, reversal while moving (rod side cavitates)
    "retract": [(0.1, None), (1.1, -1.2), (1.5, 1.2), (1.75, -1.2), (T_END, None)],
}


def _command(spec, x0):
    spec = [(t1, x0 if u is None else u) for t1, u in spec]

    def cmd(t: float) -> float:
        for t1, u in spec:
            if t < t1:
                return u
        return spec[-1][1]

    return spec, cmd


def _reference(spec, z0, ts):
    """Radau on [theta, omega, x_v, x_v', p1, p2], segment by segment between command switches."""
    k = hy.valve_consts(P)

    def rhs(t, z, u):
        th, om, x, w, p1, p2 = z
        y, r = geometry(th)
        v = r * om
        dx, dw, dp1, dp2 = hydraulic_rhs(P, (x, w, p1, p2), y, v, u, k)
        f = cylinder_force(P, p1, p2, y, v)
        return [om, (r * f - MGL * math.sin(th)) / J, dx, dw, dp1, dp2]

    out = np.empty((len(ts), 6))
    out[0] = z0
    z, t0 = np.asarray(z0, float), 0.0
    for t1, u in spec:
        idx = np.nonzero((ts > t0 + 1e-12) & (ts <= t1 + 1e-12))[0]
        sol = solve_ivp(rhs, (t0, t1), z, method="Radau", rtol=1e-8, t_eval=ts[idx], args=(u,),
                        atol=[1e-9, 1e-8, 1e-9, 1e-6, 1e-1, 1e-1])
        assert sol.success, sol.message
        out[idx] = sol.y.T
        z, t0 = sol.y[:, -1], t1
    return out


def _discrete(cyl, cmd, dt, n):
    """MuJoCo-like loop: hydraulics step(dt, y, v, x_cmd), then force(y, v), then semi-implicit Euler."""
    th, om = 0.0, 0.0
    out = np.empty((n + 1, 4))
    out[0] = th, om, cyl.p1, cyl.p2
    for i in range(n):
        y, r = geometry(th)
        v = r * om
        cyl.step(dt, y, v, cmd(i * dt))
        f = cyl.force(y, v)
        om += dt * (r * f - MGL * math.sin(th)) / J
        th += dt * om
        out[i + 1] = th, om, cyl.p1, cyl.p2
    return out


@pytest.mark.slow  # a scipy Radau reference: seconds of CPU each (make test runs it, make check does not)
@pytest.mark.parametrize("scenario", sorted(SCENARIOS))
def test_discrete_scheme_matches_radau_reference(scenario):
    dt = 1e-3
    n = int(round(T_END / dt))
    ts = np.arange(n + 1) * dt
    cyl = ValveCylinder(P, Y_MID)
    eq = cyl.reset(Y_MID)
    spec, cmd = _command(SCENARIOS[scenario], eq.x0)
    ref = _reference(spec, [0.0, 0.0, eq.x0, 0.0, eq.p1, eq.p2], ts)
    got = _discrete(cyl, cmd, dt, n)

    # the scenario does what it claims: stop contact, cavitation (both runs), saturation where asked
    assert cyl.counts.stop_hits >= 1
    assert cyl.counts.cavitation_steps > 0
    p_abs_min_ref = ref[:, 4:].min() + P.atmospheric_pressure
    assert p_abs_min_ref < P.cavitation_pressure
    assert (cyl.counts.saturated_steps > 0) == (scenario == "retract")
    y_ref = np.array([geometry(th)[0] for th in ref[:, 0]])
    assert y_ref.min() < 0.0 or y_ref.max() > P.stroke
    # pressures never below vacuum (beyond a tiny tolerance)
    assert got[:, 2:].min() + P.atmospheric_pressure >= -1e-6

    angle_err = np.max(np.abs(got[:, 0] - ref[:, 0]))
    pressure_err = np.max(np.abs(got[:, 2:] - ref[:, 4:]))
    print(f"{scenario}: max angle error {angle_err * 1e3:.3f} mrad, max pressure error "
          f"{pressure_err / BAR:.3f} bar at dt = {dt * 1e3:g} ms; {cyl.counts}")
    assert angle_err <= 2e-3
    assert pressure_err <= 5 * BAR


# ---------------------------------------------------------------------------------------------------
# one implementation: the numba-compiled step kernel against the plain Python one
# ---------------------------------------------------------------------------------------------------


def _drive(cyl, kind, seed=0):
    """Rows of everything the class reports along a command profile (the same for any kernel path)."""
    rows = []

    def record(y, v):
        s, c = cyl.signals(), cyl.counts
        rows.append((c.steps, c.saturated_steps, c.cavitation_steps, c.stop_hits, *cyl.state, *cyl.flows(),
                     cyl.force(y, v), cyl.force(y + 1e-4, -v), cyl.held_hydraulic_force, s["friction_force"],
                     s["stop_force"], s["hydraulic_force"], s["applied_force"], float(s["cavitating"]),
                     float(s["spool_saturated"])))

    if kind in SCENARIOS:  # the Radau scenarios on the 1-DOF elbow: stop impacts, cavitation, saturation
        dt, n = 1e-3, int(round(T_END / 1e-3))
        _, cmd = _command(SCENARIOS[kind], cyl.reset(Y_MID).x0)
        th = om = 0.0
        for i in range(n):
            y, r = geometry(th)
            v = r * om
            cyl.step(dt, y, v, cmd(i * dt))
            record(y, v)
            om += dt * (r * cyl.force(y, v) - MGL * math.sin(th)) / J
            th += dt * om
        return np.array(rows)
    # a random walk of the piston (into both stops, with jumps beyond sync_tolerance), noisy saturating
    # commands, changing dt, set_state / resync / reset, and a few absurd inputs
    p = cyl.params
    rng = np.random.default_rng(seed)
    y, v = 0.5 * p.stroke, 0.0
    for i in range(3000):
        dt = (1e-3, 5e-4, 2e-3)[(i // 400) % 3]
        if i % 797 == 300:
            cyl.set_state(0.2, 10.0, 50 * BAR, 40 * BAR)
        if i % 1111 == 600:
            cyl.resync()
        if i == 1500:
            cyl.reset(0.3 * p.stroke, v=0.05, load_force=5e3)
            y, v = 0.3 * p.stroke, 0.05
        v = min(1.5, max(-1.5, v + rng.normal(0.0, 0.05)))
        y += v * dt + (0.01 if i % 733 == 7 else 0.0)
        if not -4e-3 < y < p.stroke + 4e-3:
            y, v = min(p.stroke + 4e-3, max(-4e-3, y)), -0.5 * v
        cyl.step(dt, y, v, 1.4 * math.sin(0.011 * i) + rng.normal(0.0, 0.2))
        record(y, v)
    for y, v in ((0.2, 1e300), (float("nan"), 0.0), (0.2, float("inf"))):
        cyl.reset(0.2)
        cyl.step(1e-3, y, v, 0.1)
        record(0.2, 0.0)
    return np.array(rows)


@pytest.mark.parametrize("kind", [*sorted(SCENARIOS), "random_elbow", "random_shoulder"])
def test_jitted_kernel_agrees_with_the_plain_one(kind):
    """The compiled kernel is numba.njit of the same functions: same states, outputs and counters.

    Asserted: counters equal, every reported value within 1e-12 of its column's scale (on x86-64 Linux
    with numba 0.68 they are bit-identical: the printed difference is 0).
    """
    if hy.jit_kernel() is None:
        pytest.skip(f"numba kernel unavailable: {hy._jit_error}")
    params = ValveCylinderParams.shoulder() if kind == "random_shoulder" else P
    fast, plain = ValveCylinder(params, jit=True), ValveCylinder(params, jit=False)
    assert fast.jit and not plain.jit
    a, b = _drive(fast, kind), _drive(plain, kind)
    # the counters (the first four columns) after every step
    assert np.array_equal(a[:, :4], b[:, :4]) and fast.counts == plain.counts
    # the profile does reach the stops and cavitation, and saturates the spool
    assert a[:, 2].max() > 0 and a[:, 3].max() >= 1 and (a[:, 1].max() > 0) == (kind != "extend")
    scale = np.nanmax(np.abs(b), axis=0)
    scale[~(scale > 0)] = 1.0
    diff = np.where(np.isnan(a) & np.isnan(b), 0.0, np.abs(a - b)) / scale
    assert np.array_equal(np.isnan(a), np.isnan(b))
    print(f"{kind}: {len(a)} steps, largest jit-vs-plain difference {np.max(diff):.3g} of the column scale, "
          f"bit-identical: {np.array_equal(a, b, equal_nan=True)}; {fast.counts}")
    assert np.max(diff) <= 1e-12


def test_kernel_selection(monkeypatch):
    # the kernel's Python functions stay plain Python functions (register_jitable returns them unchanged)
    for f in hy.KERNEL_CALLEES + (hy.step_entry,):
        assert type(f).__name__ == "function"
    kernel = hy.jit_kernel()
    if kernel is not None:
        assert kernel.py_func is hy.step_entry
        monkeypatch.delenv("HYDROSIM_NO_JIT", raising=False)
        assert ValveCylinder(P).jit
        monkeypatch.setenv("HYDROSIM_NO_JIT", "1")
        assert not ValveCylinder(P).jit
        assert ValveCylinder(P, jit=True).jit  # explicit beats the environment
    # numba missing: the default falls back to the plain path, an explicit request fails
    # (patched where jit_kernel() and ValveCylinder read them: the kernel module's globals)
    monkeypatch.setattr(hy_kernel, "_jit_kernel", None)
    monkeypatch.setattr(hy_kernel, "_jit_error", "numba not importable: (test)")
    monkeypatch.delenv("HYDROSIM_NO_JIT", raising=False)
    assert not ValveCylinder(P).jit
    with pytest.raises(RuntimeError, match="jit=True: numba not importable"):
        ValveCylinder(P, jit=True)


# ---------------------------------------------------------------------------------------------------
# linearisation
# ---------------------------------------------------------------------------------------------------


def _settled(x, v, guess):
    """Pressures with p1' = p2' = 0 (scipy fsolve on the module's pressure rates)."""
    def f(z):
        return np.array(pressure_rates(P, x, z[0] * BAR, z[1] * BAR, Y_MID, v)) * 1e-9

    z = fsolve(f, np.asarray(guess) / BAR, xtol=1e-12)
    assert np.max(np.abs(f(z))) < 1e-9  # rates below 1 Pa/s
    return z * BAR


def test_linearisation_matches_hydraulics_md_and_finite_differences():
    m_eq = J / R_MID**2
    lin = linearise(P, Y_MID, mass=m_eq)
    # hydraulics.md at mid-stroke, zero load (moment arm 0.2735 m, J = 303 kg m^2)
    assert R_MID == pytest.approx(0.2735, abs=1e-4)
    assert lin.x0 == pytest.approx(-0.063, abs=1e-3)
    assert lin.p1 / BAR == pytest.approx(86, abs=0.5)
    assert lin.p2 / BAR == pytest.approx(127, abs=0.5)
    assert R_MID * lin.force_gain == pytest.approx(45_900, rel=0.005)
    assert R_MID**2 * lin.damping == pytest.approx(15_355, rel=0.005)
    assert lin.omega_h / (2 * math.pi) == pytest.approx(10.5, abs=0.1)
    assert lin.zeta_h == pytest.approx(0.69, abs=0.01)
    # Merritt relations
    assert lin.damping_hydraulic == pytest.approx(P.bore_area**2 / lin.flow_pressure_coefficient)
    assert lin.force_gain == pytest.approx(P.bore_area * lin.flow_gain / lin.flow_pressure_coefficient)
    assert lin.damping == pytest.approx(lin.damping_hydraulic + P.viscous_friction)

    # finite differences of the module's own rhs: settle the pressures at perturbed spool / velocity
    p0 = _settled(lin.x0, 0.0, (lin.p1, lin.p2))
    assert p0 == pytest.approx([lin.p1, lin.p2], rel=1e-7)
    hx, hv = 1e-5, 1e-5

    def hforce(p):
        return P.bore_area * p[0] - P.rod_side_area * p[1]

    gain = (hforce(_settled(lin.x0 + hx, 0.0, p0)) - hforce(_settled(lin.x0 - hx, 0.0, p0))) / (2 * hx)
    damp = -(hforce(_settled(lin.x0, hv, p0)) - hforce(_settled(lin.x0, -hv, p0))) / (2 * hv)
    assert lin.force_gain == pytest.approx(gain, rel=1e-4)
    assert lin.damping_hydraulic == pytest.approx(damp, rel=1e-4)

    # hydraulic mode: eigenvalues of the finite-difference Jacobian of the continuous (v, p1, p2) system
    def rhs(z):
        v, p1, p2 = z
        f1, f2 = pressure_rates(P, lin.x0, p1, p2, Y_MID, v)
        force = P.bore_area * p1 - P.rod_side_area * p2 - P.viscous_friction * v
        return np.array([force / m_eq, f1, f2])

    z0 = np.array([0.0, lin.p1, lin.p2])
    steps = np.array([1e-6, 10.0, 10.0])
    jac = np.column_stack([(rhs(z0 + np.eye(3)[i] * steps[i]) - rhs(z0 - np.eye(3)[i] * steps[i])) / (2 * steps[i])
                           for i in range(3)])
    lam = max(np.linalg.eigvals(jac), key=lambda z: z.imag)
    assert abs(lam) == pytest.approx(lin.omega_h, rel=1e-4)
    assert -lam.real / abs(lam) == pytest.approx(lin.zeta_h, rel=1e-4)
    print(f"x0 = {lin.x0:.4f}, p1/p2 = {lin.p1 / BAR:.2f}/{lin.p2 / BAR:.2f} bar, g = {R_MID * lin.force_gain:.0f} "
          f"N m, B = {R_MID**2 * lin.damping:.0f} N m s/rad (hydraulic {R_MID**2 * lin.damping_hydraulic:.0f}), "
          f"f_h = {lin.omega_h / 2 / math.pi:.2f} Hz, zeta = {lin.zeta_h:.3f}")


def test_linearisation_without_mass_and_with_load():
    lin = linearise(P, 0.1, load_force=10e3)
    assert math.isnan(lin.omega_h) and math.isnan(lin.zeta_h)
    assert P.bore_area * lin.p1 - P.rod_side_area * lin.p2 == pytest.approx(10e3, rel=1e-9)
    assert lin.x0 > linearise(P, 0.1).x0


def test_a_parameter_error_carries_its_key_as_data():
    from hydrosim.core.hydraulics import ParamError

    with pytest.raises(ParamError) as err:
        ValveCylinderParams.from_mapping({"bleed": -1.0})
    assert (err.value.key, err.value.expected) == ("bleed", "expected >= 0 m^3/(s Pa), got -1.0")
    with pytest.raises(ParamError) as err:
        ValveCylinderParams.from_mapping({"spool_frequncy": 100.0})
    assert err.value.key == "spool_frequncy" and "did you mean 'spool_frequency'" in err.value.expected


def test_a_divergence_is_described_once_for_the_class_and_the_pipeline():
    from hydrosim.core.hydraulics import kernel

    c = ValveCylinder(P)
    assert c.divergence() is None
    s, _ = c.storage  # what the pipeline steps in place: its divergence flag is read through the cylinder
    s[kernel.VS_DIVERGED], s[kernel.VS_DP1], s[kernel.VS_DP2] = 1.0, math.nan, -math.inf
    assert c.divergence() == "hydraulic state diverged (p1 = nan, p2 = -inf)"
