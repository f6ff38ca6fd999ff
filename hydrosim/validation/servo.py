"""Hopsan's "Position Servo" rebuilt in hydrosim: the bundled slide-joint model (models/slide/slide.xml) driven
by a 4/3 servo valve, a double-acting cylinder, a fixed pump with relief valve and volume, PI position loop.

MuJoCo steps the mechanics (the 100 kg carriage on its 100 N/m spring, the stroke as the joint range) at
the model's timestep h; every step the hydraulic state (spool x_v, x_v', supply p_s, chambers p_1, p_2,
relief opening x_r) is advanced over the same h by :func:`hydrosim.core.hydraulics.lumped.ros2_step_floor`
(its Jacobian refreshed every ``JACOBIAN_EVERY`` steps) with the piston's position and velocity of the start
of the step, and the cylinder force at its end is applied along the joint for the next mechanics step.
The PI controller (Hopsan's gains; trapezoidal integrator, as Hopsan's ``SignalIntegrator2``) acts on the
position at the start of the step.
docs/validation.md ("Position Servo") has the parameter table and the step experiment.
"""

from __future__ import annotations

import math
from collections import deque

import mujoco
import numpy as np

from hydrosim.bundled import models_dir
from hydrosim.core.hydraulics.lumped import (
    Chambers,
    EdgeValve43,
    FixedPump,
    ReliefValve,
    fd_jacobian,
    ros2_step_floor,
    volume_rate,
)
from hydrosim.validation.cases import Case, Param

SERVO_VALVE = EdgeValve43(c_q=0.67, rho=890.0, d=0.01, x_pa=1e-4, x_pb=1e-4, x_at=1e-4, x_bt=1e-4, x_vmax=0.01,
                          omega_h=200.0, delta_h=1.0)
CYLINDER = Chambers(a_1=1e-3, a_2=1e-3, stroke=1.0, v_01=3e-4, v_02=3e-4, bulk=1e9)
SERVO_PUMP = FixedPump(displacement=25e-5, leakage=1e-12)
PUMP_SPEED = 200.0  # rad/s
RELIEF = ReliefValve(p_max=2e7, tau=1e-3, k_cs=1e-8, k_cf=1e-8, q_nom=0.01)
SUPPLY_VOLUME, SUPPLY_BULK = 1e-3, 1e9
P_TANK = 1e5  # Pa, absolute (Hopsan's pressures are absolute)
K_P, K_I = 0.0264249, 0.000672426
MASS, SPRING = 100.0, 100.0
#: steps between two finite-difference Jacobians of the hydraulic state (ROS2 is a W-method)
JACOBIAN_EVERY = 5


STEP_TIME = 1.0  # s


def reference_signal(t: float, step_time: float = STEP_TIME) -> float:
    """Hopsan's Step: 0.2 m, 0.5 m more from ``step_time`` (1 s)."""
    return 0.2 + (0.5 if t >= step_time else 0.0)


def slide_model(h: float, mass: float = MASS, spring: float = SPRING) -> mujoco.MjModel:
    """The bundled slide model with the load set through MjSpec (models/slide/slide.xml) and timestep h."""
    spec = mujoco.MjSpec.from_file(str(models_dir() / "slide" / "slide.xml"))
    spec.body("carriage").mass = mass
    spec.joint("piston").stiffness = [spring, 0.0, 0.0] if np.ndim(spec.joint("piston").stiffness) else spring
    spec.option.timestep = h
    return spec.compile()


def _servo_model(h: float, valve: EdgeValve43 = SERVO_VALVE, relief: ReliefValve = RELIEF, duration: float = 3.0,
                 jacobian_every: int = JACOBIAN_EVERY, step_time: float = STEP_TIME, command_delay: int = 0,
                 chamber_void: bool = False):
    """The Position Servo for ``duration`` s at step h; ``command_delay`` (steps) holds the valve command
    back (Hopsan's valve reads its input signal of the step before, docs/validation.md). ``chamber_void``:
    a cavitating chamber keeps its oil deficit (the vapour volume, as Hopsan's TLM chamber keeps it in its
    wave variables): its state p integrates beta/V times the net inflow without a floor, and its pressure
    is max(p, 0); by default a chamber is held at 0 and the vapour forgotten (:func:`volume_rate`)."""
    model = slide_model(h)
    data = mujoco.MjData(model)
    cyl = CYLINDER
    n = int(round(duration / h))
    z = np.array([0.0, 0.0, P_TANK, P_TANK, P_TANK, 0.0])  # x_v, x_v', p_s, p_1, p_2, x_r (Hopsan's start values)
    floor = np.array([-np.inf, -np.inf, 0.0, -np.inf, -np.inf, 0.0]) if chamber_void else \
        np.array([-np.inf, -np.inf, 0.0, 0.0, 0.0, 0.0])
    p_min = None if chamber_void else 0.0
    out = {k: np.empty(n + 1) for k in ("position", "step", "x_v", "x_relief", "p_supply", "p_1", "p_2")}
    integral, e_prev = 0.0, None
    pending = deque([0.0] * command_delay)

    def record(i, t):
        out["position"][i], out["step"][i] = data.qpos[0], reference_signal(t, step_time)
        out["x_v"][i], out["x_relief"][i] = z[0], z[5]
        out["p_supply"][i], out["p_1"][i], out["p_2"][i] = z[2], max(z[3], 0.0), max(z[4], 0.0)

    record(0, 0.0)
    for i in range(n):
        t = i * h
        y, v = float(data.qpos[0]), float(data.qvel[0])
        e = reference_signal(t, step_time) - y
        integral += 0.0 if e_prev is None else 0.5 * h * (e + e_prev)
        e_prev = e
        command = K_P * e + K_I * integral
        if command_delay:
            pending.append(command)
            command = pending.popleft()

        def rhs(s, y=y, v=v, command=command):
            x_v, x_vd, p_s, w_1, w_2, x_r = s
            p_1, p_2 = (max(w_1, 0.0), max(w_2, 0.0)) if chamber_void else (w_1, w_2)
            dx, dxd = valve.spool_rates(x_v, x_vd, command)
            q_p, _, q_a, q_b = valve.flows(x_v, p_s, P_TANK, p_1, p_2)
            q_relief = relief.flow(x_r, p_s, P_TANK)
            q_pump = SERVO_PUMP.flow_cavitating(PUMP_SPEED, P_TANK, p_s, feed_in=math.inf, feed_out=0.0, p_min=0.0)
            dp_1, dp_2 = cyl.rates(p_1, p_2, q_a, q_b, y, v, p_min=p_min)
            return np.array([dx, dxd, volume_rate(SUPPLY_BULK, SUPPLY_VOLUME, q_pump - q_relief - q_p, p_s, 0.0),
                             dp_1, dp_2, relief.opening_rate(x_r, p_s, P_TANK)])

        if i % jacobian_every == 0:
            jac = fd_jacobian(rhs, z)
        z = ros2_step_floor(rhs, z, h, floor, jac)
        p_1, p_2 = (max(z[3], 0.0), max(z[4], 0.0)) if chamber_void else (z[3], z[4])
        data.qfrc_applied[0] = cyl.force(p_1, p_2, v)
        mujoco.mj_step(model, data)
        record(i + 1, t + h)
    return h * np.arange(n + 1), out


SERVO_CASE = Case(
    key="position_servo", title="Position Servo: servo valve, cylinder on a mass and spring, pump, relief, PI loop",
    signals={"Position_Sensor#out#Value": ("position", "m"), "Step#out#Value": ("step", "m"),
             "4_3_Servo_Valve#xv#Value": ("x_v", "m"),
             "Pressure_Relief_Valve#xv#Value": ("x_relief", "m^3/(s Pa^0.5)")},
    model=_servo_model, step=1e-4, hopsan_step=1e-4,
    parameters=(
        Param("4_3_Servo_Valve", "C_q, rho, d", "0.67, 890 kg/m^3, 0.01 m", "EdgeValve43.c_q, rho, d"),
        Param("4_3_Servo_Valve", "f_pa, f_pb, f_at, f_bt", "1", "EdgeValve43.f_pa ... f_bt"),
        Param("4_3_Servo_Valve", "x_pa, x_pb, x_at, x_bt", "1e-4 m (overlap)", "EdgeValve43.x_pa ... x_bt"),
        Param("4_3_Servo_Valve", "x_vmax", "0.01 m", "EdgeValve43.x_vmax (command and spool clamp)"),
        Param("4_3_Servo_Valve", "omega_h, delta_h", "200 rad/s, 1", "EdgeValve43.omega_h, delta_h"),
        Param("4_3_Servo_Valve", "(orifice law)", "pure square root", "EdgeValve43.p_cr = 0"),
        Param("Cylinder_C", "A_1, A_2", "0.001 m^2", "Chambers.a_1, a_2"),
        Param("Cylinder_C", "s_l", "1 m", "Chambers.stroke; slide joint range [0, 1] m"),
        Param("Cylinder_C", "V_1, V_2", "3e-4 m^3", "Chambers.v_01, v_02"),
        Param("Cylinder_C", "Beta_e", "1e9 Pa", "Chambers.bulk"),
        Param("Cylinder_C", "B_p", "0 N s/m", "Chambers.b_p"),
        Param("Cylinder_C", "c_leak", "0", "Chambers.c_leak"),
        Param("Cylinder_C", "P1, P2 pressure (start)", "1e5 Pa", "p_1, p_2 at t = 0"),
        Param("Cylinder_C", "(end stops)", "stiff TLM spring past 0 and s_l", "none",
              "the stroke is the joint range; the load stays inside it"),
        Param("Cylinder_C", "(cavitation)", "chamber waves keep the oil deficit, pressure 0", "p_1, p_2 held at 0",
              "vapour forgotten; the experiment chamber_void keeps it as Hopsan does"),
        Param("Cylinder_C", "(TLM alpha)", "0.1 (fixed in the component)", "none", "servo_tlm CYLINDER_ALPHA"),
        Param("Mass", "m", "100 kg", "slide.xml body carriage mass"),
        Param("Mass", "B, k", "0, 0", "joint damping 0; no stiffness of its own"),
        Param("Mass", "x_min, x_max", "0, 1 m", "slide joint range [0, 1] m (MuJoCo's soft limit)"),
        Param("Translational_Spring", "k", "100 N/m", "slide.xml joint stiffness, springref 0"),
        Param("Fixed_Position_Attachment", "m_e", "1 kg", "none", "the spring's fixed end is the world"),
        Param("Q_type_Fixed_Displacement_Pump_1", "D_p", "25e-5 m^3/rev", "FixedPump.displacement"),
        Param("Q_type_Fixed_Displacement_Pump_1", "n_p", "200 rad/s", "speed 200 rad/s"),
        Param("Q_type_Fixed_Displacement_Pump_1", "C_lp", "1e-12 (m^3/s)/Pa", "FixedPump.leakage"),
        Param("Hydraulic_Volume_Multi_Port", "V", "0.001 m^3", "supply volume_rate(V)"),
        Param("Hydraulic_Volume_Multi_Port", "Beta_e", "1e9 Pa", "supply volume_rate(bulk)"),
        Param("Hydraulic_Volume_Multi_Port", "alpha", "0.3", "none",
              "TLM damping factor, no lumped counterpart; servo_tlm VOLUME_ALPHA"),
        Param("Hydraulic_Volume_Multi_Port", "P_high", "2e7 Pa", "none", "a plotting limit"),
        Param("Pressure_Relief_Valve", "p_max", "2e7 Pa", "ReliefValve.p_max"),
        Param("Pressure_Relief_Valve", "tao", "0.001 s", "ReliefValve.tau"),
        Param("Pressure_Relief_Valve", "k_cs, k_cf", "1e-8 (m^3/s)/Pa", "ReliefValve.k_cs, k_cf"),
        Param("Pressure_Relief_Valve", "q_nom", "0.01 m^3/s", "ReliefValve.q_nom"),
        Param("Pressure_Relief_Valve", "p_h", "0 Pa", "none", "hysteresis width 0: nothing to model"),
        Param("Pressure_Relief_Valve", "(TLM terms)", "cut-off (1 + b_2/b_1)/tao, wave variable c_1",
              "none", "terms of the TLM impedance; the lumped poppet uses 1/tau and p_s; tlm.ReliefTLM has them"),
        Param("Tank_C, Tank_C_1, Tank_C_2", "p", "1e5 Pa", "P_TANK = 1e5 Pa"),
        Param("Step", "y_0, y_A, t_step", "0.2 m, 0.5 m, 1 s", "reference_signal(t)"),
        Param("GainP", "k", "0.0264249 m/m", "K_P"),
        Param("GainI", "k", "0.000672426 m/(m s)", "K_I"),
        Param("Integrator", "(bilinear)", "trapezoidal", "trapezoidal at h"),
        Param("(simulation)", "stop, timestep", "3 s, 1e-4 s", "3 s, h = 1e-4 s (MuJoCo and ROS2)"),
    ))
