"""A valve-controlled hydraulic cylinder: 4/3 servo valve, double-acting single-rod cylinder (pure math).

The physics of ``reference/hydraulics.md`` (Merritt; Hopsan 4/3 valve and cylinder C; Simscape Fluids
orifice, entrained-air bulk modulus, translational friction and hard stop). No MuJoCo here: the actuator
wrapper passes the piston position ``y`` (m, 0 = fully retracted, ``stroke`` = fully extended) and velocity
``v`` (m/s, positive extends) of the cylinder tendon to :meth:`ValveCylinder.step` at every physics step and
applies :meth:`ValveCylinder.force` (N, positive extends) along the tendon.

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

Integration (:meth:`ValveCylinder.step`)
---------------------------------------
The step ``dt`` is cut into n = ceil(dt / h) equal sub-steps, h <= ``max_substep`` (default 0.5 ms) and
h <= 2 / lambda_max, lambda_max a bound of the stiff pressure eigenvalue (E / V0 times the largest total
conductance of a chamber: 5,500 1/s for the elbow, so the bound is 0.36 ms: 3 sub-steps per 1 ms step).
Against the Radau reference of tests/test_actuators.py (end stop, cavitation, 1 ms physics step) 3
sub-steps give 1.33/1.70 mrad and 0.95/2.81 bar, 4 sub-steps (0.25 ms) 1.30/1.67 mrad and 0.69/2.80 bar:
the error is the mechanical coupling's, so the default takes the cheaper one.
Per sub-step:

- spool: exact (2x2 matrix exponential of the spool ODE for the held, clamped command);
- pressures: linearly implicit midpoint step (one-stage Rosenbrock, gamma = 1/2: second order, A-stable),
  p += h (I - h/2 J)^-1 f(x_mid, y_mid, p), f the pressure rates, J their analytic 2x2 Jacobian, x_mid
  the mean spool position over the sub-step, y_mid = y + v t_mid. Positive diagonal Jacobian entries
  (refilling a cavitated chamber, where beta grows with p) are dropped;
- near vacuum (absolute pressure below 2 sqrt(a pa E) = 2.2 bar, or a step that would more than halve
  it) the same step is taken in the compressibility potential Psi(p) = int dp/beta, Psi' = net flow/V,
  and inverted by Newton: the steep beta(p) of a cavitating chamber then costs no accuracy and the
  pressure stays above vacuum (the absolute pressure is also floored at 1e-3 Pa, normally inactive).

Coupling to the host's mechanics (semi-implicit Euler: v_{n+1} = v_n + dt a_n, y_{n+1} = y_n + dt v_{n+1})
------------------------------------------------------------------------------------------------------
- ``step`` extrapolates y + v tau inside the step. The difference between where the previous step
  expected the piston (y_n + v_n dt) and where the mechanics put it is fed back as extra piston flow in the
  next step (displacement bookkeeping; |difference| <= ``sync_tolerance`` = 1 mm, a larger jump
  re-synchronises without flow). Without it the oil column would see the piston one step late.
- ``force`` applies the hydraulic force of the pressures at the START of the step just taken (held), so
  that the oil column acts like a spring on y_n, as the symplectic scheme expects. Checked on the
  linearised elbow at 1 ms: hydraulic mode 66.15 rad/s, zeta 0.693 discrete vs 65.98 rad/s, 0.692
  continuous (end-of-step pressures: zeta 0.726).
- So the host must call ``step`` exactly once per physics step with the state at its start (MuJoCo's
  Euler or implicitfast integrator; RK4 would evaluate the callback at intermediate stages).
- Against a scipy Radau reference of a 1-DOF elbow link (tests/test_hydraulics.py: full-opening moves,
  stop impacts at up to 3 rad/s, cavitation, saturated commands) the worst errors at a 1 ms physics step
  are 1.3-1.7 mrad and 0.7-2.8 bar, 0.4-0.7 mrad and 0.6-1.9 bar at 0.5 ms (first order in the physics
  step, dominated by the stop impacts; below 0.1 mrad in free motion). The hydraulic sub-step hardly
  matters (0.05 ms gives the same errors).

Implementation and cost
-----------------------
The whole of a step (spool, pressures, the Psi branch, the bookkeeping and counters, the valve flows and
the force to apply) is one function on floats, :func:`_step_core`, written in the subset numba compiles.
With numba installed (optional, ``pip install hydrosim[fast]``) :class:`ValveCylinder` runs
``numba.njit`` of that same function (compiled on the first instance of a process: about 2.5 s the
first time, then loaded from the cache in __pycache__, about 0.5 s with the numba import), otherwise
(or with the environment variable HYDROSIM_NO_JIT=1, or ``ValveCylinder(..., jit=False)``) it runs it
as Python. Both paths give the same numbers (bit-identical on x86-64 Linux; tests/test_hydraulics.py
checks them against each other). One step() + force() at the default 1 ms (3 sub-steps): about 1 us
compiled (1.5 us while a chamber cavitates), 8-10 us as Python (15-20 us cavitating).
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import os
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any, NamedTuple

import numpy as np

__all__ = [
    "ValveCylinderParams",
    "ValveCylinder",
    "Linearisation",
    "linearise",
    "holding_equilibrium",
    "no_load_speed",
    "cylinder_areas",
    "orifice_flow",
    "orifice_flow_slope",
    "bulk_modulus",
    "edge_openings",
    "valve_flows",
    "chamber_volumes",
    "friction_force",
    "stop_force",
    "cylinder_force",
    "hydraulic_rhs",
    "pressure_rates",
    "spool_transition",
    "compressibility_potential",
    "jit_kernel",
    "LPM",
    "BAR",
]

#: 1 L/min in m^3/s.
LPM = 1e-3 / 60.0
#: 1 bar in Pa.
BAR = 1e5
#: Floor of the absolute chamber pressure in the discrete scheme, Pa (a safeguard, normally inactive).
_P_ABS_FLOOR = 1e-3


def cylinder_areas(bore: float, rod: float) -> tuple[float, float]:
    """Bore area A1 and annulus (rod-side) area A2, m^2, from the bore and rod diameters (m)."""
    a1 = math.pi / 4.0 * bore * bore
    return a1, a1 - math.pi / 4.0 * rod * rod


_ELBOW_A1, _ELBOW_A2 = cylinder_areas(0.063, 0.036)


@dataclass(frozen=True)
class ValveCylinderParams:
    """Parameters of a servo valve + single-rod cylinder, SI units. Defaults: the elbow of hydraulics.md.

    Pressures are gauge (Pa above ``atmospheric_pressure``) unless a field says absolute.
    The defaults are the table "A parameter set whose linearisation gives the paper's Table 1"
    (63/36 mm bore/rod, 0.47 m stroke); :meth:`shoulder` gives a cylinder sized for the shoulder.
    """

    supply_pressure: float = 210e5
    """Ps, supply pressure, Pa (gauge)."""
    tank_pressure: float = 3e5
    """Pt, tank (return) pressure, Pa (gauge)."""
    bulk_modulus: float = 1.2e9
    """E, bulk modulus of the air-free fluid, Pa."""
    air_fraction: float = 1e-4
    """a, volume fraction of entrained air at atmospheric pressure (dimensionless, 0 <= a < 1)."""
    atmospheric_pressure: float = 1.01325e5
    """pa, atmospheric pressure, Pa (absolute); vacuum is p = -pa."""
    transition_pressure: float = 2e5
    """p_cr, orifice laminar-turbulent transition pressure of the regularisation, Pa (> 0)."""
    dead_volume_a: float = 0.25e-3
    """V01, bore-side volume at y = 0 (cylinder end + hose), m^3."""
    dead_volume_b: float = 0.25e-3
    """V02, rod-side volume at y = stroke (cylinder end + hose), m^3."""
    min_volume: float = 1e-6
    """V_min, floor of both chamber volumes (reached only deep inside an end stop), m^3."""
    bore_area: float = _ELBOW_A1
    """A1, piston (bore-side) area, m^2 (63 mm bore: 3.117e-3)."""
    rod_side_area: float = _ELBOW_A2
    """A2, annulus (rod-side) area, m^2, 0 < A2 <= A1 (63/36 mm: 2.099e-3)."""
    stroke: float = 0.47
    """S, stroke, m."""
    internal_leakage: float = 1e-14
    """C_i, laminar leakage across the piston, m^3/(s Pa)."""
    external_leakage: float = 0.0
    """C_e, laminar leakage of each chamber to the atmosphere (C_e*p), m^3/(s Pa)."""
    bleed: float = 1.25e-11
    """Cross-port laminar bleed A <-> B (0.075 L/min/bar), m^3/(s Pa); it adds to C_i."""
    rated_flow: float = 40.0 * LPM
    """Q_N, rated flow of ONE metering edge at full opening and ``rated_pressure_drop``, m^3/s (40 L/min)."""
    rated_pressure_drop: float = 35e5
    """dp_N, pressure drop of one edge at which ``rated_flow`` is rated, Pa (35 bar)."""
    underlap: float = 0.40
    """U, underlap of each edge as a fraction of the full spool stroke (dimensionless; < 0 is an overlap)."""
    leakage_opening: float = 1e-3
    """e_l, opening of a closed edge (clearance leakage), fraction of the full spool stroke, >= 0."""
    spool_frequency: float = 200.0
    """f_v, natural frequency of the 2nd-order spool dynamics, Hz (w_v = 2 pi f_v rad/s)."""
    spool_damping: float = 0.7
    """z_v, damping ratio of the spool dynamics (dimensionless, > 0)."""
    spool_limit: float = 1.0
    """Spool range: |x_cmd| and the metering openings are clamped to this (normalised, 1 = full opening)."""
    coulomb_friction: float = 800.0
    """F_C, Coulomb friction of the piston and rod seals, N."""
    breakaway_friction: float = 1200.0
    """F_brk, breakaway (static) friction, N, >= F_C."""
    breakaway_velocity: float = 0.01
    """v_brk, velocity of the Stribeck peak, m/s (> 0)."""
    viscous_friction: float = 2000.0
    """f, viscous friction coefficient, N s/m."""
    stop_stiffness: float = 2e8
    """K, end-stop stiffness, N/m."""
    stop_damping: float = 2e5
    """D, end-stop damping, N s/m."""
    stop_transition: float = 1e-3
    """Penetration over which the stop damping ramps from 0 to D, m (0: full damping at contact)."""
    cavitation_pressure: float = 0.5e5
    """Chamber pressure below which the chamber counts as cavitating, Pa ABSOLUTE (0.5 bar)."""
    max_substep: float = 0.5e-3
    """Largest hydraulic sub-step of :meth:`ValveCylinder.step`, s (the stability bound 2/lambda_max
    may make it smaller)."""

    def __post_init__(self):
        self.validate()

    # -- validation ------------------------------------------------------------------------------
    def validate(self) -> None:
        """Raise ``ValueError("<field>: expected ...")`` for the first invalid field."""
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{f.name}: expected a finite number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"{f.name}: expected a finite number, got {value!r}")

        def need(ok: bool, name: str, what: str) -> None:
            if not ok:
                raise ValueError(f"{name}: expected {what}, got {getattr(self, name)!r}")

        need(self.atmospheric_pressure > 0, "atmospheric_pressure", "> 0 Pa (absolute)")
        need(self.tank_pressure > -self.atmospheric_pressure, "tank_pressure",
             "> -atmospheric_pressure (above vacuum, Pa gauge)")
        need(self.supply_pressure > self.tank_pressure, "supply_pressure", f"> tank_pressure ({self.tank_pressure} Pa)")
        need(self.bulk_modulus > 0, "bulk_modulus", "> 0 Pa")
        need(0 <= self.air_fraction < 1, "air_fraction", "0 <= air_fraction < 1")
        need(self.transition_pressure > 0, "transition_pressure", "> 0 Pa")
        need(self.dead_volume_a > 0, "dead_volume_a", "> 0 m^3")
        need(self.dead_volume_b > 0, "dead_volume_b", "> 0 m^3")
        need(self.min_volume > 0, "min_volume", "> 0 m^3")
        need(self.bore_area > 0, "bore_area", "> 0 m^2")
        need(self.rod_side_area > 0, "rod_side_area", "> 0 m^2")
        need(self.rod_side_area <= self.bore_area, "rod_side_area", f"<= bore_area ({self.bore_area} m^2)")
        need(self.stroke > 0, "stroke", "> 0 m")
        need(self.internal_leakage >= 0, "internal_leakage", ">= 0 m^3/(s Pa)")
        need(self.external_leakage >= 0, "external_leakage", ">= 0 m^3/(s Pa)")
        need(self.bleed >= 0, "bleed", ">= 0 m^3/(s Pa)")
        need(self.rated_flow > 0, "rated_flow", "> 0 m^3/s")
        need(self.rated_pressure_drop > 0, "rated_pressure_drop", "> 0 Pa")
        need(self.spool_limit > 0, "spool_limit", "> 0 (normalised spool range)")
        need(self.underlap > -self.spool_limit, "underlap", f"> -spool_limit ({-self.spool_limit})")
        need(self.leakage_opening >= 0, "leakage_opening", ">= 0")
        need(self.spool_frequency > 0, "spool_frequency", "> 0 Hz")
        need(self.spool_damping > 0, "spool_damping", "> 0")
        need(self.coulomb_friction >= 0, "coulomb_friction", ">= 0 N")
        need(self.breakaway_friction >= self.coulomb_friction, "breakaway_friction",
             f">= coulomb_friction ({self.coulomb_friction} N)")
        need(self.breakaway_velocity > 0, "breakaway_velocity", "> 0 m/s")
        need(self.viscous_friction >= 0, "viscous_friction", ">= 0 N s/m")
        need(self.stop_stiffness >= 0, "stop_stiffness", ">= 0 N/m")
        need(self.stop_damping >= 0, "stop_damping", ">= 0 N s/m")
        need(self.stop_transition >= 0, "stop_transition", ">= 0 m")
        need(self.cavitation_pressure >= 0, "cavitation_pressure", ">= 0 Pa (absolute)")
        need(self.max_substep > 0, "max_substep", "> 0 s")

    # -- derived quantities ----------------------------------------------------------------------
    @property
    def valve_coefficient(self) -> float:
        """K_v = Q_N / sqrt(dp_N), m^3/(s sqrt(Pa)) per unit opening of one edge."""
        return self.rated_flow / math.sqrt(self.rated_pressure_drop)

    @property
    def cross_leakage(self) -> float:
        """C_i + bleed, the total laminar conductance A <-> B, m^3/(s Pa)."""
        return self.internal_leakage + self.bleed

    @property
    def spool_omega(self) -> float:
        """w_v = 2 pi f_v, rad/s."""
        return 2.0 * math.pi * self.spool_frequency

    # -- constructors ----------------------------------------------------------------------------
    @classmethod
    def elbow(cls, **overrides: float) -> ValveCylinderParams:
        """The elbow (link three) cylinder of hydraulics.md: the defaults, with ``overrides``."""
        return cls(**overrides)

    @classmethod
    def shoulder(cls, **overrides: float) -> ValveCylinderParams:
        """A cylinder for the shoulder (link two), scaled from the elbow. A proposal, not a datum.

        - Bore/rod 100/56 mm: A1 = 7.854e-3 m^2, A2 = 5.391e-3 m^2 (A1/A2 = 1.457, close to the
          elbow's 1.485, so the holding pressures stay near 86/127 bar); stroke 0.85 m. Stall force
          about A1*Ps = 165 kN extending: with a moment arm of about 0.27*0.85/0.47 = 0.49 m (the elbow
          geometry scaled with the stroke) that is ~80 kN m, ample for the shoulder carrying links two
          and three (several times the elbow's 3.2 kN m gravity torque).
        - Valve Q_N = 100 L/min per edge at 35 bar: the elbow's 40 L/min times the area ratio
          A1s/A1e = 2.52, so the no-load piston speed at full opening stays the elbow's (~0.6 m/s); the
          joint is about 0.55 times as fast as the elbow (longer lever), sensible for the heavier link.
        - Bleed 3.125e-11 m^3/(s Pa) (the elbow's times 2.5 = the valve-flow ratio): all conductances scale
          alike, so the holding offset and the shape of the pressure-flow characteristic are kept and
          the quasi-static damping scales with the area (~2.5 x the elbow's in N s/m).
        - Dead volumes 0.6 L per side (larger ports and hoses, about 2.5 x); friction scaled with the
          seal diameter (x 1.59): F_C = 1270 N, F_brk = 1900 N, f = 3200 N s/m; stops scaled with the area:
          K = 5e8 N/m, D = 5e5 N s/m. Fluid, supply, underlap and spool dynamics as the elbow.
        """
        a1, a2 = cylinder_areas(0.100, 0.056)
        base = dict(
            bore_area=a1, rod_side_area=a2, stroke=0.85, rated_flow=100.0 * LPM, bleed=3.125e-11,
            dead_volume_a=0.6e-3, dead_volume_b=0.6e-3, coulomb_friction=1270.0, breakaway_friction=1900.0,
            viscous_friction=3200.0, stop_stiffness=5e8, stop_damping=5e5,
        )
        base.update(overrides)
        return cls(**base)

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], base: ValveCylinderParams | None = None) -> ValveCylinderParams:
        """Parameters from a mapping of field names to numbers, over ``base`` (default: the elbow).

        Besides the fields, ``bore_diameter`` and ``rod_diameter`` (m) are accepted: they set ``bore_area``
        and ``rod_side_area`` (give both diameters or neither; not together with the area fields).
        An unknown key raises ``ValueError("<key>: unknown parameter ...")`` with a suggestion.
        """
        names = [f.name for f in fields(cls)]
        extra = ("bore_diameter", "rod_diameter")
        for key in values:
            if key not in names and key not in extra:
                close = difflib.get_close_matches(str(key), names + list(extra), n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                raise ValueError(f"{key}: unknown parameter{hint}")
        kw = {k: v for k, v in values.items() if k not in extra}
        if any(k in values for k in extra):
            for k in extra:
                if k not in values:
                    raise ValueError(f"{k}: expected with {extra[1 - extra.index(k)]} (give both diameters)")
            for k in ("bore_area", "rod_side_area"):
                if k in values:
                    raise ValueError(f"{k}: give either the areas or bore_diameter/rod_diameter, not both")
            for k in extra:
                d = values[k]
                if isinstance(d, bool) or not isinstance(d, (int, float)) or not math.isfinite(d) or d <= 0:
                    raise ValueError(f"{k}: expected a finite number > 0 m, got {d!r}")
            if values["rod_diameter"] >= values["bore_diameter"]:
                raise ValueError(f"rod_diameter: expected < bore_diameter, got {values['rod_diameter']!r}")
            kw["bore_area"], kw["rod_side_area"] = cylinder_areas(values["bore_diameter"], values["rod_diameter"])
        for k, v in kw.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ValueError(f"{k}: expected a finite number, got {v!r}")
        kw = {k: float(v) for k, v in kw.items()}
        return dataclasses.replace(base if base is not None else cls(), **kw)

    def to_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)


# ================================================================================================
# Pure physics pieces (one implementation, used by the class, the linearisation and the tests)
# ================================================================================================


def orifice_flow(kv: float, opening: float, dp: float, p_cr: float) -> float:
    """Regularised turbulent orifice: Q = K_v o dp / (dp^2 + p_cr^2)^(1/4), m^3/s (odd, C^1 in dp)."""
    return kv * opening * dp * (dp * dp + p_cr * p_cr) ** -0.25


def orifice_flow_slope(kv: float, opening: float, dp: float, p_cr: float) -> float:
    """dQ/d(dp) of :func:`orifice_flow`, m^3/(s Pa): K_v o (dp^2/2 + p_cr^2) / (dp^2 + p_cr^2)^(5/4) > 0."""
    r = dp * dp + p_cr * p_cr
    return kv * opening * (0.5 * dp * dp + p_cr * p_cr) * r ** -1.25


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
    return _valve_flows(params.valve_coefficient, params.transition_pressure, params.supply_pressure,
                        params.tank_pressure, params.underlap, params.leakage_opening, params.spool_limit,
                        x_v, p1, p2)


def _valve_flows(kv: float, pcr: float, ps: float, pt: float, underlap: float, leak: float, limit: float,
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
    return _friction(v, *_friction_consts(params))


def _friction_consts(params: ValveCylinderParams) -> tuple[float, float, float, float, float]:
    v_st = math.sqrt(2.0) * params.breakaway_velocity
    v_co = params.breakaway_velocity / 10.0
    amp = math.sqrt(2.0 * math.e) * (params.breakaway_friction - params.coulomb_friction)
    return amp, 1.0 / v_st, params.coulomb_friction, 1.0 / v_co, params.viscous_friction


def _friction(v: float, amp: float, inv_vst: float, fc: float, inv_vco: float, fv: float) -> float:
    z = v * inv_vst
    return amp * math.exp(-z * z) * z + fc * math.tanh(v * inv_vco) + fv * v


def stop_force(params: ValveCylinderParams, y: float, v: float) -> float:
    """End-stop force, N: >= 0 at the retracted end (y < 0), <= 0 at the extended end (y > S), else 0.

    Spring K*penetration plus damping D*v, the damping ramped in linearly over the first ``stop_transition``
    of penetration (the force is continuous at contact), the sum clipped so that it only pushes.
    """
    return _stop(y, v, params.stroke, params.stop_stiffness, params.stop_damping, params.stop_transition)


def _stop(y: float, v: float, s: float, k: float, d: float, delta: float) -> float:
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


class _Consts(NamedTuple):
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


def _consts(p: ValveCylinderParams) -> _Consts:
    return _Consts(
        p.valve_coefficient, p.transition_pressure ** 2, p.supply_pressure, p.tank_pressure, p.underlap,
        p.leakage_opening, p.spool_limit, p.cross_leakage, p.external_leakage, p.bore_area, p.rod_side_area,
        p.dead_volume_a, p.dead_volume_b + p.rod_side_area * p.stroke, p.min_volume, p.atmospheric_pressure,
        p.bulk_modulus, p.air_fraction * p.atmospheric_pressure,
        p.air_fraction * p.atmospheric_pressure * p.bulk_modulus,
    )


def _net_flows(k: _Consts, x: float, p1: float, p2: float, v: float) -> tuple[float, float, float, float]:
    """Net flows into the chambers and their pressure conductances: (n1, n2, g1, g2).

    n1 = Q_A - C_i (p1 - p2) - C_e p1 - A1 v, n2 = Q_B + C_i (p1 - p2) - C_e p2 + A2 v (m^3/s);
    g1 = -dQ_A/dp1 + C_i + C_e, g2 = -dQ_B/dp2 + C_i + C_e (m^3/(s Pa)); dn1/dp2 = dn2/dp1 = C_i.
    The single implementation of the valve and leakage flows.
    """
    kv, pcr2, ps, pt, u, el, lim, ci, ce, a1, a2, _, _, _, _, _, _, _ = k
    if x > lim:
        x = lim
    elif x < -lim:
        x = -lim
    op = x + u
    op = (op if op > 0.0 else 0.0) + el
    om = u - x
    om = (om if om > 0.0 else 0.0) + el
    # chamber A: P -> A through o_PA, A -> T through o_AT
    d = ps - p1
    r = d * d + pcr2
    c = kv * op * r ** -0.25
    qa = c * d
    ga = c * (0.5 * d * d + pcr2) / r
    d = p1 - pt
    r = d * d + pcr2
    c = kv * om * r ** -0.25
    qa -= c * d
    ga += c * (0.5 * d * d + pcr2) / r
    # chamber B: P -> B through o_PB (= o_AT), B -> T through o_BT (= o_PA)
    d = ps - p2
    r = d * d + pcr2
    c = kv * om * r ** -0.25
    qb = c * d
    gb = c * (0.5 * d * d + pcr2) / r
    d = p2 - pt
    r = d * d + pcr2
    c = kv * op * r ** -0.25
    qb -= c * d
    gb += c * (0.5 * d * d + pcr2) / r
    leak = ci * (p1 - p2)
    return (qa - leak - ce * p1 - a1 * v, qb + leak - ce * p2 + a2 * v, ga + ci + ce, gb + ci + ce)


def _rates(k: _Consts, x: float, p1: float, p2: float, y: float, v: float):
    """Pressure rates (p1', p2') in Pa/s and their Jacobian d(p1', p2')/d(p1, p2), 1/s.

    The single implementation of the chamber equations; returns (f1, f2, j11, j12, j21, j22, b1, b2, d1, d2)
    with b = beta/V (Pa/m^3) and d = -beta/V * g (1/s), the flow-conductance part of the diagonal Jacobian.
    """
    n1, n2, g1, g2 = _net_flows(k, x, p1, p2, v)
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
    f = _rates(_consts(params), x_v, p1, p2, y, v)
    return f[0], f[1]


def hydraulic_rhs(params: ValveCylinderParams, state, y: float, v: float, x_cmd: float,
                  _k: _Consts | None = None) -> tuple[float, float, float, float]:
    """Continuous-time right-hand side of the hydraulic state (x_v, x_v', p1, p2).

    Returns (x_v', x_v'', p1', p2'); x_cmd is clamped to +-spool_limit. For a reference integrator (the
    discrete :meth:`ValveCylinder.step` uses the same :func:`_rates`). ``_k`` caches the constants.
    """
    x, w, p1, p2 = state
    lim = params.spool_limit
    u = lim if x_cmd > lim else (-lim if x_cmd < -lim else x_cmd)
    wv = params.spool_omega
    f = _rates(_k if _k is not None else _consts(params), x, p1, p2, y, v)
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


def _psi_invert(target: float, s: float, e: float, c1: float, c2: float) -> float:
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


def _lambda_bound(p: ValveCylinderParams) -> float:
    """Upper bound of the stiff pressure eigenvalue magnitude, 1/s (E/V0 times the largest conductance)."""
    lim, u, el = p.spool_limit, p.underlap, p.leakage_opening
    # largest total opening of the two edges of one chamber over the spool range
    o_sum = max(max(lim + u, 0.0) + max(u - lim, 0.0), 2.0 * max(u, 0.0)) + 2.0 * el
    g = p.valve_coefficient * o_sum / math.sqrt(p.transition_pressure)
    v0 = min(p.dead_volume_a, p.dead_volume_b)
    return p.bulk_modulus / v0 * (g + p.cross_leakage + p.external_leakage)


# ================================================================================================
# The step kernel: the whole of ValveCylinder.step (and the force it applies) on floats
# ================================================================================================
#
# Plain Python on floats, tuples and an indexable state, written in the subset numba compiles. The
# plain path runs these functions as they are; the fast path compiles THE SAME functions with numba
# (optional: ``pip install hydrosim[fast]``; HYDROSIM_NO_JIT=1 forces the plain path). The callees are
# registered with ``numba.extending.register_jitable`` (which leaves them plain Python functions) and
# the entry point is ``numba.njit(_step_entry)``, compiled on the first ValveCylinder and cached next
# to this file (__pycache__).

# slots of the per-cylinder state vector (a list of floats on the plain path, a float64 array when jitted)
_S_X, _S_W, _S_P1, _S_P2 = 0, 1, 2, 3       # hydraulic state x_v, x_v' (1/s), p1, p2 (Pa gauge)
_S_FH = 4                                   # A1 p1 - A2 p2 at the start of the last step (held by force())
_S_YPRED, _S_HAS_PRED = 5, 6                # piston position the last step predicted; 1.0 if there is one
_S_CONTACT = 7                              # 1.0 while in end-stop contact (at the last step)
_S_Y, _S_V, _S_XCMD = 8, 9, 10              # y, v, x_cmd of the last step (or the reset)
_S_STEPS, _S_SAT, _S_CAV, _S_HITS = 11, 12, 13, 14  # EventCounts, as floats
_S_QA, _S_QB = 15, 16                       # valve flows at the current state
_S_N, _S_H, _S_F11, _S_F12, _S_F21, _S_F22 = 17, 18, 19, 20, 21, 22  # plan: sub-steps, h, spool exp(A h)
_S_FORCE = 23                               # force(y, v) at the y, v of the last step
_S_DIVERGED, _S_DP1, _S_DP2 = 24, 25, 26    # 1.0 (and the non-finite p1, p2) when the last step diverged
_S_SIZE = 27

# slots of the constants after the 18 _Consts fields (a tuple on the plain path, in the jitted path's array)
_C_AMP, _C_INV_VST, _C_FC, _C_INV_VCO, _C_FV = 0, 1, 2, 3, 4   # friction (_friction_consts)
_C_STROKE, _C_K, _C_D, _C_DELTA = 5, 6, 7, 8                    # end stops (_stop)
_C_PFLOOR, _C_SLOW, _C_PCAV, _C_TOL, _C_PCR = 9, 10, 11, 12, 13
_C_SIZE = 14
_N_CONSTS = len(_Consts._fields)


def _step_core(s, k: _Consts, c, dt: float, y: float, v: float, x_cmd: float
               ) -> tuple[float, float, float, float, float, float, float]:
    """One :meth:`ValveCylinder.step` on the state vector ``s`` (slots _S_*).

    ``k`` the chamber constants, ``c`` the other constants (slots _C_*); the plan (n, h, spool transition)
    is in ``s``; x_cmd is not NaN (checked by the caller). Returns (force(y, v), x_v, x_v', p1, p2, Q_A,
    Q_B) after the step (the outputs the host reads, without indexing ``s``). On a non-finite result the
    state is left as it was (but y_pred and the saturation counter, as before the check),
    s[_S_DIVERGED] = 1 and the force returned is nan.
    """
    n = int(s[_S_N])
    h = s[_S_H]
    f11, f12, f21, f22 = s[_S_F11], s[_S_F12], s[_S_F21], s[_S_F22]
    lim = k.lim
    if x_cmd > lim:
        u = lim
        s[_S_SAT] += 1.0
    elif x_cmd < -lim:
        u = -lim
        s[_S_SAT] += 1.0
    else:
        u = x_cmd
    hh = 0.5 * h
    x, w, p1, p2 = s[_S_X], s[_S_W], s[_S_P1], s[_S_P2]
    pfloor = c[_C_PFLOOR]
    pa, e, c1, c2, slow = k.pa, k.e, k.c1, k.c2, c[_C_SLOW]
    # displacement bookkeeping: the previous step assumed the piston ends at y_pred; the mechanics
    # moved it to y. Feeding the difference back as flow makes the oil column see the displacement
    # the mechanics made (otherwise it lags one step: y_{n+1} = y_n + dt v_{n+1} in MuJoCo's Euler).
    vf = v
    if s[_S_HAS_PRED] != 0.0:
        miss = y - s[_S_YPRED]
        tol = c[_C_TOL]
        if -tol <= miss <= tol:
            vf = v + miss / dt
    s[_S_YPRED] = y + v * dt
    s[_S_HAS_PRED] = 1.0
    ym = y + v * hh
    dy = v * h
    for _ in range(n):
        dx = x - u
        xn = u + f11 * dx + f12 * w
        w = f21 * dx + f22 * w
        f1, f2, j11, j12, j21, j22, _b1, _b2, d1, d2 = _rates(k, 0.5 * (x + xn), p1, p2, ym, vf)
        x = xn
        if j11 > 0.0:
            j11 = 0.0
        if j22 > 0.0:
            j22 = 0.0
        a11 = 1.0 - hh * j11
        a22 = 1.0 - hh * j22
        a12 = hh * j12
        a21 = hh * j21
        det = h / (a11 * a22 - a12 * a21)
        q1 = p1 + (a22 * f1 + a12 * f2) * det
        q2 = p2 + (a11 * f2 + a21 * f1) * det
        # near vacuum (or collapsing towards it): the same step in Psi = int dp/beta
        # (Psi' = f/beta = net flow/V; its implicit part is d, the conductance term of the Jacobian)
        sa = p1 + pa
        if sa < slow or q1 + pa < 0.5 * sa:
            beta = e * sa * (sa + c1) / (sa * sa + c2)
            q1 = _psi_invert(compressibility_potential(sa, e, c1) + h * (f1 / beta) / (1.0 - hh * d1),
                             sa, e, c1, c2) - pa
        sa = p2 + pa
        if sa < slow or q2 + pa < 0.5 * sa:
            beta = e * sa * (sa + c1) / (sa * sa + c2)
            q2 = _psi_invert(compressibility_potential(sa, e, c1) + h * (f2 / beta) / (1.0 - hh * d2),
                             sa, e, c1, c2) - pa
        p1 = q1 if q1 > pfloor else pfloor
        p2 = q2 if q2 > pfloor else pfloor
        ym += dy
    if not (math.isfinite(p1) and math.isfinite(p2)):
        s[_S_DIVERGED] = 1.0
        s[_S_DP1] = p1
        s[_S_DP2] = p2
        return math.nan, s[_S_X], s[_S_W], s[_S_P1], s[_S_P2], s[_S_QA], s[_S_QB]
    # the hydraulic force held over this physics step: the pressures at its start (see force())
    fh = k.a1 * s[_S_P1] - k.a2 * s[_S_P2]
    s[_S_FH] = fh
    s[_S_X] = x
    s[_S_W] = w
    s[_S_P1] = p1
    s[_S_P2] = p2
    s[_S_Y] = y
    s[_S_V] = v
    s[_S_XCMD] = x_cmd
    s[_S_STEPS] += 1.0
    pc = c[_C_PCAV]
    if p1 < pc or p2 < pc:
        s[_S_CAV] += 1.0
    contact = y < 0.0 or y > c[_C_STROKE]
    if contact and s[_S_CONTACT] == 0.0:
        s[_S_HITS] += 1.0
    s[_S_CONTACT] = 1.0 if contact else 0.0
    # outputs: the valve flows at the new state, the force to apply over this step
    qa, qb = _valve_flows(k.kv, c[_C_PCR], k.ps, k.pt, k.u, k.el, lim, x, p1, p2)
    s[_S_QA] = qa
    s[_S_QB] = qb
    f = (fh - _friction(v, c[_C_AMP], c[_C_INV_VST], c[_C_FC], c[_C_INV_VCO], c[_C_FV])
         + _stop(y, v, c[_C_STROKE], c[_C_K], c[_C_D], c[_C_DELTA]))
    s[_S_FORCE] = f
    return f, x, w, p1, p2, qa, qb


def _step_entry(s, c, dt: float, y: float, v: float, x_cmd: float
                ) -> tuple[float, float, float, float, float, float, float]:
    """The jitted entry: ``c`` is the _Consts fields followed by the _C_* constants (one float64 array)."""
    k = _Consts(c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8], c[9], c[10], c[11], c[12], c[13], c[14],
                c[15], c[16], c[17])
    return _step_core(s, k, c[_N_CONSTS:], dt, y, v, x_cmd)


#: the functions the kernel calls (compiled by numba as they are)
_KERNEL_CALLEES = (edge_openings, orifice_flow, _valve_flows, _friction, _stop, _net_flows, _rates,
                   compressibility_potential, _psi_invert, _step_core)
_SIG = "UniTuple(float64, 7)(float64[::1], float64[::1], float64, float64, float64, float64)"
_jit_kernel: Any = None          # the compiled _step_entry, once built
_jit_error: str | None = None    # why the jitted path is unavailable (None: not tried yet or available)
#: seconds spent making the jitted kernel in this process (import numba, compile or load the cache)
jit_setup_seconds: float = 0.0


def _jit_disabled_by_env() -> bool:
    """HYDROSIM_NO_JIT set to anything non-empty (as for controllers/kernels.py): the plain path."""
    return bool(os.environ.get("HYDROSIM_NO_JIT"))


def step_function():
    """The valve-cylinder step the sample pipeline calls: the compiled kernel, or :func:`_step_entry` as Python."""
    kernel = jit_kernel()
    return kernel if kernel is not None else _step_entry


def jit_kernel():
    """The numba-compiled step kernel, built on first use (None if numba is missing or failed)."""
    global _jit_kernel, _jit_error, jit_setup_seconds
    if _jit_kernel is not None or _jit_error is not None:
        return _jit_kernel
    t0 = time.perf_counter()
    from controllers import jit as project_jit  # sets numba's cache directory (no stale compiled code)

    if not project_jit.JIT:
        _jit_error = "numba not importable (or HYDROSIM_NO_JIT is set)"
        return None
    try:
        import numba
        from numba.extending import register_jitable

        for f in _KERNEL_CALLEES:
            register_jitable(f)
        try:
            kernel = numba.njit(_SIG, cache=project_jit.CACHE_DIR is not None)(_step_entry)
        except RuntimeError:  # no writable cache location
            kernel = numba.njit(_SIG)(_step_entry)
    except Exception as exc:  # noqa: BLE001 - fall back to the plain path, but say so
        _jit_error = f"numba could not compile the valve-cylinder kernel: {exc}"
        warnings.warn(f"{_jit_error}; using the plain Python path", RuntimeWarning, stacklevel=3)
        return None
    _jit_kernel = kernel
    jit_setup_seconds = time.perf_counter() - t0
    return kernel


# ================================================================================================
# Equilibrium and linearisation
# ================================================================================================


def _steady_pressures(params: ValveCylinderParams, k: _Consts, x: float, v: float, y: float,
                      guess: tuple[float, float] | None = None) -> tuple[float, float]:
    """Pressures with zero net chamber flows (p1' = p2' = 0) at spool x and piston velocity v.

    2-D Newton on the net flows with backtracking; pressures kept above vacuum.
    """
    ps, pt = params.supply_pressure, params.tank_pressure
    p1, p2 = guess if guess is not None else (0.5 * (ps + pt), 0.5 * (ps + pt))
    floor = -params.atmospheric_pressure + 1.0
    ci = k.ci
    f = _net_flows(k, x, p1, p2, v)
    norm = math.hypot(f[0], f[1])
    for _ in range(200):
        n1, n2, g1, g2 = f
        det = g1 * g2 - ci * ci
        d1 = (n1 * g2 + ci * n2) / det
        d2 = (n2 * g1 + ci * n1) / det
        step = 1.0
        while True:
            q1 = max(p1 + step * d1, floor)
            q2 = max(p2 + step * d2, floor)
            fn = _net_flows(k, x, q1, q2, v)
            nn = math.hypot(fn[0], fn[1])
            if nn < norm or step < 1e-6:
                break
            step *= 0.5
        done = abs(q1 - p1) < 1e-10 * (abs(p1) + 1e5) and abs(q2 - p2) < 1e-10 * (abs(p2) + 1e5)
        p1, p2, f, norm = q1, q2, fn, nn
        if done or norm == 0.0:
            break
    scale = k.kv * math.sqrt(ps - pt) + (k.a1 + k.a2) * abs(v)
    if not norm <= 1e-8 * scale:
        raise ArithmeticError(f"steady-state pressures did not converge (x_v = {x!r}, v = {v!r})")
    return p1, p2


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
    k = _consts(params)
    a1, a2 = params.bore_area, params.rod_side_area
    target = load_force + friction_force(params, v)

    def force_at(x: float, guess=None):
        try:
            p1, p2 = _steady_pressures(params, k, x, v, y, guess)
        except ArithmeticError:
            if v == 0.0:
                raise
            # no steady state: the expanding chamber would need less than vacuum (force beyond any value)
            return (-math.inf if v > 0 else math.inf), guess
        return a1 * p1 - a2 * p2 - target, (p1, p2)

    lo, hi = -params.spool_limit, params.spool_limit
    flo, _ = force_at(lo)
    fhi, _ = force_at(hi)
    if not flo <= 0.0 <= fhi:
        raise ValueError(f"load_force: expected within [{flo + load_force:.6g}, {fhi + load_force:.6g}] N "
                         f"(reachable with |x_v| <= {params.spool_limit}), got {load_force!r}")
    guess = None
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        fm, pm = force_at(mid, guess)
        guess = pm
        if fm > 0.0:
            hi = mid
        else:
            lo = mid
        if hi - lo < 1e-14:
            break
    x0 = 0.5 * (lo + hi)
    p1, p2 = _steady_pressures(params, k, x0, v, y, guess)
    return Equilibrium(x0, p1, p2)


def no_load_speed(params: ValveCylinderParams, x_v: float = 1.0, y: float | None = None) -> float:
    """Steady piston velocity (m/s) at which the cylinder delivers zero force with the spool held at x_v.

    Friction included, pressures settled, at piston position y (default mid-stroke): the flow-limited
    speed of the unloaded cylinder (its sign is that of the motion, positive extends).
    """
    y = 0.5 * params.stroke if y is None else y
    k = _consts(params)
    a1, a2 = params.bore_area, params.rod_side_area

    def force(v: float) -> float:
        try:
            p1, p2 = _steady_pressures(params, k, x_v, v, y)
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
    k = _consts(params)
    a1, a2 = params.bore_area, params.rod_side_area
    ci, ce = params.cross_leakage, params.external_leakage
    v1, v2 = chamber_volumes(params, y)
    pa, e, air = params.atmospheric_pressure, params.bulk_modulus, params.air_fraction
    beta1, beta2 = bulk_modulus(p1, e, air, pa), bulk_modulus(p2, e, air, pa)
    n = _net_flows(k, x0, p1, p2, 0.0)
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


# ================================================================================================
# The stateful valve-cylinder
# ================================================================================================


@dataclass
class EventCounts:
    """Event counters of a :class:`ValveCylinder` (steps are calls of :meth:`ValveCylinder.step`)."""

    steps: int = 0
    saturated_steps: int = 0
    """Steps whose command |x_cmd| exceeded ``spool_limit`` (clamped)."""
    cavitation_steps: int = 0
    """Steps ending with a chamber below ``cavitation_pressure`` (absolute)."""
    stop_hits: int = 0
    """Transitions into end-stop contact (y outside [0, stroke] at a step, not at the previous one)."""


def _state_slot(index: int, doc: str) -> property:
    def get(self) -> float:
        return float(self._s[index])

    def set(self, value: float) -> None:
        self._s[index] = float(value)
        self._refresh_flows()

    return property(get, set, doc=doc)


class ValveCylinder:
    """The valve-cylinder state (x_v, x_v' (1/s), p1, p2 (Pa gauge)), its discrete integration and outputs.

    ``ValveCylinder(params, y)`` resets at piston position y (default mid-stroke) holding zero force.
    Per physics step of the host (MuJoCo): ``step(dt, y, v, x_cmd)`` then apply ``force(y, v)``, with the
    y, v of the start of that physics step. Event counters are in :attr:`counts`. See the module docstring
    for the equations, the scheme and the coupling.

    ``jit``: run :meth:`step` through the numba-compiled kernel (True; RuntimeError if numba is missing),
    the plain Python one (False) or the compiled one when numba imports and HYDROSIM_NO_JIT is not set
    (None, the default). Both run the same functions (:func:`_step_core`) and agree to rounding;
    :attr:`jit` tells which one this instance uses.
    """

    x_v = _state_slot(_S_X, "Spool position (normalised).")
    x_v_dot = _state_slot(_S_W, "Spool velocity, 1/s.")
    p1 = _state_slot(_S_P1, "Bore-side pressure, Pa gauge.")
    p2 = _state_slot(_S_P2, "Rod-side pressure, Pa gauge.")

    def __init__(self, params: ValveCylinderParams | None = None, y: float | None = None,
                 load_force: float = 0.0, *, jit: bool | None = None):
        p = params if params is not None else ValveCylinderParams()
        consts = self._compile_params(p)
        kernel = None
        if jit or (jit is None and not _jit_disabled_by_env()):
            kernel = jit_kernel()
            if kernel is None and jit:
                raise RuntimeError(f"jit=True: {_jit_error}")
        #: True if :meth:`step` runs the numba-compiled kernel, False on the plain Python path
        self.jit = kernel is not None
        # the state and constants live in two float64 vectors (slots _S_*; the _Consts fields then the _C_*
        # constants) that the compiled sample pipeline steps in place (:attr:`storage`)
        self._s = np.zeros(_S_SIZE)
        self._c = np.array(list(self._k) + consts, dtype=np.float64)
        self._tol_slot = _N_CONSTS + _C_TOL
        self._run = functools.partial(kernel if kernel is not None else _step_entry, self._s, self._c)
        self._dt = None  # the step the plan in self._s is for
        self._fcache = (None, None, None)  # (y, v, force(y, v)) of the last step
        self.reset(0.5 * p.stroke if y is None else y, load_force=load_force)

    def _compile_params(self, p: ValveCylinderParams, tolerance: float = 1e-3) -> list[float]:
        """Set the derived constants of ``p`` on the instance; return the _C_* constants (a list)."""
        self.params = p
        self._k = _consts(p)
        self._fric = _friction_consts(p)
        self._stop = (p.stroke, p.stop_stiffness, p.stop_damping, p.stop_transition)
        self._a1, self._a2 = p.bore_area, p.rod_side_area
        self._lim = p.spool_limit
        self._wv, self._zv = p.spool_omega, p.spool_damping
        #: the hydraulic sub-step bound, s: min(max_substep, 2/lambda_max)
        self.max_substep = min(p.max_substep, 2.0 / _lambda_bound(p))
        pfloor = -p.atmospheric_pressure + _P_ABS_FLOOR
        # below this absolute pressure (2 sqrt(a pa E), 2.2 bar for the defaults, where beta is 0.8 E) the
        # pressure step is taken in Psi; 0 without air (never)
        slow = 2.0 * math.sqrt(self._k.c2)
        self._pcav = p.cavitation_pressure - p.atmospheric_pressure
        consts = [0.0] * _C_SIZE
        consts[_C_AMP:_C_FV + 1] = self._fric
        consts[_C_STROKE:_C_DELTA + 1] = self._stop
        consts[_C_PFLOOR], consts[_C_SLOW], consts[_C_PCAV] = pfloor, slow, self._pcav
        consts[_C_TOL], consts[_C_PCR] = tolerance, p.transition_pressure
        return consts

    def set_params(self, params: ValveCylinderParams) -> None:
        """Swap the parameters mid-run (e.g. a fault: supply drop, leakage, friction), keeping the state.

        The constants are rebuilt in place (the compiled kernel is unchanged); the sub-step plan is redone
        at the next :meth:`step`. The state (spool, pressures, counters) is kept as it is.
        """
        consts = self._compile_params(params, self.sync_tolerance)
        self._c[:] = np.array(list(self._k) + consts, dtype=np.float64)
        self._dt = None
        self._fcache = (None, None, None)

    # -- state -----------------------------------------------------------------------------------
    @property
    def storage(self) -> tuple[np.ndarray, np.ndarray]:
        """(state, constants): the two float64 vectors one step works on in place (see :func:`step_entry`).

        The sample pipeline (:mod:`hydrosim.core.pipeline`) steps the cylinder through them; :meth:`plan` must
        have been called for the physics step first. Changing the parameters (:meth:`set_params`) rewrites
        the constants in place, so a holder of these vectors sees the change."""
        return self._s, self._c

    def use_storage(self, state: np.ndarray, consts: np.ndarray) -> None:
        """Move the state and constants into the given float64 vectors (e.g. rows of the pipeline's arrays);
        from then on this cylinder and their holder share them."""
        state[:] = self._s
        consts[:] = self._c
        self._s, self._c = state, consts
        kernel = self._run.func
        self._run = functools.partial(kernel, self._s, self._c)

    def plan(self, dt: float) -> None:
        """Prepare the sub-step plan for physics steps of ``dt`` s (done by :meth:`step` when dt changes)."""
        if dt != self._dt:
            self._set_plan(dt)

    @property
    def sync_tolerance(self) -> float:
        """Largest |y - y_predicted| (m) fed back as displacement; larger jumps re-synchronise silently."""
        return float(self._c[self._tol_slot])

    @sync_tolerance.setter
    def sync_tolerance(self, value: float) -> None:
        self._c[self._tol_slot] = float(value)

    def reset(self, y: float, v: float = 0.0, x_v: float | None = None, load_force: float = 0.0) -> Equilibrium:
        """Reset to the steady state at piston position y (m) and velocity v (m/s); zero the counters.

        With ``x_v`` None the spool is put at the offset holding ``load_force`` (N; with v != 0: the steady
        flow state delivering it) and the pressures at the matching equilibrium; with ``x_v`` given the
        spool is put there and the pressures settle for that spool (p1' = p2' = 0, any force). x_v' = 0.
        Returns the (x0, p1, p2) used.
        """
        p = self.params
        if x_v is None:
            eq = holding_equilibrium(p, y, load_force, v)
        else:
            p1, p2 = _steady_pressures(p, self._k, float(x_v), v, y)
            eq = Equilibrium(float(x_v), p1, p2)
        s = self._s
        s[_S_X], s[_S_W], s[_S_P1], s[_S_P2] = eq.x0, 0.0, eq.p1, eq.p2
        s[_S_STEPS] = s[_S_SAT] = s[_S_CAV] = s[_S_HITS] = 0.0
        s[_S_Y], s[_S_V], s[_S_XCMD] = float(y), float(v), eq.x0
        s[_S_CONTACT] = 0.0 if 0.0 <= y <= p.stroke else 1.0
        s[_S_HAS_PRED] = s[_S_DIVERGED] = 0.0
        s[_S_FH] = self._a1 * eq.p1 - self._a2 * eq.p2
        self._refresh_flows()
        return eq

    def _refresh_flows(self) -> None:
        """After the state was set from outside the kernel: the valve flows, the outputs, no cached force."""
        s = self._s
        x, p1, p2 = float(s[_S_X]), float(s[_S_P1]), float(s[_S_P2])
        qa, qb = valve_flows(self.params, x, p1, p2)
        s[_S_QA], s[_S_QB] = qa, qb
        self._fcache = (None, None, None)

    @property
    def state(self) -> tuple[float, float, float, float]:
        """(x_v, x_v', p1, p2)."""
        s = self._s
        return float(s[_S_X]), float(s[_S_W]), float(s[_S_P1]), float(s[_S_P2])

    def set_state(self, x_v: float, x_v_dot: float, p1: float, p2: float) -> None:
        """Set the hydraulic state (normalised, 1/s, Pa gauge, Pa gauge); the held force follows it."""
        s = self._s
        s[_S_X], s[_S_W], s[_S_P1], s[_S_P2] = float(x_v), float(x_v_dot), float(p1), float(p2)
        s[_S_FH] = self._a1 * float(p1) - self._a2 * float(p2)
        s[_S_HAS_PRED] = 0.0
        self._refresh_flows()

    @property
    def counts(self) -> EventCounts:
        """The event counters (a snapshot: read it again after further steps)."""
        s = self._s
        return EventCounts(int(s[_S_STEPS]), int(s[_S_SAT]), int(s[_S_CAV]), int(s[_S_HITS]))

    @counts.setter
    def counts(self, value: EventCounts) -> None:
        s = self._s
        s[_S_STEPS], s[_S_SAT] = float(value.steps), float(value.saturated_steps)
        s[_S_CAV], s[_S_HITS] = float(value.cavitation_steps), float(value.stop_hits)

    def _set_plan(self, dt: float) -> None:
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f"dt: expected a finite number > 0 s, got {dt!r}")
        n = max(1, math.ceil(dt / self.max_substep - 1e-9))
        h = dt / n
        s = self._s
        s[_S_N], s[_S_H] = float(n), h
        s[_S_F11], s[_S_F12], s[_S_F21], s[_S_F22] = spool_transition(self._wv, self._zv, h)
        self._dt = dt

    def step(self, dt: float, y: float, v: float, x_cmd: float) -> None:
        """Advance the hydraulic state over dt (s) with y (m), v (m/s) at the start of the step.

        The piston moves as y + v*tau inside the step; the command x_cmd (normalised) is clamped to
        +-spool_limit and held. Updates the event counters. The work is :func:`_step_core` (compiled by
        numba when :attr:`jit`), which also evaluates :meth:`force` at this y, v and the valve flows.
        """
        if dt != self._dt:
            self._set_plan(dt)
        if x_cmd != x_cmd:
            raise ValueError(f"x_cmd: expected a number, got {x_cmd!r}")
        if self.jit:
            out = self._run(dt, y, v, x_cmd)
        else:  # numpy scalars warn where floats would not: the compiled path does not either
            with np.errstate(all="ignore"):
                out = self._run(dt, y, v, x_cmd)
        f = out[0]
        if f != f and self._s[_S_DIVERGED]:
            s = self._s
            s[_S_DIVERGED] = 0.0
            raise ArithmeticError(f"hydraulic state diverged (p1 = {float(s[_S_DP1])!r}, p2 = {float(s[_S_DP2])!r})")
        self._fcache = (y, v, f)

    def resync(self) -> None:
        """Forget the predicted piston position (call after moving the piston outside the dynamics)."""
        self._s[_S_HAS_PRED] = 0.0

    # -- outputs ---------------------------------------------------------------------------------
    def force(self, y: float, v: float) -> float:
        """Force to apply over the physics step just advanced by :meth:`step`, N (positive extends).

        F = A1 p1 - A2 p2 - F_f(v) + F_stop(y, v), the hydraulic part with the pressures at the START of
        that step (held), friction and stop at the given y (m), v (m/s) (the start of the step too). With
        the host's semi-implicit Euler this is the consistent sampling: the oil column acts as a spring
        on y_n (no artificial damping; end-of-step pressures would add about k_h*dt, +5 % on the hydraulic
        damping of the elbow at 1 ms). A spool command reaches the force one physics step later.
        (:meth:`step` already evaluated it at its own y, v: that value is returned for those.)
        """
        fy, fv, f = self._fcache
        if y == fy and v == fv:
            return f
        return float(self._s[_S_FH]) - _friction(v, *self._fric) + _stop(y, v, *self._stop)

    @property
    def held_hydraulic_force(self) -> float:
        """A1 p1 - A2 p2 at the start of the last step (what :meth:`force` applies), N."""
        return float(self._s[_S_FH])

    def flows(self) -> tuple[float, float]:
        """Valve flows (Q_A, Q_B) into the chambers at the current spool and pressures, m^3/s."""
        return float(self._s[_S_QA]), float(self._s[_S_QB])

    def signals(self) -> dict[str, float | bool]:
        """Signals after the last :meth:`step` (friction and stop at its y, v).

        Keys: x_v, x_v_dot (1/s), x_cmd (as given), p1, p2 (Pa gauge), Q_A, Q_B (m^3/s, valve flows),
        friction_force, stop_force, hydraulic_force (A1 p1 - A2 p2 now), applied_force (what
        :meth:`force` returns), all N; cavitating (a chamber below ``cavitation_pressure`` absolute),
        spool_saturated (|x_cmd| > spool_limit).
        """
        x_v, x_v_dot, p1, p2 = self.state
        s = self._s
        y, v, x_cmd, fh = float(s[_S_Y]), float(s[_S_V]), float(s[_S_XCMD]), float(s[_S_FH])
        qa, qb = self.flows()
        ff = _friction(v, *self._fric)
        fs = _stop(y, v, *self._stop)
        pc = self._pcav
        return {
            "x_v": x_v,
            "x_v_dot": x_v_dot,
            "x_cmd": x_cmd,
            "p1": p1,
            "p2": p2,
            "Q_A": qa,
            "Q_B": qb,
            "friction_force": ff,
            "stop_force": fs,
            "hydraulic_force": self._a1 * p1 - self._a2 * p2,
            "applied_force": fh - ff + fs,
            "cavitating": p1 < pc or p2 < pc,
            "spool_saturated": abs(x_cmd) > self._lim,
        }
