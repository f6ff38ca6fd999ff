"""Hopsan's ``HydraulicCylinderQTest2`` rebuilt in hydrosim: a 4/3 valve (1 um underlap) on a 1 Hz sine of
+-0.5 mm between a 10 MPa source and a 0.1 MPa tank, each load port through a 1e-4 m^3 volume to a
differential piston (A_1 1.5e-4 m^2, A_2 1e-4 m^2, 1 m stroke) carrying 0.05 kg and nothing else: the
piston runs from end stop to end stop at several m/s (docs/validation.md, "HydraulicCylinderQTest2").

:func:`_cylinder_q_model` is hydrosim's: the valve (:class:`~hydrosim.core.hydraulics.lumped.EdgeValve43`),
two plain volumes (:func:`~hydrosim.core.hydraulics.lumped.volume_rate`) and the piston's mass in one state
advanced by ROS2 (:func:`~hydrosim.core.hydraulics.lumped.ros2_step_floor`), the end stops inelastic (the
piston held at the stop while the force pushes it there). :func:`tlm_cylinder_q_model` is the same model
from the TLM components of :mod:`hydrosim.core.hydraulics.tlm`, stepped as Hopsan steps it: the experiment
that sizes the difference by construction.
"""

from __future__ import annotations

import math

import numpy as np

from hydrosim.core.hydraulics.lumped import EdgeValve43, fd_jacobian, ros2_step_floor, volume_rate
from hydrosim.core.hydraulics.tlm import MechPort, Port, TLMPistonQ, TLMVolume, Tustin2, tank_port, valve43_tlm
from hydrosim.validation.cases import Case, Param

CQ_VALVE = EdgeValve43(c_q=0.67, rho=890.0, d=0.01, x_pa=-1e-6, x_pb=-1e-6, x_at=-1e-6, x_bt=-1e-6, x_vmax=0.01,
                       omega_h=300.0, delta_h=1.0)
P_SUPPLY, P_TANK = 1e7, 1e5  # Pa, absolute
VOLUME, BULK, VOLUME_ALPHA = 1e-4, 1e9, 0.1  # each load port's volume (m^3), bulk modulus (Pa), TLM alpha
A_1, A_2, STROKE, LOAD_MASS = 1.5e-4, 1e-4, 1.0, 0.05
AMPLITUDE, FREQUENCY = 5e-4, 1.0  # the spool command's sine: m, Hz
DURATION = 10.0
#: the piston's hydraulic resonance, Hz: the load mass on the oil springs of both volumes, beta A_i^2 / V
RESONANCE_HZ = math.sqrt(BULK * (A_1 ** 2 + A_2 ** 2) / VOLUME / LOAD_MASS) / (2.0 * math.pi)
JACOBIAN_EVERY = 5


def command(t: float) -> float:
    """Hopsan's SineWave into the valve: 0.5 mm sin(2 pi 1 Hz t)."""
    return AMPLITUDE * math.sin(2.0 * math.pi * FREQUENCY * t)


def _cylinder_q_model(h: float, duration: float = DURATION, jacobian_every: int = JACOBIAN_EVERY):
    """hydrosim's model at step h: state (x_v, x_v', p_A, p_B, y, v), start at rest, 1e5 Pa, y = 0."""
    n = int(round(duration / h))
    valve = CQ_VALVE
    z = np.array([0.0, 0.0, P_TANK, P_TANK, 0.0, 0.0])
    floor = np.array([-np.inf, -np.inf, 0.0, 0.0, 0.0, -np.inf])
    out = {k: np.empty(n + 1) for k in ("position", "velocity", "x_v", "p_a", "p_b")}

    def record(i):
        out["x_v"][i], out["p_a"][i], out["p_b"][i], out["position"][i], out["velocity"][i] = z[0], *z[2:]

    def at_stop(y, force):
        return (y <= 0.0 and force <= 0.0) or (y >= STROKE and force >= 0.0)

    record(0)
    jac = None
    for i in range(n):
        u = command(i * h)

        def rhs(s, u=u):
            x_v, x_vd, p_a, p_b, y, v = s
            dx, dxd = valve.spool_rates(x_v, x_vd, u)
            _, _, q_a, q_b = valve.flows(x_v, P_SUPPLY, P_TANK, p_a, p_b)
            force = A_1 * p_a - A_2 * p_b
            held = v == 0.0 and at_stop(y, force)
            return np.array([dx, dxd, volume_rate(BULK, VOLUME, q_a - A_1 * v, p_a, 0.0),
                             volume_rate(BULK, VOLUME, q_b + A_2 * v, p_b, 0.0),
                             0.0 if held else v, 0.0 if held else force / LOAD_MASS])

        if jac is None or i % jacobian_every == 0:
            jac = fd_jacobian(rhs, z)
        z = ros2_step_floor(rhs, z, h, floor, jac)
        if z[4] <= 0.0 or z[4] >= STROKE:  # an end stop: inelastic, the piston stops there
            z[4], z[5] = min(max(z[4], 0.0), STROKE), 0.0
        record(i + 1)
    return h * np.arange(n + 1), out


def tlm_cylinder_q_model(h: float, duration: float = DURATION, alpha: float = VOLUME_ALPHA):
    """The same model from TLM components at step h, stepped as Hopsan steps it (signals, C, Q); the
    logged position and velocity are the sensors', read in the signal phase as Hopsan logs them."""
    n = int(round(duration / h))
    valve = CQ_VALVE
    source, tank = tank_port(P_SUPPLY), tank_port(P_TANK)
    a_valve, a_piston, b_valve, b_piston = Port(), Port(), Port(), Port()
    rod = MechPort()  # the force source (0 N): c = 0, Z = 0
    vol_a = TLMVolume(VOLUME, BULK, h, [a_valve, a_piston], alpha=alpha)
    vol_b = TLMVolume(VOLUME, BULK, h, [b_valve, b_piston], alpha=alpha)
    piston = TLMPistonQ(A_1, A_2, STROKE, LOAD_MASS, h, a_piston, b_piston, rod)
    spool = Tustin2(h, (1.0, 0.0, 0.0), (1.0, 2.0 * valve.delta_h / valve.omega_h, 1.0 / valve.omega_h ** 2),
                    lo=-valve.x_vmax, hi=valve.x_vmax)
    out = {k: np.zeros(n + 1) for k in ("position", "velocity", "x_v", "p_a", "p_b")}
    out["p_a"][0] = out["p_b"][0] = P_TANK
    t = 0.0
    for i in range(1, n + 1):
        t += h  # Hopsan's clock: a running sum of its step
        out["position"][i], out["velocity"][i] = rod.x, rod.v  # the sensors, before the Q components
        u = min(max(command(t), -valve.x_vmax), valve.x_vmax)
        vol_a.step()
        vol_b.step()
        piston.step()
        x_v = spool.update(u)
        valve43_tlm(valve, x_v, source, tank, a_valve, b_valve)
        out["x_v"][i], out["p_a"][i], out["p_b"][i] = x_v, a_piston.p, b_piston.p
    return h * np.arange(n + 1), out


def at_the_stops(position) -> np.ndarray:
    """Where a position trace is at an end stop (0 or the stroke, to 1e-9 m)."""
    x = np.asarray(position, float)
    return (x <= 1e-9) | (x >= STROKE - 1e-9)


CYLINDER_Q_CASE = Case(
    key="cylinder_q", title="HydraulicCylinderQTest2: valve on a sine, two volumes, differential piston end to end",
    signals={"HydraulicCylinderQTest2$Position_Transducer#out#Value": ("position", "m"),
             "HydraulicCylinderQTest2$Velocity_Transducer#out#Value": ("velocity", "m/s")},
    model=_cylinder_q_model, step=1e-4, hopsan_step=1e-3,
    parameters=(
        Param("4_3_Directional_Valve", "C_q, rho, d", "0.67, 890 kg/m^3, 0.01 m", "EdgeValve43.c_q, rho, d"),
        Param("4_3_Directional_Valve", "f_pa, f_pb, f_at, f_bt", "1", "EdgeValve43.f_pa ... f_bt"),
        Param("4_3_Directional_Valve", "x_pa, x_pb, x_at, x_bt", "-1e-6 m (underlap)", "EdgeValve43.x_pa ... x_bt"),
        Param("4_3_Directional_Valve", "x_vmax", "0.01 m", "EdgeValve43.x_vmax"),
        Param("4_3_Directional_Valve", "omega_h, delta_h", "300 rad/s, 1", "EdgeValve43.omega_h, delta_h"),
        Param("Sine_Wave", "y_A, f, t_start", "0.5e-3 m, 1 Hz, 0 s", "command(t)"),
        Param("C_type_Pressure_Source", "p", "10 MPa", "P_SUPPLY"),
        Param("C_type_Tank", "p", "1e5 Pa", "P_TANK"),
        Param("Hydraulic_Volume (port A)", "V, Beta_e", "1e-4 m^3, 1e9 Pa", "volume_rate(BULK, VOLUME)"),
        Param("Hydraulic_Volume (port A)", "alpha", "0.1", "none", "TLM filter; tlm_cylinder_q_model uses it"),
        Param("Hydraulic_Volume_Multi_Port_1 (port B)", "V, Beta_e", "1e-4 m^3, 1e9 Pa", "volume_rate(BULK, VOLUME)"),
        Param("Hydraulic_Volume_Multi_Port_1 (port B)", "alpha", "0.1", "none",
              "TLM filter; tlm_cylinder_q_model uses it"),
        Param("Q_type_Piston", "A_1, A_2", "1.5e-4, 1e-4 m^2", "A_1, A_2"),
        Param("Q_type_Piston", "s_l", "1 m", "STROKE (inelastic end stops at 0 and s_l)"),
        Param("Q_type_Piston", "m_l", "0.05 kg", "LOAD_MASS"),
        Param("Q_type_Piston", "B_p, B_l, k_l", "0", "none", "no friction, no load spring"),
        Param("Force_Source", "F", "0 N", "no external force"),
        Param("(all ports)", "start values", "1e5 Pa, at rest, x = 0", "p_A = p_B = 1e5 Pa, y = v = 0"),
        Param("(simulation)", "stop, timestep", "10 s, 1e-3 s", f"10 s, h = 1e-4 s (ROS2; the {RESONANCE_HZ:.0f} Hz "
              "hydraulic resonance of the piston on the oil needs it)"),
    ))
