"""What the hydraulics tests share: the default parameters and the 1-DOF elbow link of docs/hydraulics.md."""

from __future__ import annotations

import math

from hydrosim.core.hydraulics import (
    ValveCylinderParams,
)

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
