"""Equilibrium and linearisation of the valve-cylinder: the settled pressures, the holding spool offset
(:func:`holding_equilibrium`), the no-load speed (:func:`no_load_speed`), the linearisation at an operating
point (:func:`linearise`, :class:`Linearisation`) and its hydraulic mode.

Pure functions of the parameters (:mod:`hydrosim.core.hydraulics.params`) and the physics pieces
(:mod:`hydrosim.core.hydraulics.physics`); the equilibrium and the linearisation are cached (every run of a
scenario asks the same). The Newton on the settled pressures and the bisection for the holding spool
(:func:`settle`, :func:`holding`) are written in the subset numba compiles and run compiled where numba is on
(an environment's reset solves them for each episode's drawn valve): the same operations, so the same numbers
(tests/test_envs_reset.py).
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np

from controllers.jit import jitable
from hydrosim.core.hydraulics.params import ValveCylinderParams
from hydrosim.core.hydraulics.physics import (
    ValveConsts,
    bulk_modulus,
    chamber_volumes,
    friction_force,
    net_flows,
    valve_consts,
    valve_flows,
)


def steady_pressures(params: ValveCylinderParams, k: ValveConsts, x: float, v: float, y: float,
                      guess: tuple[float, float] | None = None) -> tuple[float, float]:
    """Pressures with zero net chamber flows (p1' = p2' = 0) at spool x and piston velocity v.

    2-D Newton on the net flows with backtracking; pressures kept above vacuum (:func:`settle`, compiled
    with numba where it is on: the same operations, so the same numbers).
    """
    ps, pt = params.supply_pressure, params.tank_pressure
    p1, p2 = guess if guess is not None else (0.5 * (ps + pt), 0.5 * (ps + pt))
    p1, p2, ok = solvers()[0](float_consts(k), float(x), float(v), float(p1), float(p2),
                               -params.atmospheric_pressure + 1.0, tolerance(k, v))
    if not ok:
        raise ArithmeticError(f"steady-state pressures did not converge (x_v = {x!r}, v = {v!r})")
    return p1, p2


def tolerance(k: ValveConsts, v: float) -> float:
    """The residual norm (m^3/s) below which the settled pressures are converged."""
    return 1e-8 * (k.kv * math.sqrt(k.ps - k.pt) + (k.a1 + k.a2) * abs(v))


@jitable
def settle(k, x, v, p1, p2, floor, tol):
    """Newton on the net chamber flows from (p1, p2) at spool x, velocity v; pressures floored at ``floor``;
    returns (p1, p2, the residual norm <= tol)."""
    ci = k.ci
    f = net_flows(k, x, p1, p2, v)
    n1, n2, _, _ = f
    norm = math.hypot(n1, n2)
    for _ in range(200):
        n1, n2, g1, g2 = f
        det = g1 * g2 - ci * ci
        d1 = (n1 * g2 + ci * n2) / det
        d2 = (n2 * g1 + ci * n1) / det
        step = 1.0
        while True:
            q1 = p1 + step * d1
            if floor > q1:  # max(q1, floor), NaN kept
                q1 = floor
            q2 = p2 + step * d2
            if floor > q2:
                q2 = floor
            fn = net_flows(k, x, q1, q2, v)
            m1, m2, _, _ = fn
            nn = math.hypot(m1, m2)
            if nn < norm or step < 1e-6:
                break
            step *= 0.5
        done = abs(q1 - p1) < 1e-10 * (abs(p1) + 1e5) and abs(q2 - p2) < 1e-10 * (abs(p2) + 1e5)
        p1, p2, f, norm = q1, q2, fn, nn
        if done or norm == 0.0:
            break
    return p1, p2, norm <= tol


@jitable
def holding(k, v, target, lim, floor, tol, p0, a1, a2):
    """The bisection of :func:`holding_equilibrium` over [-lim, lim] (``p0`` the pressures a first Newton
    starts from). Returns (code, x0, p1, p2, f_lo, f_hi, x): code 0 found; 1 the force is out of [f_lo, f_hi];
    2 no steady state at spool x (at rest, or at the end)."""
    lo, hi = -lim, lim
    p1, p2, ok = settle(k, lo, v, p0, p0, floor, tol)
    if not ok and v == 0.0:
        return 2, 0.0, 0.0, 0.0, 0.0, 0.0, lo
    # no steady state: the expanding chamber would need less than vacuum (force beyond any value)
    flo = a1 * p1 - a2 * p2 - target if ok else (-math.inf if v > 0 else math.inf)
    p1, p2, ok = settle(k, hi, v, p0, p0, floor, tol)
    if not ok and v == 0.0:
        return 2, 0.0, 0.0, 0.0, 0.0, 0.0, hi
    fhi = a1 * p1 - a2 * p2 - target if ok else (-math.inf if v > 0 else math.inf)
    if not (flo <= 0.0 and 0.0 <= fhi):
        return 1, 0.0, 0.0, 0.0, flo, fhi, 0.0
    g1, g2 = p0, p0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        p1, p2, ok = settle(k, mid, v, g1, g2, floor, tol)
        if ok:
            fm = a1 * p1 - a2 * p2 - target
            g1, g2 = p1, p2
        elif v == 0.0:
            return 2, 0.0, 0.0, 0.0, flo, fhi, mid
        else:
            fm = -math.inf if v > 0 else math.inf
        if fm > 0.0:
            hi = mid
        else:
            lo = mid
        if hi - lo < 1e-14:
            break
    x0 = 0.5 * (lo + hi)
    p1, p2, ok = settle(k, x0, v, g1, g2, floor, tol)
    if not ok:
        return 2, 0.0, 0.0, 0.0, flo, fhi, x0
    return 0, x0, p1, p2, flo, fhi, x0


_compiled: tuple | None = None


def solvers() -> tuple:
    """(settle, holding): numba-compiled entries where numba is on (built or loaded from the cache on first
    use), else the plain functions."""
    global _compiled
    if _compiled is None:
        from controllers import jit as project_jit
        from hydrosim.core.hydraulics import kernel

        if not project_jit.JIT or kernel.jit_kernel() is None:  # the kernel registers the physics callees
            _compiled = (settle, holding)
        else:
            _compiled = (project_jit.njit(settle, module=__name__), project_jit.njit(holding, module=__name__))
    return _compiled


def float_consts(k: ValveConsts) -> ValveConsts:
    """The constants as floats (one compiled signature)."""
    return ValveConsts._make(map(float, k))


class Equilibrium(NamedTuple):
    x0: float
    """Holding spool offset (normalised)."""
    p1: float
    """Bore-side pressure, Pa gauge."""
    p2: float
    """Rod-side pressure, Pa gauge."""


@functools.lru_cache(maxsize=256)  # a pure function of hashable arguments: every run of a scenario asks the same
def holding_equilibrium(params: ValveCylinderParams, y: float, load_force: float = 0.0, v: float = 0.0,
                        ) -> Equilibrium:
    """Spool offset x0 and pressures with p1' = p2' = 0 and A1 p1 - A2 p2 - F_f(v) = load_force.

    ``load_force`` (N) is the force the cylinder delivers (positive extends), ``v`` a steady piston velocity
    (default 0: holding). The force is monotone in the spool position, so x0 is found by bisection over
    [-spool_limit, spool_limit] (60 halvings), the pressures by Newton at each trial spool position.
    Raises ValueError if the force is outside the range reachable with the spool in its range.
    """
    k = valve_consts(params)
    target = load_force + friction_force(params, v)
    p0 = 0.5 * (params.supply_pressure + params.tank_pressure)
    code, x0, p1, p2, flo, fhi, x = solvers()[1](
        float_consts(k), float(v), float(target), float(params.spool_limit), -params.atmospheric_pressure + 1.0,
        tolerance(k, v), p0, params.bore_area, params.rod_side_area)
    if code == 2:
        raise ArithmeticError(f"steady-state pressures did not converge (x_v = {x!r}, v = {v!r})")
    if code == 1:
        raise ValueError(f"load_force: expected within [{flo + load_force:.6g}, {fhi + load_force:.6g}] N "
                         f"(reachable with |x_v| <= {params.spool_limit}), got {load_force!r}")
    return Equilibrium(x0, p1, p2)


def no_load_speed(params: ValveCylinderParams, x_v: float = 1.0, y: float | None = None) -> float:
    """Steady piston velocity (m/s) at which the cylinder delivers zero force with the spool held at x_v.

    Friction included, pressures settled, at piston position y (default mid-stroke): the flow-limited
    speed of the unloaded cylinder (its sign is that of the motion, positive extends).
    """
    y = 0.5 * params.stroke if y is None else y
    k = valve_consts(params)
    a1, a2 = params.bore_area, params.rod_side_area

    def force(v: float) -> float:
        try:
            p1, p2 = steady_pressures(params, k, x_v, v, y)
        except ArithmeticError:
            return -math.inf if v > 0 else math.inf
        return a1 * p1 - a2 * p2 - friction_force(params, v)

    o = abs(x_v) + max(params.underlap, 0.0) + params.leakage_opening
    vmax = 4.0 * params.valve_coefficient * o * math.sqrt(params.supply_pressure - params.tank_pressure) / a2
    lo, hi = -vmax, vmax
    if not force(lo) > 0.0 > force(hi):
        raise ArithmeticError("no zero-force speed found")
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if force(mid) > 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


class Linearisation(NamedTuple):
    """Linearisation of the valve-cylinder at an operating point (piston position y, load force).

    Quasi-static quantities have the pressures settled (p1' = p2' = 0). Per chamber the valve gives
    dQ_A = K_qa dx - c_a dp1 and dQ_B = K_qb dx - c_b dp2; with the leakages and the piston flow the
    settled pressures are linear in dx and dv, and dF = force_gain dx - damping_hydraulic dv.

    Merritt equivalents referred to the bore area (Q_L = K_q x - K_c P_L, P_L = F/A1, Q_L = A1 v):
    flow_pressure_coefficient K_c = A1^2 / damping_hydraulic (it includes the leakages and the bleed,
    Merritt's K_ce), flow_gain K_q = force_gain K_c / A1. For a symmetric cylinder they reduce to
    Merritt's K_q = dQ_L/dx, K_ce = -dQ_L/dP_L.
    """

    y: float
    """Piston position, m."""
    load_force: float
    """Held cylinder force, N."""
    x0: float
    """Holding spool offset (normalised)."""
    p1: float
    """Bore-side pressure, Pa gauge."""
    p2: float
    """Rod-side pressure, Pa gauge."""
    force_gain: float
    """dF/dx_v, blocked (v = 0) with pressures settled, N per unit spool. Joint: g = r * force_gain."""
    flow_gain: float
    """K_q, m^3/s per unit spool (Merritt equivalent, bore-referred)."""
    flow_pressure_coefficient: float
    """K_c (incl. leakage and bleed), m^3/(s Pa) (Merritt equivalent, bore-referred)."""
    damping_hydraulic: float
    """B_h = -dF/dv with pressures settled = A1^2/K_c, N s/m."""
    damping: float
    """B_cyl = B_h + viscous_friction (Coulomb/Stribeck terms left out), N s/m. Joint: B = r^2 * damping."""
    stiffness_hydraulic: float
    """k_h = beta1 A1^2/V1 + beta2 A2^2/V2, the oil-column stiffness, N/m."""
    mass: float
    """Equivalent mass at the piston used for the mode (e.g. J/r^2), kg; nan if not given."""
    omega_h: float
    """Hydraulic natural frequency |lambda| of the complex pair of the linearised (v, p1, p2) system, rad/s."""
    zeta_h: float
    """Damping ratio -Re(lambda)/|lambda| of that pair."""
    omega_h_merritt: float
    """sqrt(k_h/mass), Merritt's undamped hydraulic frequency, rad/s."""
    conductance_a: float
    """c_a = -dQ_A/dp1 (valve only), m^3/(s Pa)."""
    conductance_b: float
    """c_b = -dQ_B/dp2 (valve only), m^3/(s Pa)."""
    flow_gain_a: float
    """K_qa = dQ_A/dx_v, m^3/s per unit spool."""
    flow_gain_b: float
    """K_qb = dQ_B/dx_v (negative), m^3/s per unit spool."""


@functools.lru_cache(maxsize=256)  # a pure function of hashable arguments (see holding_equilibrium)
def linearise(params: ValveCylinderParams, y: float, load_force: float = 0.0, mass: float | None = None
              ) -> Linearisation:
    """Linearise at piston position y (m) holding ``load_force`` (N); ``mass`` (kg) for the hydraulic mode.

    Derivatives of the valve flows are analytic in the pressures and central differences (h = 1e-7) in the
    spool (the openings are piecewise linear; inside the underlap all four edges are smooth).
    """
    eq = holding_equilibrium(params, y, load_force)
    x0, p1, p2 = eq
    k = valve_consts(params)
    a1, a2 = params.bore_area, params.rod_side_area
    ci, ce = params.cross_leakage, params.external_leakage
    v1, v2 = chamber_volumes(params, y)
    pa, e, air = params.atmospheric_pressure, params.bulk_modulus, params.air_fraction
    beta1, beta2 = bulk_modulus(p1, e, air, pa), bulk_modulus(p2, e, air, pa)
    n = net_flows(k, x0, p1, p2, 0.0)
    ca, cb = n[2] - ci - ce, n[3] - ci - ce
    hx = 1e-7
    qp = valve_flows(params, x0 + hx, p1, p2)
    qm = valve_flows(params, x0 - hx, p1, p2)
    kqa, kqb = (qp[0] - qm[0]) / (2 * hx), (qp[1] - qm[1]) / (2 * hx)
    # settled: M [dp1, dp2] = rhs(dx, dv), M = [[ca+ci+ce, -ci], [-ci, cb+ci+ce]]
    m11, m12, m21, m22 = ca + ci + ce, -ci, -ci, cb + ci + ce
    det = m11 * m22 - m12 * m21

    def solve(r1: float, r2: float) -> tuple[float, float]:
        return (r1 * m22 - m12 * r2) / det, (m11 * r2 - m21 * r1) / det

    dp1x, dp2x = solve(kqa, kqb)          # per unit dx (dv = 0)
    dp1v, dp2v = solve(-a1, a2)           # per unit dv (dx = 0)
    gain = a1 * dp1x - a2 * dp2x
    b_h = -(a1 * dp1v - a2 * dp2v)
    kc = a1 * a1 / b_h
    kq = gain * kc / a1
    k_h = beta1 * a1 * a1 / v1 + beta2 * a2 * a2 / v2
    b_cyl = b_h + params.viscous_friction
    if mass is None or not mass > 0:
        m_eq, w_h, z_h, w_m = float("nan"), float("nan"), float("nan"), float("nan")
    else:
        m_eq = float(mass)
        w_h, z_h = _hydraulic_mode(m_eq, params.viscous_friction, a1, a2, beta1 / v1, beta2 / v2, m11, m12, m21, m22)
        w_m = math.sqrt(k_h / m_eq)
    return Linearisation(y, load_force, x0, p1, p2, gain, kq, kc, b_h, b_cyl, k_h, m_eq, w_h, z_h, w_m,
                         ca, cb, kqa, kqb)


def _hydraulic_mode(m, fv, a1, a2, g1, g2, m11, m12, m21, m22) -> tuple[float, float]:
    """Complex pair of the linear (v, dp1, dp2) system; (|lambda|, -Re lambda/|lambda|)."""
    a = np.array([
        [-fv / m, a1 / m, -a2 / m],
        [-g1 * a1, -g1 * m11, -g1 * m12],
        [g2 * a2, -g2 * m21, -g2 * m22],
    ])
    lam = np.linalg.eigvals(a)
    cplx = [z for z in lam if abs(z.imag) > 1e-9 * abs(z)]
    if not cplx:  # over-damped: report the slowest real mode
        z = max(lam, key=lambda z: z.real)
        return float(abs(z)), 1.0
    z = max(cplx, key=lambda z: z.imag)
    return float(abs(z)), float(-z.real / abs(z))
