"""The Position Servo as Hopsan discretises it: every component a TLM element of
:mod:`hydrosim.core.hydraulics.tlm` at one fixed step (docs/validation.md, "Position Servo", "TLM components").

This is the experiment that sizes the difference between hydrosim's Position Servo
(:mod:`hydrosim.validation.servo`: the same parameters, hydraulics integrated by ROS2, mechanics by MuJoCo)
and Hopsan's trace: the same model built from C-type (supply volume, cylinder chambers, spring) and Q-type
(valve, pump, relief valve, mass) components, stepped as Hopsan steps a model (signals, then every C
component, then every Q component). Run at Hopsan's step (1e-4 s) it should give Hopsan's trace; run at
smaller steps, its TLM elements approach the lumped volumes hydrosim integrates.
"""

from __future__ import annotations

import numpy as np

from hydrosim.core.hydraulics.tlm import (
    MechPort,
    Port,
    ReliefTLM,
    TLMCylinder,
    TLMMass,
    TLMSpring,
    TLMVolume,
    Tustin2,
    pump_tlm,
    tank_port,
    valve43_tlm,
)
from hydrosim.validation.servo import (
    CYLINDER,
    K_I,
    K_P,
    MASS,
    P_TANK,
    PUMP_SPEED,
    RELIEF,
    SERVO_PUMP,
    SERVO_VALVE,
    SPRING,
    STEP_TIME,
    SUPPLY_BULK,
    SUPPLY_VOLUME,
    reference_signal,
)

#: Hopsan's wave filter factors: the supply volume's (the model's parameter) and the cylinder's (fixed in Hopsan)
VOLUME_ALPHA, CYLINDER_ALPHA = 0.3, 0.1


def tlm_servo_model(h: float, duration: float = 3.0, step_time: float = STEP_TIME, volume_alpha: float = VOLUME_ALPHA,
                    cylinder_alpha: float = CYLINDER_ALPHA):
    """The Position Servo by TLM at step h for ``duration`` s: (times, {signal: values}) like
    :func:`hydrosim.validation.servo._servo_model`. The start values are Hopsan's (1e5 Pa everywhere, at rest)."""
    n = int(round(duration / h))
    # nodes: supply volume's three ports (pump, relief, valve P), the cylinder's two, tanks
    v_pump, v_relief, v_valve = Port(), Port(), Port()
    cyl_a, cyl_b = Port(), Port()
    tank_t, tank_relief, tank_pump = tank_port(P_TANK), tank_port(P_TANK), tank_port(P_TANK)
    rod, spring_end, fixed = MechPort(), MechPort(), MechPort()
    mass = TLMMass(MASS, h, rod, spring_end, x_min=0.0, x_max=CYLINDER.stroke)
    volume = TLMVolume(SUPPLY_VOLUME, SUPPLY_BULK, h, [v_pump, v_relief, v_valve], alpha=volume_alpha)
    cylinder = TLMCylinder(CYLINDER.a_1, CYLINDER.a_2, CYLINDER.stroke, CYLINDER.v_01, CYLINDER.v_02,
                           CYLINDER.bulk, h, cyl_a, cyl_b, rod, b_p=CYLINDER.b_p, alpha=cylinder_alpha)
    spring = TLMSpring(SPRING, h, spring_end, fixed)
    relief = ReliefTLM(RELIEF, h)
    v = SERVO_VALVE
    spool = Tustin2(h, (1.0, 0.0, 0.0), (1.0, 2.0 * v.delta_h / v.omega_h, 1.0 / v.omega_h ** 2), lo=-v.x_vmax,
                    hi=v.x_vmax)
    out = {k: np.zeros(n + 1) for k in ("position", "step", "x_v", "x_relief", "p_supply", "p_1", "p_2")}
    out["step"][0] = reference_signal(0.0, step_time)
    out["p_supply"][0] = out["p_1"][0] = out["p_2"][0] = P_TANK
    integral, e_prev, x_v, x_r, t = 0.0, 0.0, 0.0, 0.0, 0.0
    for i in range(1, n + 1):
        t += h  # Hopsan's clock is a running sum of its step (the step at 1 s then comes one step after 1 s)
        # signals: the position the mass wrote in the step before, PI with a trapezoidal integrator
        r, y = reference_signal(t, step_time), spring_end.x  # y: the sensor's output (logged as Hopsan logs it)
        e = r - y
        integral += 0.5 * h * (e + e_prev)
        e_prev = e
        command = min(max(K_P * e + K_I * integral, -v.x_vmax), v.x_vmax)
        # C components, from the flows of the step before
        volume.step()
        cylinder.step()
        spring.step()
        fixed.f = fixed.c  # the fixed end: force = its wave, at rest
        # Q components, from the new waves
        mass.step()
        x_v = spool.update(command)
        valve43_tlm(v, x_v, v_valve, tank_t, cyl_a, cyl_b)
        x_r = relief.step(v_relief, tank_relief)
        pump_tlm(SERVO_PUMP, PUMP_SPEED, tank_pump, v_pump)
        out["position"][i], out["step"][i], out["x_v"][i], out["x_relief"][i] = y, r, x_v, x_r
        out["p_supply"][i], out["p_1"][i], out["p_2"][i] = v_valve.p, cyl_a.p, cyl_b.p
    return h * np.arange(n + 1), out
