"""What the hydraulics tests share: the default parameters, the 1-DOF elbow link of docs/hydraulics.md, its
open-loop command scenarios and their Radau reference (tests/test_hydraulics_scheme.py, test_actuators.py)."""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from hydrosim.core import hydraulics as hy
from hydrosim.core.hydraulics import ValveCylinderParams, cylinder_force, hydraulic_rhs

P = ValveCylinderParams()

# 1-DOF elbow link of hydraulics.md: link J about the joint, gravity -MGL sin(theta) (theta = 0 hanging),
# cylinder between a base pin at A from the joint and a rod eye at B, angle PHI0 between them at theta = 0.
J = 303.0
MGL = 3172.5
A, B, PHI0, L_RETRACTED = 0.85, 0.28, math.radians(83.6), 0.63


def geometry(theta: float) -> tuple[float, float]:
    """Piston position y (m) and moment arm r = dL/dtheta (m) at joint angle theta."""
    length = math.sqrt(A * A + B * B - 2 * A * B * math.cos(PHI0 + theta))
    return length - L_RETRACTED, A * B * math.sin(PHI0 + theta) / length


Y_MID, R_MID = geometry(0.0)


T_END = 3.0
SCENARIOS = {
    # full opening out for 1 s (hits the extended stop and bounces on it), fast reversal, reversal again
    # while moving fast (the bore side cavitates), then hold
    "extend": [(0.1, None), (1.1, 1.0), (1.45, -1.0), (1.7, 1.0), (T_END, None)],
    # saturated commands: into the retracted stop, reversal, reversal while moving (rod side cavitates)
    "retract": [(0.1, None), (1.1, -1.2), (1.5, 1.2), (1.75, -1.2), (T_END, None)],
}


def command(spec, x0):
    spec = [(t1, x0 if u is None else u) for t1, u in spec]

    def cmd(t: float) -> float:
        for t1, u in spec:
            if t < t1:
                return u
        return spec[-1][1]

    return spec, cmd


def reference(spec, z0, ts):
    """Radau on [theta, omega, x_v, x_v', p1, p2], segment by segment between command switches."""
    k = hy.valve_consts(P)

    def rhs(t, z, u):
        th, om, x, w, p1, p2 = z
        y, r = geometry(th)
        v = r * om
        dx, dw, dp1, dp2 = hydraulic_rhs(P, (x, w, p1, p2), y, v, u, k)
        f = cylinder_force(P, p1, p2, y, v)
        return [om, (r * f - MGL * math.sin(th)) / J, dx, dw, dp1, dp2]

    out = np.empty((len(ts), 6))
    out[0] = z0
    z, t0 = np.asarray(z0, float), 0.0
    for t1, u in spec:
        idx = np.nonzero((ts > t0 + 1e-12) & (ts <= t1 + 1e-12))[0]
        sol = solve_ivp(rhs, (t0, t1), z, method="Radau", rtol=1e-8, t_eval=ts[idx], args=(u,),
                        atol=[1e-9, 1e-8, 1e-9, 1e-6, 1e-1, 1e-1])
        assert sol.success, sol.message
        out[idx] = sol.y.T
        z, t0 = sol.y[:, -1], t1
    return out
