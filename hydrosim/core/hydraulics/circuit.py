"""The hydraulic circuit: a power unit and the supply and return lines that every valve-driven joint shares.

Parameters (:class:`CircuitParams`, the scenario's ``[hydraulics]`` table), oil viscosity from the
temperature (:func:`walther_viscosity`), the node equations (:func:`circuit_rates`) and the discrete step
(:func:`circuit_substep`), all on floats and float64 vectors in the subset numba compiles. The sample
pipeline (:func:`hydrosim.core.hydraulics.coupling.circuit_step`) interleaves it with the valves' sub-steps. The
equations and the scheme are in docs/hydraulics.md.

Nodes and state ``z`` (slots ``Z_*``; pressures gauge, Pa):

- the power unit node U (pump outlet after its check valve, relief valve, accumulator port, manifold):
  p_U;
- the supply line U -> S, a lumped inertance and laminar resistance: flow Q_L;
- the valve supply node S (the hose's far end, every valve's P port): p_S;
- the return node R (every valve's T port, the relief's outlet, the return hose): p_R, drained to the tank
  (p_T) through a laminar resistance (filter, cooler);
- the accumulator's gas volume V_g, the pump's displacement fraction a (swash plate), the relief poppet's
  flow r (first-order poppet; unused when static).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from controllers.jit import jitable
from controllers.keys import check_known
from controllers.layout import Layout
from hydrosim.core.hydraulics.params import ParamError

#: kinematic viscosity of ISO VG 46 (cSt) at 40 and 100 degC, the two points of the Walther fit
VG46 = ((313.15, 46.0), (373.15, 6.8))
#: degrees Celsius to kelvin
KELVIN = 273.15

#: the circuit's state (the pump node's pressure, the line's flow, the supply and return pressures, the gas
#: volume, the swash plate, the relief's flow), then the flows at the end of the last sub-step (m^3/s) and the
#: event counters (steps)
CIRCUIT_STATE = Layout("circuit.state", (
    "p_pump", "Q_line", "p_supply", "p_return", "V_gas", "swash", "Q_relief_state",
    "Q_pump", "Q_relief", "Q_acc", "Q_valves_P", "Q_valves_T", "Q_return_tank",
    "steps", "relief_steps", "empty_steps", "limit_steps", "diverged"))
(Z_PU, Z_QL, Z_PS, Z_PR, Z_VG, Z_A, Z_R, C_QPUMP, C_QRELIEF, C_QACC, C_QP, C_QT, C_QRT, C_STEPS, C_RELIEF_STEPS,
 C_EMPTY_STEPS, C_LIMIT_STEPS, C_DIVERGED) = CIRCUIT_STATE.indices
NZ = CIRCUIT_STATE.index("Q_pump")  # the integrated state: the slots before the records
C_SIZE = len(CIRCUIT_STATE)

#: the circuit's constants (:meth:`CircuitParams.constants`)
CIRCUIT_CONSTANTS = Layout("circuit.constants", (
    "on", "pump", "q_fixed", "q_max", "p_comp", "dp_comp", "t_swash", "c_pump", "p_crack", "k_relief", "t_relief",
    "v0", "p0_abs", "n_poly", "k_acc", "v_eps", "v_pump", "v_supply", "v_return", "line_inertance",
    "line_resistance", "return_resistance", "p_tank", "bulk_modulus", "c1", "c2", "p_atm", "inv_kh", "gamma",
    "n_sub"))
(K_ON, K_PUMP, K_QFIX, K_QMAX, K_PC, K_DPC, K_TSW, K_CPUMP, K_PCRACK, K_KRV, K_TRV, K_V0, K_P0ABS, K_NPOLY, K_KACC,
 K_VEPS, K_VU, K_VS, K_VR, K_IL, K_RL, K_RRT, K_PT, K_E, K_C1, K_C2, K_PA, K_INVKH, K_GAMMA,
 K_NSUB) = CIRCUIT_CONSTANTS.indices
K_SIZE = len(CIRCUIT_CONSTANTS)

#: rows of the circuit's scratch array (columns: the NZ state slots): the step's matrix (I - h gamma J, one row per
#: state slot), the rates f, f at the perturbed state, the perturbed state, J (one row per slot), and the
#: valves' conductances gp, gt J was evaluated with (columns G_P, G_T)
CIRCUIT_WORK = Layout("circuit.work", (*(f"matrix_{r}" for r in range(NZ)), "f", "fp", "zp",
                                       *(f"jacobian_{r}" for r in range(NZ)), "conductances"))
W_F, W_FP, W_ZP, W_J, W_G = (CIRCUIT_WORK.index(n) for n in ("f", "fp", "zp", "jacobian_0", "conductances"))
G_P, G_T = 0, 1
WORK_ROWS = len(CIRCUIT_WORK)
#: the circuit's signals logged per row (trace columns circuit/<name>)
SIGNALS = ("p_supply", "p_return", "p_pump", "Q_pump", "Q_relief", "Q_acc", "Q_line", "Q_valves_P", "Q_valves_T",
           "Q_tank", "p_acc", "V_gas", "swash")
#: their rows of the pipeline's record (``CREC``)
SIGNAL_ROWS = Layout("circuit.signals", SIGNALS)


def walther_constants(points=VG46) -> tuple[float, float]:
    """(A, B) of ASTM D341: log10(log10(nu + 0.7)) = A - B log10(T), nu in cSt, T in K, through two points."""
    (t1, n1), (t2, n2) = points
    y1 = math.log10(math.log10(n1 + 0.7))
    y2 = math.log10(math.log10(n2 + 0.7))
    b = (y1 - y2) / (math.log10(t2) - math.log10(t1))
    return y1 + b * math.log10(t1), b


def walther_viscosity(temperature: float, points=VG46) -> float:
    """Kinematic viscosity (m^2/s) at ``temperature`` (K) by ASTM D341 (Walther) through ``points``."""
    a, b = walther_constants(points)
    nu_cst = 10.0 ** (10.0 ** (a - b * math.log10(temperature))) - 0.7
    return nu_cst * 1e-6


@dataclass(frozen=True)
class CircuitParams:
    """The ``[hydraulics]`` table: supply kind, power unit, lines and oil (SI units; pressures gauge, Pa).

    ``supply = "ideal"`` keeps every valve on its own constant ``supply_pressure`` (the other keys then only
    set the oil: temperature); ``"power_unit"`` builds the circuit of the module docstring.
    """

    supply: str = "ideal"
    """"ideal" (each valve's constant supply_pressure) or "power_unit"."""
    pump: str = "compensated"
    """"fixed" (fixed displacement, relief-limited) or "compensated" (pressure-compensated variable)."""
    pump_displacement: float = 40e-6
    """Fixed pump: displacement D, m^3/rev."""
    pump_speed: float = 25.0
    """Fixed pump: shaft speed n_p, rev/s (1500 rpm)."""
    pump_efficiency: float = 0.95
    """Fixed pump: volumetric efficiency eta_v (0, 1]."""
    pump_max_flow: float = 4.0e-3
    """Compensated pump: flow at full displacement Q_max, m^3/s."""
    compensator_pressure: float = 210e5
    """Compensated pump: p_c, full displacement below it, Pa."""
    compensator_band: float = 10e5
    """Compensated pump: dp_c, zero displacement at p_c + dp_c, Pa."""
    swash_time_constant: float = 0.03
    """Compensated pump: first-order swash-plate response tau_sw, s (> 0)."""
    pump_leakage: float = 1e-12
    """Case-drain leakage C_pump (Q_pump -= C_pump p_U), m^3/(s Pa), at the reference temperature."""
    relief_cracking_pressure: float = 230e5
    """Relief valve cracking pressure, Pa."""
    relief_full_pressure: float = 250e5
    """Relief valve pressure at its rated (full) flow, Pa (> cracking)."""
    relief_rated_flow: float = 4.0e-3
    """Relief valve flow at relief_full_pressure, m^3/s."""
    relief_time_constant: float = 0.0
    """First-order poppet response of the relief valve, s (0: static)."""
    accumulator_volume: float = 4e-3
    """Gas accumulator total (gas) volume V_0, m^3 (0: no accumulator)."""
    accumulator_precharge: float = 130e5
    """Precharge pressure p_0 (gauge), Pa."""
    polytropic_index: float = 1.4
    """Gas polytropic index n (1 isothermal .. 1.4 adiabatic)."""
    accumulator_conductance: float = 3e-9
    """Laminar conductance of the accumulator's connecting orifice K_acc, m^3/(s Pa)."""
    pump_volume: float = 0.3e-3
    """Oil volume of the power unit node U (manifold, half the supply hose), m^3."""
    supply_volume: float = 0.3e-3
    """Oil volume of the valve supply node S (half the supply hose, the valves' P galleries), m^3."""
    return_volume: float = 1.0e-3
    """Oil volume of the return node R, m^3."""
    line_length: float = 3.0
    """Supply hose length L, m (inertance rho L / A, laminar resistance 128 mu L / (pi d^4))."""
    line_diameter: float = 0.016
    """Supply hose bore d, m."""
    return_resistance: float = 2e7
    """Laminar resistance R -> tank R_RT (filter, cooler), Pa s/m^3, at the reference temperature."""
    tank_pressure: float = 3e5
    """Tank pressure p_T, Pa."""
    bulk_modulus: float = 1.2e9
    """E, bulk modulus of the air-free oil, Pa."""
    air_fraction: float = 1e-4
    """Entrained air at atmospheric pressure (as the valves), 0 <= a < 1."""
    atmospheric_pressure: float = 1.01325e5
    """pa, Pa absolute."""
    hose_stiffness: float = 2e9
    """K_hose, volumetric stiffness of the hoses (1/beta_e = 1/beta(p) + 1/K_hose), Pa."""
    oil_density: float = 870.0
    """rho, kg/m^3."""
    oil_temperature: float = 313.15
    """Oil temperature, K."""
    reference_temperature: float = 313.15
    """Temperature at which the valves' leakages, bleed and transition pressure (and the laminar
    resistances above) are given, K."""
    max_substep: float = 0.5e-3
    """Largest sub-step of the circuit and the valves it couples, s."""
    implicitness: float = 0.5
    """gamma of the circuit's linearly implicit step (0.5: midpoint, second order, as the valves' chambers;
    1: Rosenbrock-Euler, L-stable, first order)."""

    def __post_init__(self):
        self.validate()

    def validate(self) -> None:
        if self.supply not in ("ideal", "power_unit"):
            raise ParamError("supply", f'expected "ideal" or "power_unit", got {self.supply!r}')
        if self.pump not in ("fixed", "compensated"):
            raise ParamError("pump", f'expected "fixed" or "compensated", got {self.pump!r}')
        for f in fields(self):
            if f.name in ("supply", "pump"):
                continue
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ParamError(f.name, f"expected a finite number, got {value!r}")

        def need(ok: bool, name: str, what: str) -> None:
            if not ok:
                raise ParamError(name, f"expected {what}, got {getattr(self, name)!r}")

        for name, unit in (("pump_displacement", "m^3/rev"), ("pump_speed", "rev/s"), ("pump_max_flow", "m^3/s"),
                           ("compensator_band", "Pa"), ("swash_time_constant", "s"), ("relief_rated_flow", "m^3/s"),
                           ("pump_volume", "m^3"), ("supply_volume", "m^3"), ("return_volume", "m^3"),
                           ("line_length", "m"), ("line_diameter", "m"), ("return_resistance", "Pa s/m^3"),
                           ("bulk_modulus", "Pa"), ("atmospheric_pressure", "Pa"), ("hose_stiffness", "Pa"),
                           ("oil_density", "kg/m^3"), ("oil_temperature", "K"), ("reference_temperature", "K"),
                           ("max_substep", "s"), ("accumulator_conductance", "m^3/(s Pa)")):
            need(getattr(self, name) > 0, name, f"> 0 {unit}")
        for name, unit in (("pump_leakage", "m^3/(s Pa)"), ("relief_time_constant", "s"),
                           ("accumulator_volume", "m^3")):
            need(getattr(self, name) >= 0, name, f">= 0 {unit}")
        need(0 < self.pump_efficiency <= 1, "pump_efficiency", "0 < eta_v <= 1")
        need(self.tank_pressure > -self.atmospheric_pressure, "tank_pressure", "> -atmospheric_pressure (Pa gauge)")
        need(self.compensator_pressure > self.tank_pressure, "compensator_pressure",
             f"> tank_pressure ({self.tank_pressure} Pa)")
        need(self.relief_cracking_pressure > self.tank_pressure, "relief_cracking_pressure",
             f"> tank_pressure ({self.tank_pressure} Pa)")
        need(self.relief_full_pressure > self.relief_cracking_pressure, "relief_full_pressure",
             f"> relief_cracking_pressure ({self.relief_cracking_pressure} Pa)")
        need(self.accumulator_precharge > -self.atmospheric_pressure, "accumulator_precharge",
             "> -atmospheric_pressure (Pa gauge)")
        need(1.0 <= self.polytropic_index <= 1.67, "polytropic_index", "1 <= n <= 1.67")
        need(0 <= self.air_fraction < 1, "air_fraction", "0 <= air_fraction < 1")
        need(200.0 <= self.oil_temperature <= 450.0, "oil_temperature", "200 <= T <= 450 K")
        need(200.0 <= self.reference_temperature <= 450.0, "reference_temperature", "200 <= T <= 450 K")
        need(0.5 <= self.implicitness <= 1.0, "implicitness", "0.5 <= gamma <= 1")

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> CircuitParams:
        check_known(values, [f.name for f in fields(cls)], ParamError, "parameter")  # controllers.keys
        kw = {}
        for k, v in values.items():
            if k in ("supply", "pump"):
                if not isinstance(v, str):
                    raise ParamError(k, f"expected a string, got {v!r}")
                kw[k] = v
            elif isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ParamError(k, f"expected a finite number, got {v!r}")
            else:
                kw[k] = float(v)
        return cls(**kw)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    # -- derived ---------------------------------------------------------------------------------------
    @property
    def ideal(self) -> bool:
        return self.supply == "ideal"

    @property
    def viscosity_ratio(self) -> float:
        """mu(T)/mu(T_ref) (the density is taken constant): 1.0 exactly at the reference temperature."""
        if self.oil_temperature == self.reference_temperature:
            return 1.0
        return walther_viscosity(self.oil_temperature) / walther_viscosity(self.reference_temperature)

    @property
    def line_area(self) -> float:
        return math.pi / 4.0 * self.line_diameter ** 2

    @property
    def line_inertance(self) -> float:
        """I = rho L / A, Pa s^2/m^3."""
        return self.oil_density * self.line_length / self.line_area

    @property
    def line_resistance(self) -> float:
        """Laminar (Hagen-Poiseuille) R = 128 mu L / (pi d^4) at the oil temperature, Pa s/m^3."""
        mu = self.oil_density * walther_viscosity(self.oil_temperature)
        return 128.0 * mu * self.line_length / (math.pi * self.line_diameter ** 4)

    @property
    def relief_gradient(self) -> float:
        """K_rv = Q_rated / (p_full - p_crack), m^3/(s Pa)."""
        return self.relief_rated_flow / (self.relief_full_pressure - self.relief_cracking_pressure)

    @property
    def fixed_flow(self) -> float:
        """D n eta_v, m^3/s."""
        return self.pump_displacement * self.pump_speed * self.pump_efficiency

    def constants(self, n_sub: int) -> np.ndarray:
        """The constants vector (slots K_*) for ``n_sub`` sub-steps per physics step."""
        k = np.zeros(K_SIZE)
        r = self.viscosity_ratio
        pa = self.atmospheric_pressure
        k[K_ON] = 0.0 if self.ideal else 1.0
        k[K_PUMP] = 1.0 if self.pump == "compensated" else 0.0
        k[K_QFIX] = self.fixed_flow
        k[K_QMAX] = self.pump_max_flow
        k[K_PC], k[K_DPC], k[K_TSW] = self.compensator_pressure, self.compensator_band, self.swash_time_constant
        k[K_CPUMP] = self.pump_leakage / r
        k[K_PCRACK], k[K_KRV], k[K_TRV] = self.relief_cracking_pressure, self.relief_gradient, \
            self.relief_time_constant
        k[K_V0] = self.accumulator_volume
        k[K_P0ABS] = self.accumulator_precharge + pa
        k[K_NPOLY] = self.polytropic_index
        k[K_KACC] = self.accumulator_conductance / r if self.accumulator_volume > 0 else 0.0
        k[K_VEPS] = 1e-3 * self.accumulator_volume
        k[K_VU], k[K_VS], k[K_VR] = self.pump_volume, self.supply_volume, self.return_volume
        k[K_IL], k[K_RL] = self.line_inertance, self.line_resistance
        k[K_RRT] = self.return_resistance * r
        k[K_PT] = self.tank_pressure
        k[K_E] = self.bulk_modulus
        k[K_C1] = self.air_fraction * pa
        k[K_C2] = self.air_fraction * pa * self.bulk_modulus
        k[K_PA] = pa
        k[K_INVKH] = 1.0 / self.hose_stiffness
        k[K_GAMMA] = self.implicitness
        k[K_NSUB] = float(n_sub)
        return k


# -- the equations ---------------------------------------------------------------------------------------
@jitable
def effective_bulk_modulus(p, e, c1, c2, pa, inv_kh):
    """beta_e(p): the entrained-air bulk modulus in series with the hose: 1/beta_e = 1/beta(p) + 1/K_hose."""
    s = pa + p
    if s <= 0.0:
        return 0.0
    b = e * s * (s + c1) / (s * s + c2)
    return b / (1.0 + b * inv_kh)


@jitable
def gas_pressure(vg, k):
    """Accumulator gas pressure (gauge, Pa) at gas volume vg: p_0 (V_0/V_g)^n (absolute)."""
    return k[K_P0ABS] * (k[K_V0] / vg) ** k[K_NPOLY] - k[K_PA]


@jitable
def element_flows(z, k):
    """(Q_pump, Q_relief, Q_acc, relief target, swash target) at the state z."""
    pu = z[Z_PU]
    if k[K_PUMP] != 0.0:
        qpump = z[Z_A] * k[K_QMAX] - k[K_CPUMP] * pu
        acmd = (k[K_PC] + k[K_DPC] - pu) / k[K_DPC]
        acmd = 0.0 if acmd < 0.0 else (1.0 if acmd > 1.0 else acmd)
    else:
        qpump = k[K_QFIX] - k[K_CPUMP] * pu
        acmd = 1.0
    if qpump < 0.0:  # the check valve at the pump outlet
        qpump = 0.0
    d = pu - k[K_PCRACK]
    target = k[K_KRV] * d if d > 0.0 else 0.0
    if k[K_TRV] > 0.0:
        qrel = z[Z_R] if z[Z_R] > 0.0 else 0.0
    else:
        qrel = target
    qacc = 0.0
    if k[K_KACC] > 0.0:
        vg = z[Z_VG]
        qacc = k[K_KACC] * (pu - gas_pressure(vg, k))
        if qacc < 0.0:  # discharging: the bladder closes the port as the oil runs out
            oil = k[K_V0] - vg
            f = oil / k[K_VEPS]
            f = 0.0 if f < 0.0 else (1.0 if f > 1.0 else f)
            qacc *= f
    return qpump, qrel, qacc, target, acmd


@jitable
def circuit_rates(z, k, qp, gp, ps0, qt, gt, pt0, out):
    """The rates of z into ``out``; the valves' P-port flow qp + gp (p_S - ps0) and T-port flow
    qt + gt (p_R - pt0) (linearised about the sub-step's start)."""
    qpump, qrel, qacc, target, acmd = element_flows(z, k)
    e, c1, c2, pa, ik = k[K_E], k[K_C1], k[K_C2], k[K_PA], k[K_INVKH]
    pu, ql, ps, pr = z[Z_PU], z[Z_QL], z[Z_PS], z[Z_PR]
    out[Z_PU] = effective_bulk_modulus(pu, e, c1, c2, pa, ik) / k[K_VU] * (qpump - qrel - qacc - ql)
    out[Z_QL] = (pu - ps - k[K_RL] * ql) / k[K_IL]
    out[Z_PS] = effective_bulk_modulus(ps, e, c1, c2, pa, ik) / k[K_VS] * (ql - qp - gp * (ps - ps0))
    out[Z_PR] = effective_bulk_modulus(pr, e, c1, c2, pa, ik) / k[K_VR] * (
        qt + gt * (pr - pt0) + qrel - (pr - k[K_PT]) / k[K_RRT])
    out[Z_VG] = -qacc
    out[Z_A] = (acmd - z[Z_A]) / k[K_TSW] if k[K_PUMP] != 0.0 else 0.0
    out[Z_R] = (target - z[Z_R]) / k[K_TRV] if k[K_TRV] > 0.0 else 0.0


@jitable
def _solve(a, b, n):
    """Solve a x = b in place (b becomes x) by Gaussian elimination with partial pivoting; a is destroyed."""
    for col in range(n):
        piv = col
        big = abs(a[col, col])
        for r in range(col + 1, n):
            if abs(a[r, col]) > big:
                big = abs(a[r, col])
                piv = r
        if piv != col:
            for c in range(n):
                tmp = a[col, c]
                a[col, c] = a[piv, c]
                a[piv, c] = tmp
            tmp = b[col]
            b[col] = b[piv]
            b[piv] = tmp
        d = a[col, col]
        for r in range(col + 1, n):
            m = a[r, col] / d
            if m != 0.0:
                for c in range(col, n):
                    a[r, c] -= m * a[col, c]
                b[r] -= m * b[col]
    for r in range(n - 1, -1, -1):
        acc = b[r]
        for c in range(r + 1, n):
            acc -= a[r, c] * b[c]
        b[r] = acc / a[r, r]


@jitable
def circuit_substep(z, k, h, qp, gp, qt, gt, W, fresh, d00=0.0, d01=0.0, d10=0.0, d11=0.0, r0=0.0, r1=0.0):
    """One linearly implicit step of the circuit over h: z += (I - gamma h J)^-1 h f(z), the valves' flows
    linearised in p_S, p_R. J by forward differences of :func:`circuit_rates`, evaluated when ``fresh`` (the
    first sub-step of a physics step) and kept for the others but for the valves' conductances (updated at
    every sub-step: the coupling stays implicit). W: (2 NZ + 4, NZ) scratch (rows 2 NZ + 3: gp, gt of J).
    The valves' chambers are coupled in (a Schur complement of the block step): their uncoupled increments
    enter through r = C dp0 and their response to the node pressures through D = C A^-1 B (the pipeline's
    circuit_step; C the edge slopes, without the nodes' beta/V, which are applied here).
    Pressures are floored just above vacuum, the gas volume kept in (0, V_0], a in [0, 1]."""
    ps0, pt0 = z[Z_PS], z[Z_PR]
    f = W[W_F]
    fp = W[W_FP]
    zp = W[W_ZP]
    J = W[W_J: W_J + NZ]
    circuit_rates(z, k, qp, gp, ps0, qt, gt, pt0, f)
    if fresh:
        for j in range(NZ):
            zp[j] = z[j]
        for j in range(NZ):
            zj = z[j]
            if ((j == Z_R and k[K_TRV] == 0.0) or (j == Z_A and k[K_PUMP] == 0.0)
                    or (j == Z_VG and k[K_KACC] == 0.0)):  # a state without dynamics: nothing depends on it
                for r in range(NZ):
                    J[r, j] = 0.0
                continue
            if j == Z_PU or j == Z_PS or j == Z_PR:
                dz = 1e-7 * abs(zj) + 1.0
            elif j == Z_A:
                dz = 1e-7
            else:
                dz = 1e-7 * abs(zj) + 1e-12
            zp[j] = zj + dz
            circuit_rates(zp, k, qp, gp, ps0, qt, gt, pt0, fp)
            zp[j] = zj
            for r in range(NZ):
                J[r, j] = (fp[r] - f[r]) / dz
        W[W_G, G_P] = gp
        W[W_G, G_T] = gt
    else:  # the valves' conductances of this sub-step
        e, c1, c2, pa, ik = k[K_E], k[K_C1], k[K_C2], k[K_PA], k[K_INVKH]
        J[Z_PS, Z_PS] -= effective_bulk_modulus(ps0, e, c1, c2, pa, ik) / k[K_VS] * (gp - W[W_G, G_P])
        J[Z_PR, Z_PR] += effective_bulk_modulus(pt0, e, c1, c2, pa, ik) / k[K_VR] * (gt - W[W_G, G_T])
        W[W_G, G_P] = gp
        W[W_G, G_T] = gt
    g = k[K_GAMMA] * h
    for r in range(NZ):
        for j in range(NZ):
            W[r, j] = -g * J[r, j]
        W[r, r] += 1.0
        f[r] *= h
    e, c1, c2, pa, ik = k[K_E], k[K_C1], k[K_C2], k[K_PA], k[K_INVKH]
    bs = effective_bulk_modulus(ps0, e, c1, c2, pa, ik) / k[K_VS]
    br = effective_bulk_modulus(pt0, e, c1, c2, pa, ik) / k[K_VR]
    gh = g * 0.5 * h  # the valves' own step is the midpoint one (gamma 1/2)
    W[Z_PS, Z_PS] -= gh * bs * d00
    W[Z_PS, Z_PR] -= gh * bs * d01
    W[Z_PR, Z_PS] -= gh * br * d10
    W[Z_PR, Z_PR] -= gh * br * d11
    f[Z_PS] += g * bs * r0
    f[Z_PR] += g * br * r1
    # the accumulator's gas, the swash plate and the relief poppet depend on p_U and themselves only:
    # eliminate them, solve the four pressures and flow, substitute back
    for j in range(Z_VG, NZ):
        d = W[j, j]
        for r in range(Z_VG):
            m = W[r, j]
            if m != 0.0:
                W[r, Z_PU] -= m * W[j, Z_PU] / d
                f[r] -= m * f[j] / d
    _solve(W, f, Z_VG)
    for j in range(Z_VG, NZ):
        f[j] = (f[j] - W[j, Z_PU] * f[Z_PU]) / W[j, j]
    pmin = -k[K_PA] + 1e-3
    for j in range(NZ):
        z[j] += f[j]
    for j in (Z_PU, Z_PS, Z_PR):
        if z[j] < pmin:
            z[j] = pmin
    if k[K_V0] > 0.0:
        if z[Z_VG] > k[K_V0]:
            z[Z_VG] = k[K_V0]
        elif z[Z_VG] < 1e-6 * k[K_V0]:
            z[Z_VG] = 1e-6 * k[K_V0]
    z[Z_A] = 0.0 if z[Z_A] < 0.0 else (1.0 if z[Z_A] > 1.0 else z[Z_A])


def static_pressure(params: CircuitParams, demand) -> float:
    """The pump-unit pressure at which the pump delivers the relief flow plus ``demand(p)`` (m^3/s) at rest
    (the accumulator settled, the swash plate at its target): a bisection, for the initial state."""
    k = params.constants(1)
    z = np.zeros(NZ)

    def net(p: float) -> float:
        z[Z_PU] = z[Z_PS] = p
        z[Z_A] = min(1.0, max(0.0, (k[K_PC] + k[K_DPC] - p) / k[K_DPC]))
        z[Z_R] = k[K_KRV] * max(p - k[K_PCRACK], 0.0)
        z[Z_VG] = k[K_V0] if k[K_V0] > 0 else 1.0
        qpump, qrel, _qacc, _t, _a = element_flows(z, k)
        return qpump - qrel - demand(p)

    lo, hi = params.tank_pressure, params.relief_full_pressure + 10.0 * (params.relief_full_pressure
                                                                          - params.relief_cracking_pressure)
    if net(lo) <= 0.0:
        return lo
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if net(mid) > 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def initial_state(params: CircuitParams, p_pump: float, p_return: float, line_flow: float) -> np.ndarray:
    """The circuit state (and zeroed records) at rest: both supply nodes at p_pump less the line's drop,
    the accumulator's gas at the gas law's volume for p_pump (or V_0 below the precharge)."""
    k = params.constants(1)
    s = np.zeros(C_SIZE)
    s[Z_PU] = p_pump
    s[Z_QL] = line_flow
    s[Z_PS] = p_pump - k[K_RL] * line_flow
    s[Z_PR] = p_return
    if params.accumulator_volume > 0:
        pabs = p_pump + params.atmospheric_pressure
        p0 = k[K_P0ABS]
        s[Z_VG] = params.accumulator_volume * (min(1.0, p0 / pabs) ** (1.0 / params.polytropic_index))
    else:
        s[Z_VG] = 1.0
    s[Z_A] = min(1.0, max(0.0, (k[K_PC] + k[K_DPC] - p_pump) / k[K_DPC])) if params.pump == "compensated" else 1.0
    s[Z_R] = k[K_KRV] * max(p_pump - k[K_PCRACK], 0.0)
    return s
