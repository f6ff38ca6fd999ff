"""The valve-controlled cylinder (hydrosim.core.hydraulics): its physics pieces, equilibrium and events, the
compiled step kernel against the plain one. Parameters: test_hydraulics_params.py; the discrete scheme against
a Radau reference: test_hydraulics_scheme.py; linearisation: test_hydraulics_linearise.py."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hydraulics_support import MGL, SCENARIOS, T_END, Y_MID, J, P, command, geometry
from scipy.linalg import expm

from hydrosim.core import hydraulics as hy
from hydrosim.core.hydraulics import (
    BAR,
    ValveCylinder,
    ValveCylinderParams,
    bulk_modulus,
    hydraulic_rhs,
    orifice_flow,
    orifice_flow_slope,
    pressure_rates,
    stop_force,
)
from hydrosim.core.hydraulics import kernel as hy_kernel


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
        _, cmd = command(SCENARIOS[kind], cyl.reset(Y_MID).x0)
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
