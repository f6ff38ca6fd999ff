"""Transmission-line (TLM) components: the fixed-step discretisation of Hopsan's C- and Q-type components.

A TLM model splits a circuit at its capacitances. A C-type component (a volume, a cylinder's chambers, a
line, a spring) holds, at each of its ports, a wave variable c and a characteristic impedance Z_c; the
pressure there is p = c + Z_c q for the flow q into it. A Q-type component (an orifice, a valve, a pump, a
mass) reads (c, Z_c) of the ports around it and solves its own equation for the flows; the two never
compute in the same instant, so a step is: every C component from the flows of the step before, then every
Q component from the new waves. The waves travel one step (``dt``) through a C component, so a volume
V with bulk modulus beta behaves as a short line of delay dt: Z_c = n beta dt / (2 V (1 - alpha)) for n
ports, and ``alpha`` (0 <= alpha < 1) low-pass filters the waves (numerical damping). The equations are in
docs/validation.md ("TLM components"); they follow the open-source (Apache-2.0) component library of Hopsan
(Linkoping University), from which the variable names are taken.

Conventions: a node's flow q is positive out of the Q component into the C component; pressures absolute
(Pa); a pressure below 0 is cavitation (the Q component then solves against c = 0, Z_c = 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from hydrosim.core.hydraulics.lumped import EdgeValve43, FixedPump, ReliefValve
from hydrosim.core.hydraulics.params import ParamError


def _need(ok: bool, name: str, what: str) -> None:
    if not ok:
        raise ParamError(name, what)


@dataclass
class Port:
    """One node between a C and a Q component: pressure p, flow q (into the C side), wave c, impedance zc."""

    p: float = 1e5
    q: float = 0.0
    c: float = 1e5
    zc: float = 0.0


def orifice_flow_tlm(k: float, c_1: float, c_2: float, zc_1: float, zc_2: float) -> float:
    """Flow from port 1 to port 2 through a turbulent orifice Q = k sqrt(p_1 - p_2) (odd in the drop)
    between two TLM ports, p_i = c_i -+ zc_i Q solved exactly: Q = k (sqrt(dc + (Z k/2)^2) - Z k/2),
    Z = zc_1 + zc_2, dc = c_1 - c_2 (and its mirror for dc < 0)."""
    z = zc_1 + zc_2
    half = 0.5 * z * k
    if c_1 > c_2:
        return k * (math.sqrt(c_1 - c_2 + half * half) - half)
    return k * (half - math.sqrt(c_2 - c_1 + half * half))


class Tustin1:
    """y/u = (n_0 + n_1 s)/(d_0 + d_1 s) by the bilinear transform at step dt, output clamped to [lo, hi]."""

    def __init__(self, dt: float, num, den, u0: float = 0.0, y0: float = 0.0, lo=-math.inf, hi=math.inf):
        self.dt, self.lo, self.hi = dt, lo, hi
        self.u, self.y = u0, min(max(y0, lo), hi)
        self.set(num, den)

    def set(self, num, den) -> None:
        dt = self.dt
        self.cu = (num[0] * dt - 2.0 * num[1], num[0] * dt + 2.0 * num[1])
        self.cy = (den[0] * dt - 2.0 * den[1], den[0] * dt + 2.0 * den[1])

    def update(self, u: float) -> float:
        y = (self.cu[1] * u + self.cu[0] * self.u - self.cy[0] * self.y) / self.cy[1]
        self.y, self.u = min(max(y, self.lo), self.hi), u
        return self.y


class Tustin2:
    """y/u = (n_0 + n_1 s + n_2 s^2)/(d_0 + d_1 s + d_2 s^2) by the bilinear transform at step dt, output
    clamped to [lo, hi]; ``dy0`` is the output's start slope."""

    def __init__(self, dt: float, num, den, u0: float = 0.0, y0: float = 0.0, lo=-math.inf, hi=math.inf,
                 dy0: float = 0.0):
        self.dt, self.lo, self.hi = dt, lo, hi
        self.u1 = self.u2 = u0
        self.y1 = min(max(y0, lo), hi)
        self.y2 = self.y1 - dy0 * dt
        self.saturated = False
        self.cu = self._coefficients(num)
        self.cy = self._coefficients(den)

    def _coefficients(self, a):
        t = self.dt
        return (a[0] * t * t + 2.0 * a[1] * t + 4.0 * a[2], 2.0 * a[0] * t * t - 8.0 * a[2],
                a[0] * t * t - 2.0 * a[1] * t + 4.0 * a[2])

    def set_den(self, den) -> None:
        self.cy = self._coefficients(den)

    def reset(self, u: float, y: float) -> None:
        self.u1 = self.u2 = u
        self.y1 = self.y2 = y

    def update(self, u: float) -> float:
        cu, cy = self.cu, self.cy
        y = (cu[0] * u + cu[1] * self.u1 + cu[2] * self.u2 - cy[1] * self.y1 - cy[2] * self.y2) / cy[0]
        self.saturated = not self.lo < y < self.hi
        y = min(max(y, self.lo), self.hi)
        self.u2, self.u1, self.y2, self.y1 = self.u1, u, self.y1, y
        return y

    def state(self) -> tuple:
        return self.u1, self.u2, self.y1, self.y2

    def restore(self, state: tuple) -> None:
        self.u1, self.u2, self.y1, self.y2 = state


# ------------------------------------------------------------------------------------------- C components
@dataclass
class TLMVolume:
    """A volume with n ports (Hopsan's ``HydraulicVolumeMultiPort``): every port's wave is reflected
    through the common pressure, c_i <- alpha c_i + (1 - alpha) (2 p_mean - c_i - 2 Z_c q_i),
    p_mean = mean(c_i + 2 Z_c q_i), Z_c = n beta dt / (2 V (1 - alpha))."""

    volume: float
    bulk: float
    dt: float
    ports: list[Port]
    alpha: float = 0.0

    def __post_init__(self):
        for name in ("volume", "bulk", "dt"):
            _need(math.isfinite(getattr(self, name)) and getattr(self, name) > 0, name, "a finite number > 0")
        _need(0.0 <= self.alpha < 1.0, "alpha", "a number in [0, 1)")
        _need(len(self.ports) >= 1, "ports", "at least one port")
        zc = self.zc
        p_tot = sum(pt.p + zc * pt.q for pt in self.ports) / len(self.ports)
        for pt in self.ports:
            pt.c, pt.zc = 2.0 * p_tot - pt.p - zc * pt.q, zc

    @property
    def zc(self) -> float:
        return len(self.ports) * self.bulk / (2.0 * self.volume) * self.dt / (1.0 - self.alpha)

    def step(self) -> None:
        zc, a = self.zc, self.alpha
        p_mean = sum(pt.c + 2.0 * zc * pt.q for pt in self.ports) / len(self.ports)
        new = [a * pt.c + (1.0 - a) * (2.0 * p_mean - pt.c - 2.0 * zc * pt.q) for pt in self.ports]
        for pt, c in zip(self.ports, new, strict=True):
            pt.c, pt.zc = c, zc


@dataclass
class MechPort:
    """A mechanical node: force f, position x, velocity v, wave c (N), impedance zx (N s/m), equivalent mass."""

    f: float = 0.0
    x: float = 0.0
    v: float = 0.0
    c: float = 0.0
    zx: float = 0.0
    me: float = 1.0


@dataclass
class TLMCylinder:
    """The chambers of a double-acting cylinder as TLM volumes (Hopsan's ``HydraulicCylinderC``): each
    chamber a volume with its hydraulic port, an internal port at the piston (flow A v) and one for the
    leakage (none here: c_leak = 0 only); the rod port ``rod`` gets the force wave c_3 = A_1 c_i1 - A_2 c_i2
    and impedance Z_x = A_1^2 Z_c1 + A_2^2 Z_c2 + B_p. Rod position x_3 is Hopsan's: V_1 = V_01 - A_1 x_3,
    V_2 = V_02 + A_2 (s_l + x_3) (x_3 = -extension). The end stops are not modelled (the load keeps the
    piston inside the stroke). alpha = 0.1 as in Hopsan."""

    a_1: float
    a_2: float
    stroke: float
    v_01: float
    v_02: float
    bulk: float
    dt: float
    port_1: Port
    port_2: Port
    rod: MechPort
    b_p: float = 0.0
    alpha: float = 0.1
    _ci: list = field(default_factory=list, repr=False)
    _cl: list = field(default_factory=list, repr=False)

    def __post_init__(self):
        for name in ("a_1", "a_2", "stroke", "v_01", "v_02", "bulk", "dt"):
            _need(math.isfinite(getattr(self, name)) and getattr(self, name) > 0, name, "a finite number > 0")
        _need(0.0 <= self.alpha < 1.0, "alpha", "a number in [0, 1)")
        zc_1, zc_2 = self._impedances(1.0)
        v = self.rod.v
        self._ci = [self.port_1.p + zc_1 * v * self.a_1, self.port_2.p - zc_2 * v * self.a_2]
        self._cl = [self.port_1.p, self.port_2.p]
        for pt, zc in ((self.port_1, zc_1), (self.port_2, zc_2)):
            pt.c, pt.zc = pt.p + zc * pt.q, zc
        self.rod.c = self.a_1 * self._ci[0] - self.a_2 * self._ci[1]
        self.rod.zx = self.a_1 ** 2 * zc_1 + self.a_2 ** 2 * zc_2 + self.b_p

    def _impedances(self, me: float) -> tuple[float, float]:
        x = self.rod.x
        v_1 = self.v_01 - self.a_1 * x
        v_2 = self.v_02 + self.a_2 * (self.stroke + x)
        v_1 = max(v_1, self.bulk * self.dt ** 2 * self.a_1 ** 2 / (0.1 * me))
        v_2 = max(v_2, self.bulk * self.dt ** 2 * self.a_2 ** 2 / (0.1 * me))
        k = 3.0 / 2.0 * self.bulk * self.dt / (1.0 - self.alpha)  # 3 ports: hydraulic, piston, leakage
        return k / v_1, k / v_2

    def step(self) -> None:
        a = self.alpha
        zc_1, zc_2 = self._impedances(self.rod.me if self.rod.me > 0 else 1.0)
        flows_in = (self.rod.v * self.a_1, -self.rod.v * self.a_2)
        cav = []
        for k, (pt, zc, qi) in enumerate(((self.port_1, zc_1, flows_in[0]), (self.port_2, zc_2, flows_in[1]))):
            ci, cl = self._ci[k], self._cl[k]
            mean = ((ci + 2.0 * zc * qi) + cl + (pt.c + 2.0 * zc * pt.q)) / 3.0
            self._ci[k] = a * ci + (1.0 - a) * (2.0 * mean - ci - 2.0 * zc * qi)
            self._cl[k] = a * cl + (1.0 - a) * (2.0 * mean - cl)
            pt.c = a * pt.c + (1.0 - a) * (2.0 * mean - pt.c - 2.0 * zc * pt.q)
            pt.zc = zc
            cav.append(pt.p == 0.0)
        ci_1, zm_1 = (max(self._ci[0], 0.0), 0.0) if cav[0] else (self._ci[0], zc_1)
        ci_2, zm_2 = (max(self._ci[1], 0.0), 0.0) if cav[1] else (self._ci[1], zc_2)
        self.rod.c = self.a_1 * ci_1 - self.a_2 * ci_2
        self.rod.zx = self.a_1 ** 2 * zm_1 + self.a_2 ** 2 * zm_2 + self.b_p


@dataclass
class TLMSpring:
    """A linear spring k between two mechanical ports as a TLM element (Hopsan's
    ``MechanicTranslationalSpring``): Z_c = k dt/(1 - alpha), each end's wave is the other end's of the step
    before plus 2 Z_c times that end's velocity."""

    k: float
    dt: float
    end_1: MechPort
    end_2: MechPort
    alpha: float = 0.0

    def __post_init__(self):
        _need(math.isfinite(self.k) and self.k > 0, "k", "a stiffness > 0 (N/m)")
        zc = self.k * self.dt / (1.0 - self.alpha)
        self.end_1.c, self.end_2.c = self.end_2.f + zc * self.end_2.v, self.end_1.f + zc * self.end_1.v
        self.end_1.zx = self.end_2.zx = zc

    def step(self) -> None:
        zc, a = self.k * self.dt / (1.0 - self.alpha), self.alpha
        c_1 = (self.end_2.c + 2.0 * zc * self.end_2.v) * (1.0 - a) + self.end_1.c * a
        c_2 = (self.end_1.c + 2.0 * zc * self.end_1.v) * (1.0 - a) + self.end_2.c * a
        self.end_1.c, self.end_2.c = c_1, c_2
        self.end_1.zx = self.end_2.zx = zc


# ------------------------------------------------------------------------------------------- Q components
@dataclass
class TLMMass:
    """A mass between two mechanical ports (Hopsan's ``MechanicTranslationalMass``): m x'' = c_1 - c_2 -
    (B + Z_x1 + Z_x2) x' - k x (x = position of port 2, port 1 moves opposite), by the bilinear transform of
    its position and velocity transfer functions; the position held in [x_min, x_max] (velocity 0 there)."""

    mass: float
    dt: float
    end_1: MechPort
    end_2: MechPort
    b: float = 0.0
    k: float = 0.0
    x_min: float = -math.inf
    x_max: float = math.inf

    def __post_init__(self):
        _need(math.isfinite(self.mass) and self.mass > 0, "mass", "a mass > 0 (kg)")
        self._length = self.end_1.x + self.end_2.x
        u0 = self.end_1.f - self.end_2.f
        self._x = Tustin2(self.dt, (1.0, 0.0, 0.0), (self.k, self.b, self.mass), u0, self.end_2.x, dy0=self.end_2.v)
        self._v = Tustin1(self.dt, (1.0, 0.0), (self.b, self.mass), u0 - self.k * self.end_2.x, self.end_2.v)
        self.end_1.me = self.end_2.me = self.mass

    def step(self) -> None:
        e1, e2 = self.end_1, self.end_2
        damping = self.b + e1.zx + e2.zx
        self._x.set_den((self.k, damping, self.mass))
        self._v.set((1.0, 0.0), (damping, self.mass))
        u = e1.c - e2.c
        x = self._x.update(u)
        v = self._v.update(u - self.k * x)
        if x < self.x_min or x > self.x_max:
            x, v = min(max(x, self.x_min), self.x_max), 0.0
            self._x.reset(u, x)
            self._v.u, self._v.y = u, 0.0
        e2.x, e2.v = x, v
        e1.x, e1.v = -x + self._length, -v
        e1.f, e2.f = e1.c + e1.zx * e1.v, e2.c + e2.zx * e2.v


@dataclass
class TLMPistonQ:
    """A cylinder as a Q-type component (Hopsan's ``HydraulicCylinderQ``): the piston with its load mass
    m_l between the wave variables of the two chamber ports and the rod's,
    m x'' = (A_1 c_1 - A_2 c_2) - c_3 - (B_p + B_l + A_1^2 Z_1 + A_2^2 Z_2 + Z_3) x' - k_l x, by the bilinear
    transform of its position (held in [0, s_l], velocity 0 there) and velocity; chamber flows
    q_1 = -A_1 v, q_2 = A_2 v (out of the piston into the ports). The chambers themselves are the C
    components at its ports; a port whose pressure comes out below 0 is solved again against c = 0, Z_c = 0."""

    a_1: float
    a_2: float
    stroke: float
    mass: float
    dt: float
    port_1: Port
    port_2: Port
    rod: MechPort
    b_p: float = 0.0
    b_l: float = 0.0
    k_l: float = 0.0

    def __post_init__(self):
        for name in ("a_1", "a_2", "stroke", "mass", "dt"):
            _need(math.isfinite(getattr(self, name)) and getattr(self, name) > 0, name, "a finite number > 0")
        b = self.b_l + self.b_p
        self._x = Tustin2(self.dt, (1.0, 0.0, 0.0), (self.k_l, b, self.mass), 0.0, self.rod.x, 0.0, self.stroke)
        self._v = Tustin1(self.dt, (1.0, 0.0), (b, self.mass), 0.0, self.rod.v)
        self.rod.me = self.mass

    def step(self) -> None:
        c1, z1, c2, z2 = self.port_1.c, self.port_1.zc, self.port_2.c, self.port_2.zc
        c3, z3 = self.rod.c, self.rod.zx
        cav = [False, False]
        saved = (self._x.state(), (self._v.u, self._v.y))
        while True:
            force = self.a_1 * c1 - self.a_2 * c2
            damping = self.b_l + self.b_p + self.a_1 ** 2 * z1 + self.a_2 ** 2 * z2 + z3
            self._x.set_den((self.k_l, damping, self.mass))
            x = self._x.update(force - c3)
            if self._x.saturated:
                self._v.u, self._v.y, v = 0.0, 0.0, 0.0
            else:
                self._v.set((1.0, 0.0), (damping, self.mass))
                v = self._v.update(force - c3 - self.k_l * x)
            q1, q2 = -self.a_1 * v, self.a_2 * v
            p1, p2 = c1 + z1 * q1, c2 + z2 * q2
            again = False
            if p1 < 0.0:
                p1, c1, z1 = 0.0, 0.0, 0.0
                again, cav[0] = not cav[0], True
            if p2 < 0.0:
                p2, c2, z2 = 0.0, 0.0, 0.0
                again, cav[1] = again or not cav[1], True
            if not again:
                break
            self._x.restore(saved[0])
            self._v.u, self._v.y = saved[1]
        self.port_1.p, self.port_1.q, self.port_2.p, self.port_2.q = p1, q1, p2, q2
        self.rod.x, self.rod.v, self.rod.f = x, v, c3 + z3 * v


def valve43_tlm(valve: EdgeValve43, x_v: float, pp: Port, pt: Port, pa: Port, pb: Port) -> None:
    """The 4/3 valve's metering edges (:class:`~hydrosim.core.hydraulics.lumped.EdgeValve43`) between TLM
    ports at spool position ``x_v``: each open edge's flow by :func:`orifice_flow_tlm`; a port whose
    pressure comes out below 0 is solved again against c = 0, Z_c = 0 (cavitation). Writes p and q of the
    four ports (q out of the valve)."""
    x = min(max(x_v, -valve.x_vmax), valve.x_vmax)
    k = valve.coefficient
    ks = (k(valve.f_pa) * max(x - valve.x_pa, 0.0), k(valve.f_pb) * max(-x - valve.x_pb, 0.0),
          k(valve.f_at) * max(-x - valve.x_at, 0.0), k(valve.f_bt) * max(x - valve.x_bt, 0.0))
    cz = {"p": [pp.c, pp.zc], "t": [pt.c, pt.zc], "a": [pa.c, pa.zc], "b": [pb.c, pb.zc]}

    def solve():
        q_pa = orifice_flow_tlm(ks[0], cz["p"][0], cz["a"][0], cz["p"][1], cz["a"][1])
        q_pb = orifice_flow_tlm(ks[1], cz["p"][0], cz["b"][0], cz["p"][1], cz["b"][1])
        q_at = orifice_flow_tlm(ks[2], cz["a"][0], cz["t"][0], cz["a"][1], cz["t"][1])
        q_bt = orifice_flow_tlm(ks[3], cz["b"][0], cz["t"][0], cz["b"][1], cz["t"][1])
        return {"p": -q_pa - q_pb, "a": q_pa - q_at, "b": q_pb - q_bt, "t": q_at + q_bt}

    q = solve()
    cav = False
    for key in "abpt":
        if cz[key][0] + q[key] * cz[key][1] < 0.0:
            cz[key] = [0.0, 0.0]
            cav = True
    if cav:
        q = solve()
    for key, port in (("p", pp), ("t", pt), ("a", pa), ("b", pb)):
        port.q = q[key]
        port.p = cz[key][0] + q[key] * cz[key][1]


def pump_tlm(pump: FixedPump, speed: float, inlet: Port, outlet: Port) -> None:
    """The fixed pump between TLM ports: q = (D n/2pi + C_lp (c_in - c_out)) / (1 + C_lp (Z_in + Z_out)),
    limited so that neither port's pressure goes below 0 (Hopsan's ``HydraulicFixedDisplacementPump``)."""
    c1, z1, c2, z2 = inlet.c, inlet.zc, outlet.c, outlet.zc

    def flow():
        q_d = pump.displacement * speed / (2.0 * math.pi)
        return (q_d + pump.leakage * (c1 - c2)) / ((z1 + z2) * pump.leakage + 1.0)

    q = flow()
    q = min(max(q, -c2 / z2 if z2 > 0 else -math.inf), c1 / z1 if z1 > 0 else math.inf)
    p1, p2 = c1 - z1 * q, c2 + z2 * q
    if p1 < 0.0 or p2 < 0.0:
        if p1 < 0.0:
            c1, z1 = 0.0, 0.0
        if p2 < 0.0:
            c2, z2 = 0.0, 0.0
        q = flow()
        p1, p2 = c1 - z1 * q, c2 + z2 * q
        if p1 <= 0.0:
            p1, q = 0.0, min(q, 0.0)
        if p2 <= 0.0:
            p2, q = 0.0, max(q, 0.0)
    inlet.p, inlet.q, outlet.p, outlet.q = p1, -q, p2, q


class ReliefTLM:
    """The direct-acting relief valve (:class:`~hydrosim.core.hydraulics.lumped.ReliefValve`'s parameters)
    between TLM ports, as Hopsan's ``HydraulicPressureReliefValve`` discretises it: the static opening
    x_s = (gamma c_1 + b_2 x/2 - p_max)/(b_1 + b_2) from the inlet's wave (b_1 = C_s + (p_1 - p_2) C_f,
    b_2 = gamma (Z_1 + Z_2) sqrt(dp), gamma = 2 sqrt(dp)/(2 sqrt(dp) + (Z_1 + Z_2) x), x the opening of the
    step before), filtered in first order with cut-off (1 + b_2/b_1)/tau by the bilinear transform (clamped
    to [0, q_nom/sqrt(p_nom)]); the flow by :func:`orifice_flow_tlm`. No hysteresis (p_h = 0)."""

    def __init__(self, relief: ReliefValve, dt: float):
        self.relief, self.dt, self.x = relief, dt, 0.0
        self._filter = Tustin1(dt, (1.0, 0.0), (1.0, relief.tau), 0.0, 0.0, 0.0, relief.x_max)

    def step(self, inlet: Port, outlet: Port) -> float:
        r = self.relief
        c_s, c_f = math.sqrt(r.p_nom) / r.k_cs, 1.0 / (r.k_cf * math.sqrt(r.p_nom))
        p1, p2, c1, c2, z1, z2 = inlet.p, outlet.p, inlet.c, outlet.c, inlet.zc, outlet.zc
        b1 = c_s + (p1 - p2) * c_f if (p1 - p2) * c_f >= 0.0 else c_s
        root = math.sqrt(abs(p1 - p2))
        den = 2.0 * root + (z1 + z2) * self.x
        gamma = 2.0 * root / den if den != 0.0 else 1.0
        b2 = max(gamma * (z1 + z2) * root, 0.0)
        xs = (gamma * c1 + b2 * self.x / 2.0 - r.p_max) / (b1 + b2)
        w = (1.0 + b2 / b1) / r.tau
        self._filter.set((1.0, 0.0), (1.0, 1.0 / w))
        x0 = self._filter.update(xs)
        q2 = orifice_flow_tlm(x0, c1, c2, z1, z2)
        p2n, p1n = c2 + z2 * q2, c1 - z1 * q2
        if p1n < 0.0 or p2n < 0.0:
            c1, z1 = (0.0, 0.0) if p1n < 0.0 else (c1, z1)
            c2, z2 = (0.0, 0.0) if p2n < 0.0 else (c2, z2)
            q2 = orifice_flow_tlm(x0, c1, c2, z1, z2)
            p2n, p1n = max(c2 + z2 * q2, 0.0), max(c1 - z1 * q2, 0.0)
        self.x = x0
        inlet.p, inlet.q, outlet.p, outlet.q = p1n, -q2, p2n, q2
        return x0


def tank_port(p: float) -> Port:
    """A constant-pressure tank as a C component: c = p, Z_c = 0."""
    return Port(p=p, q=0.0, c=p, zc=0.0)


__all__ = ["MechPort", "Port", "ReliefTLM", "TLMCylinder", "TLMMass", "TLMPistonQ", "TLMSpring", "TLMVolume", "Tustin1",
           "Tustin2",
           "orifice_flow_tlm", "pump_tlm", "tank_port", "valve43_tlm"]
