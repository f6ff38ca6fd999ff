"""The valve-cylinder's linearisation (hydrosim.core.hydraulics.linearise) against hydraulics.md's
formulas (docs/) and finite differences."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hydraulics_support import R_MID, Y_MID, J, P
from scipy.optimize import fsolve

from hydrosim.core.hydraulics import (
    BAR,
    ValveCylinder,
    linearise,
    pressure_rates,
)

# ---------------------------------------------------------------------------------------------------
# linearisation
# ---------------------------------------------------------------------------------------------------


def _settled(x, v, guess):
    """Pressures with p1' = p2' = 0 (scipy fsolve on the module's pressure rates)."""
    def f(z):
        return np.array(pressure_rates(P, x, z[0] * BAR, z[1] * BAR, Y_MID, v)) * 1e-9

    z = fsolve(f, np.asarray(guess) / BAR, xtol=1e-12)
    assert np.max(np.abs(f(z))) < 1e-9  # rates below 1 Pa/s
    return z * BAR


def test_linearisation_matches_hydraulics_md_and_finite_differences():
    m_eq = J / R_MID**2
    lin = linearise(P, Y_MID, mass=m_eq)
    # hydraulics.md at mid-stroke, zero load (moment arm 0.2735 m, J = 303 kg m^2)
    assert R_MID == pytest.approx(0.2735, abs=1e-4)
    assert lin.x0 == pytest.approx(-0.063, abs=1e-3)
    assert lin.p1 / BAR == pytest.approx(86, abs=0.5)
    assert lin.p2 / BAR == pytest.approx(127, abs=0.5)
    assert R_MID * lin.force_gain == pytest.approx(45_900, rel=0.005)
    assert R_MID**2 * lin.damping == pytest.approx(15_355, rel=0.005)
    assert lin.omega_h / (2 * math.pi) == pytest.approx(10.5, abs=0.1)
    assert lin.zeta_h == pytest.approx(0.69, abs=0.01)
    # Merritt relations
    assert lin.damping_hydraulic == pytest.approx(P.bore_area**2 / lin.flow_pressure_coefficient)
    assert lin.force_gain == pytest.approx(P.bore_area * lin.flow_gain / lin.flow_pressure_coefficient)
    assert lin.damping == pytest.approx(lin.damping_hydraulic + P.viscous_friction)

    # finite differences of the module's own rhs: settle the pressures at perturbed spool / velocity
    p0 = _settled(lin.x0, 0.0, (lin.p1, lin.p2))
    assert p0 == pytest.approx([lin.p1, lin.p2], rel=1e-7)
    hx, hv = 1e-5, 1e-5

    def hforce(p):
        return P.bore_area * p[0] - P.rod_side_area * p[1]

    gain = (hforce(_settled(lin.x0 + hx, 0.0, p0)) - hforce(_settled(lin.x0 - hx, 0.0, p0))) / (2 * hx)
    damp = -(hforce(_settled(lin.x0, hv, p0)) - hforce(_settled(lin.x0, -hv, p0))) / (2 * hv)
    assert lin.force_gain == pytest.approx(gain, rel=1e-4)
    assert lin.damping_hydraulic == pytest.approx(damp, rel=1e-4)

    # hydraulic mode: eigenvalues of the finite-difference Jacobian of the continuous (v, p1, p2) system
    def rhs(z):
        v, p1, p2 = z
        f1, f2 = pressure_rates(P, lin.x0, p1, p2, Y_MID, v)
        force = P.bore_area * p1 - P.rod_side_area * p2 - P.viscous_friction * v
        return np.array([force / m_eq, f1, f2])

    z0 = np.array([0.0, lin.p1, lin.p2])
    steps = np.array([1e-6, 10.0, 10.0])
    jac = np.column_stack([(rhs(z0 + np.eye(3)[i] * steps[i]) - rhs(z0 - np.eye(3)[i] * steps[i])) / (2 * steps[i])
                           for i in range(3)])
    lam = max(np.linalg.eigvals(jac), key=lambda z: z.imag)
    assert abs(lam) == pytest.approx(lin.omega_h, rel=1e-4)
    assert -lam.real / abs(lam) == pytest.approx(lin.zeta_h, rel=1e-4)
    print(f"x0 = {lin.x0:.4f}, p1/p2 = {lin.p1 / BAR:.2f}/{lin.p2 / BAR:.2f} bar, g = {R_MID * lin.force_gain:.0f} "
          f"N m, B = {R_MID**2 * lin.damping:.0f} N m s/rad (hydraulic {R_MID**2 * lin.damping_hydraulic:.0f}), "
          f"f_h = {lin.omega_h / 2 / math.pi:.2f} Hz, zeta = {lin.zeta_h:.3f}")


def test_linearisation_without_mass_and_with_load():
    lin = linearise(P, 0.1, load_force=10e3)
    assert math.isnan(lin.omega_h) and math.isnan(lin.zeta_h)
    assert P.bore_area * lin.p1 - P.rod_side_area * lin.p2 == pytest.approx(10e3, rel=1e-9)
    assert lin.x0 > linearise(P, 0.1).x0


def test_a_divergence_is_described_once_for_the_class_and_the_pipeline():
    from hydrosim.core.hydraulics import kernel

    c = ValveCylinder(P)
    assert c.divergence() is None
    s, _ = c.storage  # what the pipeline steps in place: its divergence flag is read through the cylinder
    s[kernel.VS_DIVERGED], s[kernel.VS_DP1], s[kernel.VS_DP2] = 1.0, math.nan, -math.inf
    assert c.divergence() == "hydraulic state diverged (p1 = nan, p2 = -inf)"
