"""Lumped hydraulic components with the parameters of the common fluid-power libraries (pure math).

The valve-cylinder of :mod:`hydrosim.core.hydraulics.physics` is parameterised the way a robot's servo valve
is specified (rated flow per edge at a rated pressure drop, normalised spool). A model taken from another
simulator (Hopsan, docs/validation.md) specifies its parts differently; the components here take those
parameters as they are and add the parts the valve-cylinder does not have: a 4/3 valve with per-edge
geometry and overlaps, a fixed-displacement pump driven at a speed, a plain volume, a laminar and a turbulent
orifice, a direct-acting relief valve with a first-order poppet and cylinder chambers on a given piston motion. The
equations are in docs/validation.md ("The components"); each is a function of floats (or a small class
holding a parameter set), and :func:`ros2_step` advances any set of their rates one fixed step (linearly
implicit, for stiff pressures).

Conventions: pressures are whatever the caller uses (the Hopsan cases use absolute Pa, so a cavitation
floor is ``p_min = 0``); flows in m^3/s; a valve's port flow is positive out of the valve into that port's
line (P -> A positive at A); the orifice is hydrosim's regularised one
(:func:`hydrosim.core.hydraulics.physics.orifice_flow`), which is the pure square root law of the other
libraries when ``p_cr`` is 0 and finite-sloped within ``p_cr`` of a zero pressure drop.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hydrosim.core.hydraulics.params import ParamError
from hydrosim.core.hydraulics.physics import orifice_flow


def _need(ok: bool, name: str, what: str) -> None:
    if not ok:
        raise ParamError(name, what)


@dataclass(frozen=True)
class EdgeValve43:
    """A 4/3 spool valve given by its edge geometry (Hopsan's ``Hydraulic43Valve`` parameter set).

    Each metering edge is an annular slot of circumference ``f * pi * d`` opened by the spool travel past
    its overlap: opening (m) = max(+-x_v - x_edge, 0), + for P-A and B-T, - for P-B and A-T; a negative
    overlap is an underlap. Flow coefficient per metre of opening K = C_q f pi d sqrt(2/rho). The spool
    follows its command (clamped to +-``x_vmax``) as a 2nd-order system (``omega_h``, ``delta_h``).
    """

    c_q: float = 0.67
    rho: float = 890.0
    d: float = 0.01
    f_pa: float = 1.0
    f_pb: float = 1.0
    f_at: float = 1.0
    f_bt: float = 1.0
    x_pa: float = 0.0
    x_pb: float = 0.0
    x_at: float = 0.0
    x_bt: float = 0.0
    x_vmax: float = 0.01
    omega_h: float = 200.0
    delta_h: float = 1.0
    p_cr: float = 0.0

    def __post_init__(self):
        for name in ("c_q", "rho", "d", "x_vmax", "omega_h", "delta_h"):
            _need(math.isfinite(getattr(self, name)) and getattr(self, name) > 0, name, "a finite number > 0")
        for name in ("f_pa", "f_pb", "f_at", "f_bt"):
            _need(math.isfinite(getattr(self, name)) and getattr(self, name) >= 0, name, "a finite number >= 0")
        for name in ("x_pa", "x_pb", "x_at", "x_bt"):
            _need(math.isfinite(getattr(self, name)) and abs(getattr(self, name)) < self.x_vmax, name,
                  "a finite overlap (m) smaller in size than x_vmax")
        _need(math.isfinite(self.p_cr) and self.p_cr >= 0, "p_cr", "a finite pressure >= 0 (Pa)")

    def coefficient(self, f: float) -> float:
        """Flow coefficient of one edge per metre of opening, m^2/s per sqrt(Pa): C_q f pi d sqrt(2/rho)."""
        return self.c_q * f * math.pi * self.d * math.sqrt(2.0 / self.rho)

    def spool_rates(self, x: float, xd: float, command: float) -> tuple[float, float]:
        """(x', x'') of the spool: x'' = w^2 (sat(u) - x) - 2 delta w x', u clamped to +-x_vmax."""
        u = min(max(command, -self.x_vmax), self.x_vmax)
        w = self.omega_h
        return xd, w * w * (u - x) - 2.0 * self.delta_h * w * xd

    def flows(self, x_v: float, p_p: float, p_t: float, p_a: float, p_b: float) -> tuple[float, float, float, float]:
        """(Q_P, Q_T, Q_A, Q_B) at spool position ``x_v`` (m): drawn from P, delivered to T, out of A and B."""
        x = min(max(x_v, -self.x_vmax), self.x_vmax)
        q_pa = edge_flow(self.coefficient(self.f_pa), x - self.x_pa, p_p - p_a, self.p_cr)
        q_pb = edge_flow(self.coefficient(self.f_pb), -x - self.x_pb, p_p - p_b, self.p_cr)
        q_at = edge_flow(self.coefficient(self.f_at), -x - self.x_at, p_a - p_t, self.p_cr)
        q_bt = edge_flow(self.coefficient(self.f_bt), x - self.x_bt, p_b - p_t, self.p_cr)
        return q_pa + q_pb, q_at + q_bt, q_pa - q_at, q_pb - q_bt


def edge_flow(k: float, travel: float, dp: float, p_cr: float) -> float:
    """One metering edge: :func:`~hydrosim.core.hydraulics.physics.orifice_flow` through the opening
    max(travel, 0); 0 when closed or, for the pure square-root law (p_cr = 0), at dp = 0."""
    if travel <= 0.0 or (dp == 0.0 and p_cr == 0.0):
        return 0.0
    return orifice_flow(k, travel, dp, p_cr)


@dataclass(frozen=True)
class FixedPump:
    """A fixed-displacement pump driven at a speed (Hopsan's ``HydraulicFixedDisplacementPump``).

    Q_out = D n / (2 pi) - C_lp (p_out - p_in): ``displacement`` D (m^3/rev), speed n (rad/s, may be
    negative: the pump then draws from its outlet), leakage ``leakage`` C_lp (m^3/(s Pa)) from outlet to inlet.
    """

    displacement: float
    leakage: float = 0.0

    def __post_init__(self):
        _need(math.isfinite(self.displacement) and self.displacement > 0, "displacement", "a volume > 0 (m^3/rev)")
        _need(math.isfinite(self.leakage) and self.leakage >= 0, "leakage", "a coefficient >= 0 (m^3/(s Pa))")

    def flow(self, speed: float, p_in: float, p_out: float) -> float:
        """Flow out of the outlet (into the inlet's line it is the same flow drawn), m^3/s."""
        return self.displacement * speed / (2.0 * math.pi) - self.leakage * (p_out - p_in)

    def flow_cavitating(self, speed: float, p_in: float, p_out: float, feed_in: float, feed_out: float,
                        p_min: float) -> float:
        """:meth:`flow` where a port at or below ``p_min`` (cavitating) gives the pump no more oil than flows
        into that port from elsewhere (``feed_in``/``feed_out``, m^3/s): the rest of the stroke fills with
        vapour. Positive flow draws from the inlet, negative (reversed speed) from the outlet."""
        q = self.flow(speed, p_in, p_out)
        if q > 0.0 and p_in <= p_min:
            q = min(q, max(feed_in, 0.0))
        elif q < 0.0 and p_out <= p_min:
            q = max(q, -max(feed_out, 0.0))
        return q


def laminar_flow(kc: float, p_1: float, p_2: float) -> float:
    """A laminar orifice (Hopsan's ``HydraulicLaminarOrifice``): Q = K_c (p_1 - p_2) from 1 to 2, m^3/s."""
    return kc * (p_1 - p_2)


def turbulent_flow(c_q: float, rho: float, area: float, p_1: float, p_2: float, p_cr: float = 0.0) -> float:
    """A turbulent orifice (Hopsan's ``HydraulicTurbulentOrifice``): Q = C_q A sqrt(2 (p_1 - p_2)/rho) from 1
    to 2 (odd in the pressure drop; regularised within ``p_cr``), m^3/s."""
    return edge_flow(c_q * math.sqrt(2.0 / rho), area, p_1 - p_2, p_cr)


def volume_rate(bulk: float, volume: float, inflow: float, p: float, p_min: float | None = None) -> float:
    """dp/dt of a plain volume: beta / V * (sum of the flows in), held at ``p_min`` (cavitation) while the
    net flow would take it lower (the flows out of a cavitating volume are then vapour, not oil)."""
    if p_min is not None and p <= p_min and inflow < 0.0:
        return 0.0
    return bulk / volume * inflow


@dataclass(frozen=True)
class ReliefValve:
    """A direct-acting relief valve (Hopsan's ``HydraulicPressureReliefValve`` parameters).

    The opening is a flow coefficient x (m^3/s per sqrt(Pa)), Q = x sqrt(p_1 - p_2) (regularised within
    ``p_cr``). Its static value rises with the pressure above the cracking pressure p_max against a spring
    and a flow-force stiffness: x_s = (p_1 - p_max) / (C_s + (p_1 - p_2) C_f), C_s = sqrt(p_nom)/k_cs,
    C_f = 1/(k_cf sqrt(p_nom)), clamped to [0, q_nom/sqrt(p_nom)]; the poppet follows x_s in first order
    with time constant ``tau``: x' = (x_s - x)/tau. p_nom = 7 MPa is fixed, as in Hopsan.
    """

    p_max: float
    tau: float = 1e-3
    k_cs: float = 1e-8
    k_cf: float = 1e-8
    q_nom: float = 0.01
    p_nom: float = 7e6
    p_cr: float = 0.0

    def __post_init__(self):
        for name in ("p_max", "tau", "k_cs", "k_cf", "q_nom", "p_nom"):
            _need(math.isfinite(getattr(self, name)) and getattr(self, name) > 0, name, "a finite number > 0")
        _need(math.isfinite(self.p_cr) and self.p_cr >= 0, "p_cr", "a finite pressure >= 0 (Pa)")

    @property
    def x_max(self) -> float:
        return self.q_nom / math.sqrt(self.p_nom)

    def target(self, p_1: float, p_2: float) -> float:
        """The static opening x_s at inlet/outlet pressures p_1, p_2."""
        c_s = math.sqrt(self.p_nom) / self.k_cs
        c_f = 1.0 / (self.k_cf * math.sqrt(self.p_nom))
        x_s = (p_1 - self.p_max) / (c_s + max(p_1 - p_2, 0.0) * c_f)
        return min(max(x_s, 0.0), self.x_max)

    def opening_rate(self, x: float, p_1: float, p_2: float) -> float:
        return (self.target(p_1, p_2) - x) / self.tau

    def flow(self, x: float, p_1: float, p_2: float) -> float:
        return edge_flow(1.0, x, p_1 - p_2, self.p_cr)


@dataclass(frozen=True)
class Chambers:
    """The two chambers of a double-acting cylinder (Hopsan's ``HydraulicCylinderC`` parameter set).

    Piston extension y (0 .. ``stroke``), velocity v; V_1 = V_01 + A_1 y, V_2 = V_02 + A_2 (S - y);
    p_1' = beta/V_1 (Q_A - A_1 v - C_l (p_1 - p_2)), p_2' = beta/V_2 (Q_B + A_2 v + C_l (p_1 - p_2));
    force on the piston F = A_1 p_1 - A_2 p_2 - B_p v (positive extends).
    """

    a_1: float
    a_2: float
    stroke: float
    v_01: float
    v_02: float
    bulk: float = 1e9
    b_p: float = 0.0
    c_leak: float = 0.0

    def __post_init__(self):
        for name in ("a_1", "a_2", "stroke", "v_01", "v_02", "bulk"):
            _need(math.isfinite(getattr(self, name)) and getattr(self, name) > 0, name, "a finite number > 0")
        for name in ("b_p", "c_leak"):
            _need(math.isfinite(getattr(self, name)) and getattr(self, name) >= 0, name, "a finite number >= 0")

    def rates(self, p_1: float, p_2: float, q_a: float, q_b: float, y: float, v: float,
              p_min: float | None = None) -> tuple[float, float]:
        """(p_1', p_2'); a chamber at ``p_min`` (cavitating) is held there as :func:`volume_rate` holds a volume."""
        v_1 = self.v_01 + self.a_1 * y
        v_2 = self.v_02 + self.a_2 * (self.stroke - y)
        leak = self.c_leak * (p_1 - p_2)
        return (volume_rate(self.bulk, v_1, q_a - self.a_1 * v - leak, p_1, p_min),
                volume_rate(self.bulk, v_2, q_b + self.a_2 * v + leak, p_2, p_min))

    def force(self, p_1: float, p_2: float, v: float) -> float:
        return self.a_1 * p_1 - self.a_2 * p_2 - self.b_p * v


def fd_jacobian(rhs: Callable[[np.ndarray], np.ndarray], y: np.ndarray, f0: np.ndarray | None = None) -> np.ndarray:
    """Forward-difference Jacobian of ``rhs`` at y (relative perturbation 1e-7, at least 1e-13)."""
    f0 = rhs(y) if f0 is None else f0
    jac = np.empty((y.size, y.size))
    for j in range(y.size):
        dy = 1e-7 * max(abs(y[j]), 1e-6)
        yp = y.copy()
        yp[j] += dy
        jac[:, j] = (rhs(yp) - f0) / dy
    return jac


def solve(m: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x with m x = b, for the integrators' small systems (a few states): Gaussian elimination with partial
    pivoting in Python floats, the algorithm of LAPACK's ``gesv`` without its BLAS. ``np.linalg.solve`` goes
    through OpenBLAS, which picks its kernels by CPU (others on a CPU with AVX-512): a validation case gave
    other bits there, 1e-6 apart in its worst error after a run's amplification (docs/design.md, "The same
    bits on every machine"); this gives the same bits on every machine. A singular ``m`` raises numpy's
    ``LinAlgError``, as ``np.linalg.solve`` does."""
    n = len(b)
    rows = [[*r, v] for r, v in zip(np.asarray(m, dtype=float).tolist(), np.asarray(b, dtype=float).tolist(),
                                     strict=True)]
    for c in range(n):
        p = max(range(c, n), key=lambda r: abs(rows[r][c]))  # the first largest pivot, as LAPACK's idamax
        if rows[p][c] == 0.0:
            raise np.linalg.LinAlgError("Singular matrix")
        rows[c], rows[p] = rows[p], rows[c]
        top = rows[c]
        for r in range(c + 1, n):
            row = rows[r]
            f = row[c] / top[c]
            for k in range(c, n + 1):
                row[k] -= f * top[k]
    x = [0.0] * n
    for r in range(n - 1, -1, -1):
        acc = rows[r][n]
        for k in range(r + 1, n):
            acc -= rows[r][k] * x[k]
        x[r] = acc / rows[r][r]
    return np.array(x)


def ros2_step(rhs: Callable[[np.ndarray], np.ndarray], y: np.ndarray, h: float,
              jac: np.ndarray | None = None) -> np.ndarray:
    """One step of the 2-stage Rosenbrock method ROS2 (Verwer et al. 1999; L-stable, 2nd order) for
    y' = rhs(y), with a finite-difference Jacobian: (I - g h J) k_1 = f(y), (I - g h J) k_2 = f(y + h k_1)
    - 2 k_1, y+ = y + h (3 k_1 + k_2)/2, g = 1 + 1/sqrt(2). ``jac`` (optional) replaces the
    finite-difference Jacobian: ROS2 keeps its 2nd order with any approximation of it (a W-method), so a
    caller may reuse one over several steps. docs/validation.md ("Integration")."""
    f0 = rhs(y)
    if jac is None:
        jac = fd_jacobian(rhs, y, f0)
    g = 1.0 + 1.0 / math.sqrt(2.0)
    m = np.eye(y.size) - g * h * jac
    k1 = solve(m, f0)
    k2 = solve(m, rhs(y + h * k1) - 2.0 * k1)
    return y + h * (1.5 * k1 + 0.5 * k2)


def ros2_step_floor(f, y: np.ndarray, h: float, floor=None, jac: np.ndarray | None = None,
                    _depth: int = 0) -> np.ndarray:
    """:func:`ros2_step` where a state may not go below its ``floor`` (a cavitating volume): a step that
    would cross it is split where the state reaches it (found by regula falsi), so that the state lands on
    its floor instead of being clamped there (a clamp would create oil); a state held on its floor (rate 0
    there) has its Jacobian row zeroed, so that the implicit solve keeps it there exactly. A step is split
    at most four times (then clamped).
    docs/validation.md ("Integration")."""
    if floor is not None:
        floor = np.broadcast_to(np.asarray(floor, float), y.shape)
        on = y <= floor
        if on.any():  # a state held on its floor stays there: its row of the Jacobian is its (zero) rate's
            f0 = f(y)
            held = on & (f0 == 0.0)
            if held.any():
                jac = (fd_jacobian(f, y, f0) if jac is None else jac).copy()
                jac[held, :] = 0.0
    out = ros2_step(f, y, h, jac)
    if floor is None or np.all(out >= floor):
        return out
    below = (out < floor) & (y > floor)
    if not below.any() or _depth >= 4:  # already on the floor: stays there (its rate is 0 while cavitating)
        return np.maximum(out, floor)
    i = int(np.flatnonzero(below)[np.argmin((y[below] - floor[below]) / (y[below] - out[below]))])
    lo, g_lo, hi, g_hi = 0.0, y[i] - floor[i], 1.0, out[i] - floor[i]
    for _ in range(40):  # regula falsi (Illinois) on the fraction of the step that lands on the floor
        s = (lo * g_hi - hi * g_lo) / (g_hi - g_lo)
        g = ros2_step(f, y, s * h)[i] - floor[i]
        if abs(g) <= 1e-9 * (abs(y[i]) + 1.0):
            break
        if g > 0:
            lo, g_lo, g_hi = s, g, g_hi * 0.5
        else:
            hi, g_hi, g_lo = s, g, g_lo * 0.5
    mid = np.maximum(ros2_step(f, y, s * h), floor)
    mid[i] = floor[i]  # landed (to the root's tolerance): on the floor from here
    return ros2_step_floor(f, mid, (1.0 - s) * h, floor, _depth=_depth + 1)
