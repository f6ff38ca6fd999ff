"""The valve-cylinder's discrete scheme against an independent Radau reference (a 1-DOF elbow with
MuJoCo-like coupling, hydraulics_support.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hydraulics_support import MGL, SCENARIOS, T_END, Y_MID, J, P, command, geometry, reference

from hydrosim.core.hydraulics import (
    BAR,
    ValveCylinder,
)

# ---------------------------------------------------------------------------------------------------
# the discrete scheme against a Radau reference (1-DOF elbow, MuJoCo-like coupling)
# ---------------------------------------------------------------------------------------------------

def _discrete(cyl, cmd, dt, n):
    """MuJoCo-like loop: hydraulics step(dt, y, v, x_cmd), then force(y, v), then semi-implicit Euler."""
    th, om = 0.0, 0.0
    out = np.empty((n + 1, 4))
    out[0] = th, om, cyl.p1, cyl.p2
    for i in range(n):
        y, r = geometry(th)
        v = r * om
        cyl.step(dt, y, v, cmd(i * dt))
        f = cyl.force(y, v)
        om += dt * (r * f - MGL * math.sin(th)) / J
        th += dt * om
        out[i + 1] = th, om, cyl.p1, cyl.p2
    return out


@pytest.mark.slow  # a scipy Radau reference: seconds of CPU each (make test runs it, make check does not)
@pytest.mark.parametrize("scenario", sorted(SCENARIOS))
def test_discrete_scheme_matches_radaureference(scenario):
    dt = 1e-3
    n = int(round(T_END / dt))
    ts = np.arange(n + 1) * dt
    cyl = ValveCylinder(P, Y_MID)
    eq = cyl.reset(Y_MID)
    spec, cmd = command(SCENARIOS[scenario], eq.x0)
    ref = reference(spec, [0.0, 0.0, eq.x0, 0.0, eq.p1, eq.p2], ts)
    got = _discrete(cyl, cmd, dt, n)

    # the scenario does what it claims: stop contact, cavitation (both runs), saturation where asked
    assert cyl.counts.stop_hits >= 1
    assert cyl.counts.cavitation_steps > 0
    p_abs_min_ref = ref[:, 4:].min() + P.atmospheric_pressure
    assert p_abs_min_ref < P.cavitation_pressure
    assert (cyl.counts.saturated_steps > 0) == (scenario == "retract")
    y_ref = np.array([geometry(th)[0] for th in ref[:, 0]])
    assert y_ref.min() < 0.0 or y_ref.max() > P.stroke
    # pressures never below vacuum (beyond a tiny tolerance)
    assert got[:, 2:].min() + P.atmospheric_pressure >= -1e-6

    angle_err = np.max(np.abs(got[:, 0] - ref[:, 0]))
    pressure_err = np.max(np.abs(got[:, 2:] - ref[:, 4:]))
    print(f"{scenario}: max angle error {angle_err * 1e3:.3f} mrad, max pressure error "
          f"{pressure_err / BAR:.3f} bar at dt = {dt * 1e3:g} ms; {cyl.counts}")
    assert angle_err <= 2e-3
    assert pressure_err <= 5 * BAR
