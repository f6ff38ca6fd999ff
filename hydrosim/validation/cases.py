"""The cross-tool cases: Hopsan's own regression models rebuilt from hydrosim's components (docs/validation.md).

Each :class:`Case` names its reference file (``data/<key>.json``: sampled points of Hopsan's committed
reference trace with their source), maps every Hopsan variable it is judged on to the hydrosim signal that
is compared, lists every Hopsan parameter with its hydrosim counterpart (``parameters``), and runs the
hydrosim model at a fixed step ``h`` (:func:`run_case`), giving the signals at the reference's times.

The component cases here drive the components of :mod:`hydrosim.core.hydraulics.lumped` directly (no
MuJoCo); the Position Servo (:mod:`hydrosim.validation.servo`) steps the bundled slide-joint model.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources

import numpy as np

from hydrosim.core.hydraulics.lumped import (
    EdgeValve43,
    FixedPump,
    ReliefValve,
    fd_jacobian,
    laminar_flow,
    ros2_step_floor,
    turbulent_flow,
    volume_rate,
)
from hydrosim.core.hydraulics.tlm import Port, ReliefTLM, TLMVolume, Tustin2, orifice_flow_tlm, tank_port


@dataclass(frozen=True)
class Param:
    """One Hopsan parameter and what hydrosim uses for it."""

    component: str  # Hopsan component (name in the model)
    name: str  # Hopsan parameter
    value: str  # Hopsan value with unit
    hydrosim: str  # hydrosim's counterpart (component.field) or "none"
    note: str = ""


@dataclass(frozen=True)
class Case:
    key: str
    title: str
    #: Hopsan variable name -> (hydrosim signal, unit)
    signals: dict[str, tuple[str, str]]
    #: the hydrosim model: (step h, options) -> (times, {signal: values})
    model: Callable[..., tuple[np.ndarray, dict[str, np.ndarray]]]
    step: float  # the step hydrosim runs at by default (s)
    hopsan_step: float  # the step of the Hopsan model (s)
    parameters: tuple[Param, ...] = field(default_factory=tuple)


def reference(key: str) -> dict:
    """The shipped reference points of case ``key`` (data/<key>.json)."""
    text = resources.files("hydrosim.validation").joinpath("data", f"{key}.json").read_text()
    return json.loads(text)


def integrate(rhs: Callable[[float, np.ndarray], np.ndarray], y0, t0: float, t1: float, h: float,
              floor=None, jacobian_every: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """Fixed-step ROS2 (:func:`hydrosim.core.hydraulics.lumped.ros2_step`) from t0 to t1; the input
    signals are taken at the start of each step. ``floor`` (per state, optional): a step that would take a
    state below its floor is split where it reaches it (linearly located), so that a cavitating volume
    lands on its floor instead of being clamped there (a clamp would create oil). The finite-difference
    Jacobian is refreshed every ``jacobian_every`` steps (ROS2 keeps its order with a stale one).
    Returns (times, states)."""
    n = int(round((t1 - t0) / h))
    ts = t0 + h * np.arange(n + 1)
    ys = np.empty((n + 1, len(y0)))
    y = np.asarray(y0, float)
    ys[0] = y
    jac = None
    for i in range(n):
        t = ts[i]

        def f(z, t=t):
            return rhs(t, z)

        if i % jacobian_every == 0:
            jac = fd_jacobian(f, y)
        y = ros2_step_floor(f, y, h, floor, jac)
        ys[i + 1] = y
    return ts, ys


def at_reference(t: np.ndarray, values: dict[str, np.ndarray], t_ref) -> dict[str, np.ndarray]:
    """The fixed-step trace linearly interpolated at the reference's times."""
    return {k: np.interp(t_ref, t, v) for k, v in values.items()}


# ---------------------------------------------------------------------------------------------- 4/3 valve
VALVE43 = EdgeValve43(c_q=0.67, rho=890.0, d=0.01, x_pa=-1e-4, x_pb=-1e-4, x_at=-1e-4, x_bt=-1e-4,
                      x_vmax=0.01, omega_h=1000.0, delta_h=1.0)
_VALVE_PRESSURES = {"P": 2e7, "T": 1e5, "A": 1e7, "B": 1e7}


def _valve43_model(h: float, valve: EdgeValve43 = VALVE43, spool: str = "continuous", command_delay: float = 0.0):
    """Hydraulic43ValveTest: the valve between four pressure sources, its spool command a ramp from -1 mm
    at t = 0 to +1 mm at t = 1 s. ``spool="tustin"`` runs the spool through Hopsan's own discretisation
    (the bilinear transform of the same 2nd-order transfer function at step h) instead of integrating it;
    ``command_delay`` (s) delays the command (Hopsan's valve reads the ramp of the previous step)."""
    def command(t):
        return -0.001 + 0.002 * min(max(t - command_delay, 0.0), 1.0)

    if spool == "continuous":
        t, y = integrate(lambda t, z: np.array(valve.spool_rates(z[0], z[1], command(t))), [-0.001, 0.0], 0.0, 1.0, h)
        x = y[:, 0]
    elif spool == "tustin":
        t = h * np.arange(int(round(1.0 / h)) + 1)
        x = tustin_second_order([command(ti) for ti in t], valve.omega_h, valve.delta_h, h, x0=-0.001)
    else:
        raise ValueError(f"spool: expected 'continuous' or 'tustin', not {spool!r}")
    p = _VALVE_PRESSURES
    q = np.array([valve.flows(xi, p["P"], p["T"], p["A"], p["B"]) for xi in x])  # Q_P, Q_T, Q_A, Q_B
    return t, {"Q_A": q[:, 2], "Q_B": q[:, 3], "minus_Q_P": -q[:, 0], "Q_T": q[:, 1], "x_v": x}


def tustin_second_order(u, omega: float, delta: float, h: float, x0: float) -> np.ndarray:
    """The output of 1/(1 + 2 delta/omega s + s^2/omega^2) discretised by the bilinear transform at step h
    (the discretisation Hopsan's ``SecondOrderTransferFunction`` uses, :class:`~hydrosim.core.hydraulics.tlm.
    Tustin2`), started at rest at x0."""
    tf = Tustin2(h, (1.0, 0.0, 0.0), (1.0, 2.0 * delta / omega, 1.0 / omega ** 2), u0=u[0], y0=x0)
    return np.array([tf.update(ui) for ui in u])


VALVE43_CASE = Case(
    key="valve43", title="Hydraulic43ValveTest: 4/3 valve between pressure sources, spool ramp",
    signals={"Hydraulic43ValveTest$Flow_Sensor#out#Value": ("Q_A", "m^3/s"),
             "Hydraulic43ValveTest$Flow_Sensor_1#out#Value": ("Q_B", "m^3/s"),
             "Hydraulic43ValveTest$Flow_Sensor_2#out#Value": ("minus_Q_P", "m^3/s"),
             "Hydraulic43ValveTest$Flow_Sensor_3#out#Value": ("Q_T", "m^3/s")},
    model=_valve43_model, step=1e-4, hopsan_step=1e-3,
    parameters=(
        Param("4_3_Servo_Valve", "C_q", "0.67", "EdgeValve43.c_q"),
        Param("4_3_Servo_Valve", "rho", "890 kg/m^3", "EdgeValve43.rho"),
        Param("4_3_Servo_Valve", "d", "0.01 m", "EdgeValve43.d"),
        Param("4_3_Servo_Valve", "f_pa, f_pb, f_at, f_bt", "1", "EdgeValve43.f_pa ... f_bt"),
        Param("4_3_Servo_Valve", "x_pa, x_pb, x_at, x_bt", "-1e-4 m (underlap)", "EdgeValve43.x_pa ... x_bt"),
        Param("4_3_Servo_Valve", "x_vmax", "0.01 m", "EdgeValve43.x_vmax"),
        Param("4_3_Servo_Valve", "omega_h", "1000 rad/s", "EdgeValve43.omega_h"),
        Param("4_3_Servo_Valve", "delta_h", "1", "EdgeValve43.delta_h"),
        Param("4_3_Servo_Valve", "xv (start)", "-0.001 m", "spool state at t = 0"),
        Param("4_3_Servo_Valve", "(none)", "pure square-root orifice", "EdgeValve43.p_cr = 0",
              "hydrosim's orifice regularisation switched off: the law is then Hopsan's"),
        Param("Ramp", "y_0, y_A, t_start, t_end", "-0.001, 0.002, 0 s, 1 s", "spool command -1 mm + 2 mm/s t"),
        Param("C_type_Pressure_Source_2 (P)", "p", "2e7 Pa", "p_P"),
        Param("C_type_Pressure_Source_3 (T)", "p", "1e5 Pa", "p_T"),
        Param("C_type_Pressure_Source, _1 (A, B)", "p", "1e7 Pa", "p_A, p_B"),
        Param("Flow_Sensor_2 (P)", "sign", "flow into P is negative", "minus_Q_P = -Q_P",
              "Hopsan reports the valve's port flows positive out of the valve"),
        Param("(simulation)", "timestep", "1e-3 s", "h = 1e-4 s (ROS2)", "see the step experiment"),
    ))


# ---------------------------------------------------------------------------------------- fixed pump
PUMP = FixedPump(displacement=5e-5, leakage=1e-12)
_PUMP_VOLUME, _PUMP_BULK, _PUMP_KC = 1e-3, 1e9, 3e-10


def _pump_model(h: float, pump: FixedPump = PUMP, p_min: float = 0.0):
    """HydraulicFixedDisplacementPumpTest: the pump between two 1 L volumes joined by a laminar orifice,
    its speed -10 rad/s from t = -5 s, ramped to +10 rad/s over 0..10 s; pressures absolute, cavitation
    floor ``p_min`` (Pa)."""
    def speed(t):
        return -10.0 + 2.0 * min(max(t, 0.0), 10.0)

    def rhs(t, z):
        p_in, p_out = z
        q_orf = laminar_flow(_PUMP_KC, p_out, p_in)  # outlet volume -> inlet volume
        q = pump.flow_cavitating(speed(t), p_in, p_out, feed_in=q_orf, feed_out=-q_orf, p_min=p_min)
        return np.array([volume_rate(_PUMP_BULK, _PUMP_VOLUME, -q + q_orf, p_in, p_min),
                         volume_rate(_PUMP_BULK, _PUMP_VOLUME, q - q_orf, p_out, p_min)])

    t, y = integrate(rhs, [1e5, 1e5], -5.0, 10.0, h, floor=p_min)
    keep = t >= -1e-12
    return t[keep], {"p_in": y[keep, 0], "p_out": y[keep, 1]}


PUMP_CASE = Case(
    key="fixed_pump", title="HydraulicFixedDisplacementPumpTest: pump between two volumes, speed ramp",
    signals={"Pressure_Transducer_2#out#Value": ("p_in", "Pa"), "Pressure_Transducer_3#out#Value": ("p_out", "Pa")},
    model=_pump_model, step=1e-3, hopsan_step=1e-3,
    parameters=(
        Param("Q_type_Fixed_Displacement_Pump", "D_p", "5e-5 m^3/rev", "FixedPump.displacement"),
        Param("Q_type_Fixed_Displacement_Pump", "C_lp", "1e-12 (m^3/s)/Pa", "FixedPump.leakage"),
        Param("Q_type_Fixed_Displacement_Pump", "n_p", "from Ramp_1", "speed(t)"),
        Param("Q_type_Fixed_Displacement_Pump", "(cavitation)", "port pressure limited to >= 0",
              "FixedPump.flow_cavitating, volume floor p_min = 0 Pa"),
        Param("Ramp_1", "y_0, y_A, t_start, t_end", "-10, 20 rad/s, 0 s, 10 s", "speed -10 + 2 t rad/s"),
        Param("Hydraulic_Volume_2, _3", "V", "0.001 m^3", "volume_rate(V)"),
        Param("Hydraulic_Volume_2, _3", "Beta_e", "1e9 Pa", "volume_rate(bulk)"),
        Param("Hydraulic_Volume_2, _3", "alpha", "0.1", "none",
              "the damping factor of Hopsan's TLM volume; a lumped volume has no wave to damp"),
        Param("Hydraulic_Volume_2, _3", "P_high", "2e7 Pa", "none", "only a plotting limit in Hopsan"),
        Param("Hydraulic_Volume_2, _3", "P1#Pressure, P2#Pressure (start)", "1e5 Pa", "p(t = -5 s) = 1e5 Pa"),
        Param("Laminar_Orifice_1", "Kc", "3e-10 m^5/(N s)", "laminar_flow(kc)"),
        Param("(simulation)", "start, stop, timestep", "-5 s, 10 s, 1e-3 s", "same span; h = 1e-3 s (ROS2)"),
    ))


# ------------------------------------------------------------------------------------------ relief valve
RELIEF = ReliefValve(p_max=2e7, tau=0.01, k_cs=1e-8, k_cf=1e-8, q_nom=1e-3)
#: the turbulent orifice's regularisation (Pa): the pure square root has an infinite slope at dp = 0, where
#: this case starts, which a linearly implicit step cannot follow; 1e4 Pa changes the flow at 2e7 Pa by 6e-8
ORIFICE_P_CR = 1e4


def hopsan_relief_cutoff(relief: ReliefValve, p_1: float, p_2: float, z_c: float) -> ReliefValve:
    """The relief valve with Hopsan's effective poppet time constant at a settled operating point: Hopsan
    filters the opening with cut-off (1 + b_2/b_1)/tao, b_1 = C_s + (p_1 - p_2) C_f,
    b_2 = gamma Z_c sqrt(p_1 - p_2), gamma = 2 sqrt(dp)/(2 sqrt(dp) + Z_c x) (``z_c``: the TLM impedance of
    the volume at the inlet, n beta dt/(2 V (1 - alpha)) for Hopsan's multi-port volume; the tank's is 0)."""
    dp = p_1 - p_2
    x = relief.target(p_1, p_2)
    c_s, c_f = math.sqrt(relief.p_nom) / relief.k_cs, 1.0 / (relief.k_cf * math.sqrt(relief.p_nom))
    gamma = 2.0 * math.sqrt(dp) / (2.0 * math.sqrt(dp) + z_c * x)
    b_1, b_2 = c_s + dp * c_f, gamma * z_c * math.sqrt(dp)
    return dataclasses.replace(relief, tau=relief.tau / (1.0 + b_2 / b_1))


def _relief_model(h: float, relief: ReliefValve = RELIEF):
    """Pressure Relief Valve Characteristics: a constant 0.5 L/s into a 1 L volume, drained by the relief
    valve and by a turbulent orifice whose area steps from 1e-6 to 3e-7 m^2 at t = 0.5 s; tank 1e5 Pa."""
    def area(t):
        return 1e-6 - (7e-7 if t >= 0.5 else 0.0)

    def rhs(t, z):
        p, x = z
        q_out = relief.flow(x, p, 1e5) + turbulent_flow(0.67, 890.0, area(t), p, 1e5, p_cr=ORIFICE_P_CR)
        return np.array([volume_rate(1e9, 1e-3, 5e-4 - q_out, p, 0.0), relief.opening_rate(x, p, 1e5)])

    t, y = integrate(rhs, [1e5, 0.0], 0.0, 1.0, h, floor=np.array([0.0, 0.0]))
    return t, {"p": y[:, 0], "x_relief": y[:, 1]}


def tlm_relief_model(h: float, relief: ReliefValve = RELIEF, alpha: float = 0.1, advance: int = 0):
    """The same case from the TLM components of :mod:`hydrosim.core.hydraulics.tlm`, stepped as Hopsan
    steps it (the volume, then the flow source, the orifice and the relief valve against its waves); the
    pressure is the orifice's at the volume, Hopsan's logged variable. Hopsan's clock is a running sum.
    ``advance`` (steps) shifts the returned trace earlier by that many steps (the last value held): the
    experiment on the start of Hopsan's trace (docs/validation.md)."""
    src, orf, rel = Port(), Port(), Port()
    volume = TLMVolume(1e-3, 1e9, h, [src, orf, rel], alpha=alpha)
    tank_o, tank_r = tank_port(1e5), tank_port(1e5)
    valve = ReliefTLM(relief, h)
    n = int(round(1.0 / h))
    out = {"p": np.full(n + 1, 1e5), "x_relief": np.zeros(n + 1)}
    t = 0.0
    for i in range(1, n + 1):
        t += h
        area = 1e-6 - (7e-7 if t >= 0.5 else 0.0)
        volume.step()
        src.q = 5e-4
        src.p = src.c + src.zc * src.q
        k = 0.67 * area * math.sqrt(2.0 / 890.0)
        c_v, z_v = orf.c, orf.zc
        q = orifice_flow_tlm(k, tank_o.c, c_v, tank_o.zc, z_v)  # from the tank into the volume
        if c_v + z_v * q < 0.0:  # cavitation at the volume: solved again against c = 0, Z_c = 0
            c_v, z_v = 0.0, 0.0
            q = orifice_flow_tlm(k, tank_o.c, c_v, tank_o.zc, z_v)
        orf.q, orf.p = q, max(c_v + z_v * q, 0.0)
        out["x_relief"][i] = valve.step(rel, tank_r)
        out["p"][i] = orf.p
    if advance:
        out = {k: np.append(v[advance:], np.full(advance, v[-1])) for k, v in out.items()}
    return h * np.arange(n + 1), out


RELIEF_CASE = Case(
    key="relief_valve", title="Pressure Relief Valve Characteristics: relief valve on a volume, orifice area step",
    signals={"Turbulent_Orifice#P2#Pressure": ("p", "Pa")},
    model=_relief_model, step=1e-4, hopsan_step=1e-3,
    parameters=(
        Param("Pressure_Relief_Valve", "p_max", "2e7 Pa", "ReliefValve.p_max"),
        Param("Pressure_Relief_Valve", "tao", "0.01 s", "ReliefValve.tau"),
        Param("Pressure_Relief_Valve", "k_cs, k_cf", "1e-8 (m^3/s)/Pa", "ReliefValve.k_cs, k_cf"),
        Param("Pressure_Relief_Valve", "q_nom", "0.001 m^3/s", "ReliefValve.q_nom"),
        Param("Pressure_Relief_Valve", "p_h", "0 Pa", "none", "hysteresis width 0: nothing to model"),
        Param("Pressure_Relief_Valve", "(TLM terms)", "cut-off (1 + b_2/b_1)/tao, wave variable c_1", "none",
              "terms of the TLM impedance; the lumped poppet uses 1/tau and p; tlm.ReliefTLM has them"),
        Param("Prescribed_Source_Q", "q", "0.0005 m^3/s", "inflow 5e-4 m^3/s"),
        Param("Hydraulic_Volume_Multi_Port", "V", "0.001 m^3", "volume_rate(V)"),
        Param("Hydraulic_Volume_Multi_Port", "Beta_e", "1e9 Pa", "volume_rate(bulk)"),
        Param("Hydraulic_Volume_Multi_Port", "alpha", "0.1", "none",
              "TLM damping factor, no lumped counterpart; tlm_relief_model uses it"),
        Param("Hydraulic_Volume_Multi_Port", "P_high", "2e7 Pa", "none", "a plotting limit"),
        Param("Hydraulic_Volume_Multi_Port", "P1#Pressure (start)", "1e5 Pa", "p(0) = 1e5 Pa"),
        Param("Turbulent_Orifice", "C_q, rho", "0.67, 890 kg/m^3", "turbulent_flow(c_q, rho)"),
        Param("Turbulent_Orifice", "(orifice law)", "pure square root", "turbulent_flow(p_cr = 1e4 Pa)",
              "regularised at dp = 0, where the case starts (see ORIFICE_P_CR)"),
        Param("Turbulent_Orifice", "A", "from Step", "area(t)"),
        Param("Step", "y_0, y_A, t_step", "1e-6, -7e-7 m^2, 0.5 s", "area 1e-6 m^2, 3e-7 m^2 from 0.5 s"),
        Param("Tank_C, Tank_C_1", "p", "1e5 Pa", "1e5 Pa"),
        Param("(simulation)", "stop, timestep", "1 s, 1e-3 s", "1 s, h = 1e-4 s (ROS2)"),
    ))
