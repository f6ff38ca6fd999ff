"""The pure physics pieces of the valve-cylinder: orifice, entrained-air bulk modulus, edge openings, valve
flows, chamber volumes, friction, end stops, the pressure rates and their analytic Jacobian, the exact spool
transition and the compressibility potential.

One implementation, used by the step kernel (:mod:`hydrosim.core.hydraulics.kernel`), the equilibrium and
linearisation (:mod:`hydrosim.core.hydraulics.equilibrium`), the class and the tests. Floats in, floats out;
the functions the kernel calls are written in the subset numba compiles.

The forms of Merritt (*Hydraulic Control Systems*), the Hopsan 4/3 valve and cylinder C, and Simscape Fluids'
orifice, entrained-air bulk modulus, translational friction and hard stop).

Conventions
-----------
- Pressures are **gauge** (Pa relative to ``atmospheric_pressure``): supply, tank, chamber pressures and the
  force ``F = A1*p1 - A2*p2`` (atmosphere acts on both sides). Vacuum (0 absolute) is ``p = -pa``. The
  entrained-air bulk modulus goes to 0 there, so a cavitating chamber stays above vacuum.
- The spool position ``x_v`` is normalised: +-1 = full opening (``spool_limit``). Positive ``x_v`` connects
  P -> A and B -> T (extends). The command is clamped to +-``spool_limit``; the metering openings saturate at
  +-``spool_limit`` too (the ports are fully open), the spool itself is a linear 2nd-order system.
- Chamber A is the bore side (area A1, volume V1 = V01 + A1*y), chamber B the rod side (A2 <= A1,
  V2 = V02 + A2*(S - y)); both volumes are floored at ``min_volume``.

Equations (state x_v, x_v' (1/s), p1, p2 (Pa))
---------------------------------------------
- Spool: x_v'' = w_v^2 (sat(x_cmd) - x_v) - 2 z_v w_v x_v',  w_v = 2 pi ``spool_frequency`` (Hz).
- Edge openings (U = underlap, e_l = leakage opening, x = sat(x_v)): o_PA = o_BT = max(x + U, 0) + e_l,
  o_AT = o_PB = max(U - x, 0) + e_l.
- Orifice: Q(o, dp) = K_v o dp / (dp^2 + p_cr^2)^(1/4), K_v = Q_N / sqrt(dp_N) (Q_N per edge at dp_N).
  Q_A = Q(o_PA, Ps - p1) - Q(o_AT, p1 - Pt); Q_B = Q(o_PB, Ps - p2) - Q(o_BT, p2 - Pt).
- Chambers, C_i = ``internal_leakage`` + ``bleed``:
  p1' = beta(p1)/V1 (Q_A - C_i (p1 - p2) - C_e p1 - A1 v);  p2' = beta(p2)/V2 (Q_B + C_i (p1 - p2) - C_e p2 + A2 v).
- beta(p) = E (1 + a pa/(pa + p)) / (1 + a pa E/(pa + p)^2)  (a = ``air_fraction`` at atmospheric pressure).
- Friction (Simscape): F_f = sqrt(2e)(F_brk - F_C) exp(-(v/v_st)^2) v/v_st + F_C tanh(v/v_co) + f v,
  v_st = sqrt(2) v_brk, v_co = v_brk/10.
- End stops: a spring-damper that only pushes, the damping ramped in over the first ``stop_transition`` (1 mm)
  of penetration so that the force is continuous at contact: retracted end (y < 0)
  F_stop = max(0, -K y - D_e v); extended end (y > S) F_stop = min(0, -K (y - S) - D_e v); 0 in between;
  D_e = D min(1, penetration/stop_transition).
- F = A1 p1 - A2 p2 - F_f(v) + F_stop(y, v).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from hydrosim.core.hydraulics.params import ValveCylinderParams


def orifice_flow(kv: float, opening: float, dp: float, p_cr: float) -> float:
    """Regularised turbulent orifice: Q = K_v o dp / (dp^2 + p_cr^2)^(1/4), m^3/s (odd, C^1 in dp).

    The fourth root is two square roots, not a power (docs/design.md, "The valve arithmetic")."""
    return kv * opening * dp / math.sqrt(math.sqrt(dp * dp + p_cr * p_cr))


def orifice_flow_slope(kv: float, opening: float, dp: float, p_cr: float) -> float:
    """dQ/d(dp) of :func:`orifice_flow`, m^3/(s Pa): K_v o (dp^2/2 + p_cr^2) / (dp^2 + p_cr^2)^(5/4) > 0."""
    r = dp * dp + p_cr * p_cr
    return kv * opening / math.sqrt(math.sqrt(r)) * (0.5 * dp * dp + p_cr * p_cr) / r


def orifice_flow_and_slope(kv: float, opening: float, dp: float, pcr2: float) -> tuple[float, float]:
    """:func:`orifice_flow` and :func:`orifice_flow_slope` together (one fourth root), pcr2 = p_cr^2."""
    r = dp * dp + pcr2
    c = kv * opening / math.sqrt(math.sqrt(r))
    return c * dp, c * (0.5 * dp * dp + pcr2) / r


def bulk_modulus(p: float, e: float, air: float, pa: float) -> float:
    """Effective bulk modulus of oil with entrained air at gauge pressure p, Pa.

    beta = E (1 + a pa/s) / (1 + a pa E/s^2), s = pa + p absolute: -> E at high pressure, ~ s (an ideal gas)
    at vacuum, 0 for s <= 0.
    """
    s = pa + p
    if s <= 0.0:
        return 0.0
    c1 = air * pa
    return e * s * (s + c1) / (s * s + c1 * e)


def edge_openings(x_v: float, underlap: float, leak: float, limit: float = 1.0) -> tuple[float, float, float, float]:
    """(o_PA, o_AT, o_PB, o_BT), normalised openings of the four metering edges; x_v is clamped to +-limit."""
    x = limit if x_v > limit else (-limit if x_v < -limit else x_v)
    op = max(x + underlap, 0.0) + leak
    om = max(underlap - x, 0.0) + leak
    return op, om, om, op


def valve_flows(params: ValveCylinderParams, x_v: float, p1: float, p2: float) -> tuple[float, float]:
    """Valve flows (Q_A, Q_B) into chambers A and B, m^3/s (leakages not included)."""
    return chamber_flows(params.valve_coefficient, params.transition_pressure, params.supply_pressure,
                        params.tank_pressure, params.underlap, params.leakage_opening, params.spool_limit,
                        x_v, p1, p2)


def chamber_flows(kv: float, pcr: float, ps: float, pt: float, underlap: float, leak: float, limit: float,
                 x_v: float, p1: float, p2: float) -> tuple[float, float]:
    o_pa, o_at, o_pb, o_bt = edge_openings(x_v, underlap, leak, limit)
    qa = orifice_flow(kv, o_pa, ps - p1, pcr) - orifice_flow(kv, o_at, p1 - pt, pcr)
    qb = orifice_flow(kv, o_pb, ps - p2, pcr) - orifice_flow(kv, o_bt, p2 - pt, pcr)
    return qa, qb


def chamber_volumes(params: ValveCylinderParams, y: float) -> tuple[float, float]:
    """(V1, V2), m^3, floored at ``min_volume``."""
    v1 = params.dead_volume_a + params.bore_area * y
    v2 = params.dead_volume_b + params.rod_side_area * (params.stroke - y)
    return max(v1, params.min_volume), max(v2, params.min_volume)


def friction_force(params: ValveCylinderParams, v: float) -> float:
    """Seal friction F_f(v), N, opposing v (Stribeck + Coulomb (tanh) + viscous, Simscape form)."""
    return friction_force_at(v, *friction_consts(params))


def friction_consts(params: ValveCylinderParams) -> tuple[float, float, float, float, float]:
    v_st = math.sqrt(2.0) * params.breakaway_velocity
    v_co = params.breakaway_velocity / 10.0
    amp = math.sqrt(2.0 * math.e) * (params.breakaway_friction - params.coulomb_friction)
    return amp, 1.0 / v_st, params.coulomb_friction, 1.0 / v_co, params.viscous_friction


def friction_force_at(v: float, amp: float, inv_vst: float, fc: float, inv_vco: float, fv: float) -> float:
    z = v * inv_vst
    return amp * math.exp(-z * z) * z + fc * math.tanh(v * inv_vco) + fv * v


def stop_force(params: ValveCylinderParams, y: float, v: float) -> float:
    """End-stop force, N: >= 0 at the retracted end (y < 0), <= 0 at the extended end (y > S), else 0.

    Spring K*penetration plus damping D*v, the damping ramped in linearly over the first ``stop_transition``
    of penetration (the force is continuous at contact), the sum clipped so that it only pushes.
    """
    return stop_force_at(y, v, params.stroke, params.stop_stiffness, params.stop_damping, params.stop_transition)


def stop_force_at(y: float, v: float, s: float, k: float, d: float, delta: float) -> float:
    if y < 0.0:
        if -y < delta:
            d *= -y / delta
        f = -k * y - d * v
        return f if f > 0.0 else 0.0
    if y > s:
        if y - s < delta:
            d *= (y - s) / delta
        f = -k * (y - s) - d * v
        return f if f < 0.0 else 0.0
    return 0.0


def cylinder_force(params: ValveCylinderParams, p1: float, p2: float, y: float, v: float) -> float:
    """F = A1 p1 - A2 p2 - F_f(v) + F_stop(y, v), N (positive extends)."""
    return (params.bore_area * p1 - params.rod_side_area * p2 - friction_force(params, v)
            + stop_force(params, y, v))


class ValveConsts(NamedTuple):
    kv: float
    pcr2: float
    ps: float
    pt: float
    u: float
    el: float
    lim: float
    ci: float
    ce: float
    a1: float
    a2: float
    v01: float
    v02s: float  # V02 + A2*S
    vmin: float
    pa: float
    e: float
    c1: float  # a*pa
    c2: float  # a*pa*E


def valve_consts(p: ValveCylinderParams) -> ValveConsts:
    return ValveConsts(
        p.valve_coefficient, p.transition_pressure ** 2, p.supply_pressure, p.tank_pressure, p.underlap,
        p.leakage_opening, p.spool_limit, p.cross_leakage, p.external_leakage, p.bore_area, p.rod_side_area,
        p.dead_volume_a, p.dead_volume_b + p.rod_side_area * p.stroke, p.min_volume, p.atmospheric_pressure,
        p.bulk_modulus, p.air_fraction * p.atmospheric_pressure,
        p.air_fraction * p.atmospheric_pressure * p.bulk_modulus,
    )


def net_flows(k: ValveConsts, x: float, p1: float, p2: float, v: float) -> tuple[float, float, float, float]:
    """Net flows into the chambers and their pressure conductances: (n1, n2, g1, g2).

    n1 = Q_A - C_i (p1 - p2) - C_e p1 - A1 v, n2 = Q_B + C_i (p1 - p2) - C_e p2 + A2 v (m^3/s);
    g1 = -dQ_A/dp1 + C_i + C_e, g2 = -dQ_B/dp2 + C_i + C_e (m^3/(s Pa)); dn1/dp2 = dn2/dp1 = C_i.
    The valve's part is the four edges of :func:`edge_openings` through :func:`orifice_flow_and_slope`, the
    one orifice law (:func:`chamber_flows` and the kernel's port flows use the same two functions).
    """
    kv, pcr2, ps, pt, u, el, lim, ci, ce, a1, a2, _, _, _, _, _, _, _ = k
    o_pa, o_at, o_pb, o_bt = edge_openings(x, u, el, lim)
    qa, ga = orifice_flow_and_slope(kv, o_pa, ps - p1, pcr2)  # chamber A: P -> A, less A -> T
    q, g = orifice_flow_and_slope(kv, o_at, p1 - pt, pcr2)
    qa -= q
    ga += g
    qb, gb = orifice_flow_and_slope(kv, o_pb, ps - p2, pcr2)  # chamber B: P -> B, less B -> T
    q, g = orifice_flow_and_slope(kv, o_bt, p2 - pt, pcr2)
    qb -= q
    gb += g
    leak = ci * (p1 - p2)
    return (qa - leak - ce * p1 - a1 * v, qb + leak - ce * p2 + a2 * v, ga + ci + ce, gb + ci + ce)


def rates_and_jacobian(k: ValveConsts, x: float, p1: float, p2: float, y: float, v: float):
    """Pressure rates (p1', p2') in Pa/s and their Jacobian d(p1', p2')/d(p1, p2), 1/s.

    The single implementation of the chamber equations; returns (f1, f2, j11, j12, j21, j22, b1, b2, d1, d2)
    with b = beta/V (Pa/m^3) and d = -beta/V * g (1/s), the flow-conductance part of the diagonal Jacobian.
    """
    n1, n2, g1, g2 = net_flows(k, x, p1, p2, v)
    ci, a1, v01, v02s, vmin, pa, e, c1, c2 = k.ci, k.a1, k.v01, k.v02s, k.vmin, k.pa, k.e, k.c1, k.c2
    a2 = k.a2
    v1 = v01 + a1 * y
    if v1 < vmin:
        v1 = vmin
    v2 = v02s - a2 * y
    if v2 < vmin:
        v2 = vmin
    # entrained-air bulk modulus and its slope; s = absolute pressure
    s = pa + p1
    if s > 0.0:
        den = 1.0 / (s * s + c2)
        b1 = e * s * (s + c1) * den / v1
        db1 = e * (c1 * c2 + 2.0 * c2 * s - c1 * s * s) * den * den / v1
    else:
        b1 = db1 = 0.0
    s = pa + p2
    if s > 0.0:
        den = 1.0 / (s * s + c2)
        b2 = e * s * (s + c1) * den / v2
        db2 = e * (c1 * c2 + 2.0 * c2 * s - c1 * s * s) * den * den / v2
    else:
        b2 = db2 = 0.0
    d1 = -b1 * g1
    d2 = -b2 * g2
    return b1 * n1, b2 * n2, db1 * n1 + d1, b1 * ci, b2 * ci, db2 * n2 + d2, b1, b2, d1, d2


def pressure_rates(params: ValveCylinderParams, x_v: float, p1: float, p2: float, y: float, v: float
                   ) -> tuple[float, float]:
    """Chamber pressure rates (p1', p2'), Pa/s, at spool x_v, pressures p1, p2 (Pa), piston y (m), v (m/s)."""
    f = rates_and_jacobian(valve_consts(params), x_v, p1, p2, y, v)
    return f[0], f[1]


def hydraulic_rhs(params: ValveCylinderParams, state, y: float, v: float, x_cmd: float,
                  _k: ValveConsts | None = None) -> tuple[float, float, float, float]:
    """Continuous-time right-hand side of the hydraulic state (x_v, x_v', p1, p2).

    Returns (x_v', x_v'', p1', p2'); x_cmd is clamped to +-spool_limit. For a reference integrator (the
    discrete :meth:`ValveCylinder.step` uses the same :func:`rates_and_jacobian`). ``_k`` caches the constants.
    """
    x, w, p1, p2 = state
    lim = params.spool_limit
    u = lim if x_cmd > lim else (-lim if x_cmd < -lim else x_cmd)
    wv = params.spool_omega
    f = rates_and_jacobian(_k if _k is not None else valve_consts(params), x, p1, p2, y, v)
    return w, wv * wv * (u - x) - 2.0 * params.spool_damping * wv * w, f[0], f[1]


def spool_transition(omega: float, zeta: float, h: float) -> tuple[float, float, float, float]:
    """exp(A h) for A = [[0, 1], [-w^2, -2 z w]] as (phi11, phi12, phi21, phi22): the exact spool step."""
    a, b, c, d = 0.0, 1.0, -omega * omega, -2.0 * zeta * omega
    mu = 0.5 * (a + d)
    disc = 0.25 * (a - d) ** 2 + b * c
    em = math.exp(mu * h)
    if disc < 0.0:
        wd = math.sqrt(-disc)
        co, si = math.cos(wd * h), math.sin(wd * h) / wd
    elif disc > 0.0:
        wd = math.sqrt(disc)
        co, si = math.cosh(wd * h), math.sinh(wd * h) / wd
    else:
        co, si = 1.0, h
    return (em * (co + si * (a - mu)), em * si * b, em * si * c, em * (co + si * (d - mu)))


def compressibility_potential(s: float, e: float, c1: float) -> float:
    """Psi(s) = integral ds / beta(s) (log-density, dimensionless) at absolute pressure s > 0, Pa.

    Psi = s/E - log1p(c1/s) - (c1/E) ln(s + c1), c1 = a*pa. With it the chamber equation reads
    Psi' = (net flow)/V, free of the steep beta(p) near vacuum; used by the discrete scheme there.
    """
    return s / e - math.log1p(c1 / s) - c1 / e * math.log(s + c1)


def psi_invert(target: float, s: float, e: float, c1: float, c2: float) -> float:
    """Absolute pressure s with Psi(s) = target: Newton in ln s from the guess s (> 0)."""
    sig = math.log(s)
    for _ in range(30):
        r = compressibility_potential(s, e, c1) - target
        # dPsi/dln s = s/beta(s) = (s^2 + c2) / (E (s + c1))
        step = r * e * (s + c1) / (s * s + c2)
        if step > 3.0:
            step = 3.0
        elif step < -3.0:
            step = -3.0
        sig -= step
        s = math.exp(sig)
        if abs(step) < 1e-12:
            break
    return s


def lambda_bound(p: ValveCylinderParams) -> float:
    """Upper bound of the stiff pressure eigenvalue magnitude, 1/s (E/V0 times the largest conductance)."""
    lim, u, el = p.spool_limit, p.underlap, p.leakage_opening
    # largest total opening of the two edges of one chamber over the spool range
    o_sum = max(max(lim + u, 0.0) + max(u - lim, 0.0), 2.0 * max(u, 0.0)) + 2.0 * el
    g = p.valve_coefficient * o_sum / math.sqrt(p.transition_pressure)
    v0 = min(p.dead_volume_a, p.dead_volume_b)
    return p.bulk_modulus / v0 * (g + p.cross_leakage + p.external_leakage)
