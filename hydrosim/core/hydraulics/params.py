"""The parameter set of the valve-cylinder: :class:`ValveCylinderParams`, its validation, the elbow and
shoulder sets, and the unit constants (:data:`LPM`, :data:`BAR`).

Pressures are gauge (Pa relative to ``atmospheric_pressure``) unless a field says absolute; the spool range
is normalised (1 = full opening). The conventions and equations the fields enter are in
:mod:`hydrosim.core.hydraulics.physics`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from controllers.keys import check_known

#: 1 L/min in m^3/s.
LPM = 1e-3 / 60.0
#: 1 bar in Pa.
BAR = 1e5
#: the stiffest "fluid" accepted, Pa (diamond's bulk modulus is 4.4e11 Pa)
MAX_BULK_MODULUS = 1e12


class ParamError(ValueError):
    """An invalid valve-cylinder parameter: ``key`` (the field's name) and what was ``expected``."""

    def __init__(self, key: str, expected: str):
        super().__init__(f"{key}: {expected}")
        self.key = key
        self.expected = expected



def cylinder_areas(bore: float, rod: float) -> tuple[float, float]:
    """Bore area A1 and annulus (rod-side) area A2, m^2, from the bore and rod diameters (m)."""
    a1 = math.pi / 4.0 * bore * bore
    return a1, a1 - math.pi / 4.0 * rod * rod


_ELBOW_A1, _ELBOW_A2 = cylinder_areas(0.063, 0.036)


@dataclass(frozen=True)
class ValveCylinderParams:
    """Parameters of a servo valve + single-rod cylinder, SI units. Defaults: the elbow (docs/valve_cylinder.md).

    Pressures are gauge (Pa above ``atmospheric_pressure``) unless a field says absolute.
    The defaults are the table "A parameter set whose linearisation gives the paper's Table 1"
    (63/36 mm bore/rod, 0.47 m stroke); :meth:`shoulder` gives a cylinder sized for the shoulder.
    """

    supply_pressure: float = 210e5
    """Ps, supply pressure, Pa (gauge)."""
    tank_pressure: float = 3e5
    """Pt, tank (return) pressure, Pa (gauge)."""
    bulk_modulus: float = 1.2e9
    """E, bulk modulus of the air-free fluid, Pa, 0 < E <= 1e12 (no fluid is stiffer than a solid; the run's
    sub-step count, which a stiff oil column raises, is bounded at load: docs/hydraulics.md)."""
    air_fraction: float = 1e-4
    """a, volume fraction of entrained air at atmospheric pressure (dimensionless, 0 <= a < 1)."""
    atmospheric_pressure: float = 1.01325e5
    """pa, atmospheric pressure, Pa (absolute); vacuum is p = -pa."""
    transition_pressure: float = 2e5
    """p_cr, orifice laminar-turbulent transition pressure of the regularisation, Pa (> 0)."""
    dead_volume_a: float = 0.25e-3
    """V01, bore-side volume at y = 0 (cylinder end + hose), m^3, >= ``min_volume``."""
    dead_volume_b: float = 0.25e-3
    """V02, rod-side volume at y = stroke (cylinder end + hose), m^3, >= ``min_volume``."""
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
    dead_band: float = 0.0
    """Dead band of the spool (an overlap on every metering edge), fraction of the full spool stroke, >= 0:
    the openings see x - d for x > d, x + d for x < -d, 0 in between (0 = off). The holding spool position
    |x0| + d must lie inside the spool range (checked when the run starts)."""
    hysteresis: float = 0.0
    """Hysteresis of the spool, fraction of the full spool stroke, >= 0: a play of this width between the
    spool and the opening it sets (the opening follows only when the spool is more than half of it away;
    0 = off)."""
    cavitation_pressure: float = 0.5e5
    """Chamber pressure below which the chamber counts as cavitating, Pa ABSOLUTE (0.5 bar)."""
    max_substep: float = 0.5e-3
    """Largest hydraulic sub-step of :meth:`ValveCylinder.step`, s (the stability bound 2/lambda_max
    may make it smaller; a run's sub-steps, all valves, are at most 2e8: checked at load)."""

    def __post_init__(self):
        self.validate()

    # -- validation ------------------------------------------------------------------------------
    def validate(self) -> None:
        """Raise ``ValueError("<field>: expected ...")`` for the first invalid field."""
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParamError(f.name, f"expected a finite number, got {value!r}")
            if not math.isfinite(value):
                raise ParamError(f.name, f"expected a finite number, got {value!r}")

        def need(ok: bool, name: str, what: str) -> None:
            if not ok:
                raise ParamError(name, f"expected {what}, got {getattr(self, name)!r}")

        need(self.atmospheric_pressure > 0, "atmospheric_pressure", "> 0 Pa (absolute)")
        need(self.tank_pressure > -self.atmospheric_pressure, "tank_pressure",
             "> -atmospheric_pressure (above vacuum, Pa gauge)")
        need(self.supply_pressure > self.tank_pressure, "supply_pressure", f"> tank_pressure ({self.tank_pressure} Pa)")
        need(self.bulk_modulus > 0, "bulk_modulus", "> 0 Pa")
        need(0 <= self.air_fraction < 1, "air_fraction", "0 <= air_fraction < 1")
        need(self.transition_pressure > 0, "transition_pressure", "> 0 Pa")
        need(self.min_volume > 0, "min_volume", "> 0 m^3")
        # below the volume floor a chamber is the floor anyway, and its oil column as stiff as it gets
        need(self.dead_volume_a >= self.min_volume, "dead_volume_a", f">= min_volume ({self.min_volume} m^3)")
        need(self.dead_volume_b >= self.min_volume, "dead_volume_b", f">= min_volume ({self.min_volume} m^3)")
        need(self.bulk_modulus <= MAX_BULK_MODULUS, "bulk_modulus",
             f"<= {MAX_BULK_MODULUS:g} Pa (stiffer than any solid: not a fluid)")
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
        lim = self.spool_limit
        need(0 <= self.dead_band < lim, "dead_band", f"0 <= dead_band < spool_limit ({lim}) (of the stroke)")
        need(0 <= self.hysteresis < lim, "hysteresis", f"0 <= hysteresis < spool_limit ({lim}) (of the stroke)")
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
        """The elbow (link three) cylinder (docs/valve_cylinder.md): the defaults, with ``overrides``."""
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
        An unknown key raises ``ParamError("<key>: unknown parameter ...")`` (:func:`controllers.keys.check_known`).
        """
        extra = ("bore_diameter", "rod_diameter")
        check_known(values, [*(f.name for f in fields(cls)), *extra], ParamError, "parameter")
        kw = {k: v for k, v in values.items() if k not in extra}
        if any(k in values for k in extra):
            for k in extra:
                if k not in values:
                    raise ParamError(k, f"expected with {extra[1 - extra.index(k)]} (give both diameters)")
            for k in ("bore_area", "rod_side_area"):
                if k in values:
                    raise ParamError(k, "give either the areas or bore_diameter/rod_diameter, not both")
            for k in extra:
                d = values[k]
                if isinstance(d, bool) or not isinstance(d, (int, float)) or not math.isfinite(d) or d <= 0:
                    raise ParamError(k, f"expected a finite number > 0 m, got {d!r}")
            if values["rod_diameter"] >= values["bore_diameter"]:
                raise ParamError("rod_diameter", f"expected < bore_diameter, got {values['rod_diameter']!r}")
            kw["bore_area"], kw["rod_side_area"] = cylinder_areas(values["bore_diameter"], values["rod_diameter"])
        for k, v in kw.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ParamError(k, f"expected a finite number, got {v!r}")
        kw = {k: float(v) for k, v in kw.items()}
        return dataclasses.replace(base if base is not None else cls(), **kw)

    def to_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)
