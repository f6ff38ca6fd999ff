"""Tests of controllers.design: gains dataclasses, design rules, matched conversion, warnings."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from controllers.base import GainError
from controllers.design import (
    PDSMCGains,
    PDSMCSPOGains,
    SMCGains,
    SMCSPOGains,
    SPOGains,
    observer_polynomial,
    paper_observer_gains,
    plant_aware_observer_gains,
    psi_hat_over_psi,
)

J303, B303 = 303.0, 15355.0
ALL = (SPOGains, SMCGains, PDSMCGains, SMCSPOGains, PDSMCSPOGains)


# ------------------------------------------------------------------------------------------------
# Design rules
# ------------------------------------------------------------------------------------------------
def test_design_table4_numbers():
    """Table 4 (rows 6-7 swapped back): k1 = 90, k2 = 2700, alpha3 = 3.16, K = 30, c = 30 (SMCSPO);
    K' = 30, kd = 0.5, kp = 15 (PDSMCSPO)."""
    s = SMCSPOGains.table4()
    assert (s.lam, s.eps0, s.eps_c, s.k1, s.k2, s.K, s.c) == (30.0, 1.0, 1.0, 90.0, 2700.0, 30.0, 30.0)
    assert s.alpha3 == pytest.approx(3.16, abs=0.005) and s.alpha3 == math.sqrt(10.0)
    p = PDSMCSPOGains.table4()
    assert (p.k1, p.k2, p.K, p.kd, p.kp, p.eps_c) == (90.0, 2700.0, 30.0, 0.5, 15.0, 1.0)
    assert p.kp / p.kd == 30.0 and p.alpha3 == s.alpha3
    assert SMCSPOGains.from_lambda(30.0) == s
    assert SMCSPOGains.from_mapping({"lam": 30}) == s
    assert PDSMCSPOGains.from_mapping({"lam": 30}) == p


def test_design_eq47_scales_with_eps():
    k1, k2, alpha3 = paper_observer_gains(20.0, eps0=0.5)
    assert (k1, k2, alpha3) == (30.0, 600.0, math.sqrt(20.0 / 3.0))
    g = SMCSPOGains.from_lambda(20.0, eps0=0.5, eps_c=0.25)
    assert (g.K, g.c, g.K / g.eps_c) == (5.0, 20.0, 20.0)


def _error_matrix(k1, k2, alpha3, eps0, b):
    """Observer error dynamics inside the layer on the plant J th'' + B th' = u + D with u = J a + B x2_hat.

    Derived in the test: state (x1e, x2e, psi_hat), input D/J:
    x1e' = -(k1/eps0) x1e + x2e; x2e' = -(k2/eps0) x1e - b x2e + psi_hat - D/J;
    psi_hat' = alpha3^2 (x2_hat' - alpha3 ubar) - alpha3^2 psi_hat = -alpha3^2 (k2/eps0) x1e.
    """
    a1, a2 = k1 / eps0, k2 / eps0
    return np.array([[-a1, 1.0, 0.0], [-a2, -b, 1.0], [-alpha3 ** 2 * a2, 0.0, 0.0]])


def _charpoly3(A):
    """Characteristic polynomial coefficients of a 3x3 matrix from its invariants (no eigenvalues)."""
    minors = sum(np.linalg.det(A[np.ix_([i, j], [i, j])]) for i, j in ((0, 1), (0, 2), (1, 2)))
    return np.array([1.0, -np.trace(A), minors, -np.linalg.det(A)])


@pytest.mark.parametrize("lam", [17.0, 20.0, 30.0, 50.0, 100.0])
def test_design_plant_aware_poles_at_minus_lam(lam):
    """Plant-aware gains on the J = 303, B = 15355 plant: characteristic polynomial = (p + lam)^3.

    The coefficients agree to 1e-12 relative. The roots are a triple root, which moves with the cube
    root of any coefficient error: the gains are doubles, and exact (rational) arithmetic on them gives a
    constant-term error of ~1e-12 on lam^3 = 27000 (lam = 30), i.e. roots spread by ~(1e-12)^(1/3) =
    1e-4 rad/s = 4e-6 relative. So 1e-6 relative on the roots cannot be met by double-precision gains;
    the eigenvalues are checked to 3e-5 relative, the (well-conditioned) coefficients to 1e-12.
    """
    g = plant_aware_observer_gains(lam, 1.0, J303, B303)
    b = B303 / J303
    A = _error_matrix(g.k1, g.k2, g.alpha3, 1.0, b)
    expected = np.array([1.0, 3 * lam, 3 * lam ** 2, lam ** 3])
    np.testing.assert_allclose(_charpoly3(A), expected, rtol=1e-12)
    np.testing.assert_allclose(observer_polynomial(g.k1, g.k2, g.alpha3, 1.0, b), expected, rtol=1e-12)
    ev = np.linalg.eigvals(A)
    assert np.max(np.abs(ev + lam)) / lam < 3e-5


def test_design_paper_poles():
    """Eq. 47 on B = 0: (p + lam)^3; on the J = 303 plant the same gains give a slow pole at -4.02."""
    g = paper_observer_gains(30.0)
    np.testing.assert_allclose(_charpoly3(_error_matrix(*g, 1.0, 0.0)), [1, 90, 2700, 27000], rtol=1e-12)
    ev = np.sort_complex(np.linalg.eigvals(_error_matrix(*g, 1.0, B303 / J303)))
    assert ev[-1].real == pytest.approx(-4.023, abs=1e-3)
    assert psi_hat_over_psi(10j, *g, 1.0) == pytest.approx(30.0 ** 3 / (10j + 30.0) ** 3)


def test_design_plant_aware_without_b_loop_is_nearly_undamped():
    """The plant-aware gains rely on the B*x2_hat loop: without it (b = 0) lam = 30 on the J = 303 link
    leaves poles at -0.18 +- 26.3j (the psi_hat/psi_full cubic)."""
    g = plant_aware_observer_gains(30.0, 1.0, J303, B303)
    ev = np.linalg.eigvals(_error_matrix(*g, 1.0, 0.0))
    assert max(ev.real) == pytest.approx(-0.182, abs=1e-3)
    assert max(ev.imag) == pytest.approx(26.32, abs=1e-2)


def test_design_plant_aware_validity():
    b = B303 / J303
    with pytest.raises(GainError) as info:
        plant_aware_observer_gains(b / 3.0 - 0.01, 1.0, J303, B303)
    assert info.value.name == "lam"
    with pytest.raises(GainError) as info:
        SMCSPOGains.from_mapping({"lam": 15.0, "design": "plant-aware"})
    assert info.value.name == "lam"
    assert plant_aware_observer_gains(30.0, 1.0, 1.0, 0.0) == paper_observer_gains(30.0)
    g = SMCSPOGains.from_lambda(30.0, eps0=2.0, design="plant-aware")
    assert g.k1 == pytest.approx((90.0 - b) * 2.0) and g.design == "plant-aware"
    assert g.k2 == pytest.approx((2700.0 - (90.0 - b) * b) * 2.0)
    assert g.alpha3 ** 2 == pytest.approx(27000.0 / (2700.0 - (90.0 - b) * b))


# ------------------------------------------------------------------------------------------------
# Matched conversion
# ------------------------------------------------------------------------------------------------
def test_design_matched_conversion():
    m = PDSMCGains(K=275.0, kp=8.0, kd=0.5, eps_c=1.0, J=1.0, B=0.0).matched()
    assert isinstance(m, SMCGains) and (m.K, m.c, m.eps_c, m.J, m.B) == (550.0, 16.0, 2.0, 1.0, 0.0)
    p = PDSMCSPOGains.table4()
    s = p.matched()
    assert isinstance(s, SMCSPOGains)
    assert (s.K, s.c, s.eps_c) == (60.0, 30.0, 2.0)  # Table 4's PD column is NOT Table 4's SMC column
    assert (s.k1, s.k2, s.alpha3, s.eps0, s.J, s.B) == (p.k1, p.k2, p.alpha3, p.eps0, p.J, p.B)
    assert s != SMCSPOGains.table4()
    assert s.K / s.eps_c == SMCSPOGains.table4().K / SMCSPOGains.table4().eps_c  # same inside the layer
    q = PDSMCSPOGains.from_lambda(25.0, kd=0.3, eps_c=0.6)
    assert q.matched().K == pytest.approx(25.0 * 0.6 / 0.3) and q.matched().c == pytest.approx(25.0)
    assert q.matched().eps_c == pytest.approx(2.0)


# ------------------------------------------------------------------------------------------------
# from_mapping
# ------------------------------------------------------------------------------------------------
def test_design_explicit_gains_override_and_are_kept():
    g = PDSMCSPOGains.from_mapping({"lam": 30, "K": 4100, "k1": 123.456})
    assert g.K == 4100.0 and g.k1 == 123.456 and g.k2 == 2700.0 and g.kp == 15.0 and g.lam == 30.0
    g = SMCSPOGains.from_mapping({"lam": 30, "eps_c": 0.0, "K": 12.5})
    assert (g.K, g.eps_c) == (12.5, 0.0)
    full = {"K": 30, "c": 30, "k1": 90, "k2": 2700, "alpha3": 3.0, "eps0": 1, "eps_c": 1, "J": 1, "B": 0}
    g = SMCSPOGains.from_mapping(full)
    assert g.alpha3 == 3.0 and g.lam is None and isinstance(g.K, float)
    # a fully explicit observer needs no derivation, even with eps0 = 0 (sign observer)
    g = SPOGains.from_mapping({"lam": 30, "k1": 1, "k2": 2, "alpha3": 3, "eps0": 0})
    assert (g.k1, g.k2, g.alpha3, g.eps0) == (1.0, 2.0, 3.0, 0.0)


@pytest.mark.parametrize("cls,missing", [(SPOGains, "k1"), (SMCGains, "K"), (PDSMCGains, "kp"),
                                         (SMCSPOGains, "c"), (PDSMCSPOGains, "alpha3")])
def test_design_missing_gain_without_lam(cls, missing):
    base = {"K": 30, "c": 30, "kp": 15, "k1": 90, "k2": 2700, "alpha3": 3.0}
    names = {f.name for f in dataclasses.fields(cls)}
    values = {k: v for k, v in base.items() if k in names and k != missing}
    with pytest.raises(GainError) as info:
        cls.from_mapping(values)
    assert info.value.name == missing


_INVALID = [("lam", 0.0), ("lam", -30.0), ("lam", math.nan), ("lam", math.inf), ("eps0", -0.1), ("J", 0.0),
            ("B", -1.0), ("eps_c", -1.0), ("kd", 0.0), ("kd", -0.5), ("K", -1.0), ("alpha3", 0.0),
            ("k1", math.nan), ("c", 0.0), ("kp", -1.0), ("psi_max", -1.0), ("design", "clever"),
            ("lam", "30"), ("K", True)]


@pytest.mark.parametrize("cls,key,value", [
    pytest.param(cls, key, value, id=f"{cls.__name__}-{key}={value!r}")
    for cls in ALL for key, value in _INVALID if key in {f.name for f in dataclasses.fields(cls)}])
def test_design_invalid_gains(cls, key, value):
    with pytest.raises(GainError) as info:
        cls.from_mapping({"lam": 30.0, key: value})
    assert info.value.name == key


@pytest.mark.parametrize("cls", ALL)
def test_design_unknown_gain(cls):
    with pytest.raises(GainError) as info:
        cls.from_mapping({"lam": 30.0, "lamda": 1.0})
    assert info.value.name == "lamda"
    assert "did you mean 'lam'" in str(info.value)


def test_design_direct_construction_is_validated():
    with pytest.raises(GainError) as info:
        SMCSPOGains(K=30, c=30, k1=90, k2=2700, alpha3=math.nan)
    assert info.value.name == "alpha3"
    with pytest.raises(GainError) as info:
        dataclasses.replace(PDSMCSPOGains.table4(), kd=0.0)
    assert info.value.name == "kd"
    with pytest.raises(GainError) as info:
        SMCGains.from_lambda(30.0, eps_c=0.0)  # K = lam*eps_c would be 0: not derived silently
    assert info.value.name == "K"
    with pytest.raises(dataclasses.FrozenInstanceError):
        SMCSPOGains.table4().K = 1.0  # type: ignore[misc]


# ------------------------------------------------------------------------------------------------
# Warnings
# ------------------------------------------------------------------------------------------------
def test_design_table4_warnings():
    (w,) = SMCSPOGains.table4().warnings()
    assert "Eq. 26" in w and "K = 30" in w and "8100" in w
    (w,) = PDSMCSPOGains.table4().warnings()
    assert "Eq. 42" in w and "K' = 30" in w and "4050" in w


def test_design_warnings_conditions():
    assert SMCSPOGains.from_mapping({"lam": 30, "K": 8101}).warnings() == []
    assert PDSMCSPOGains.from_mapping({"lam": 30, "K": 4051}).warnings() == []
    # Eq. 30 only with a stated bound psi_max (rad/s^2)
    assert SMCGains(K=550.0, c=16.0, J=1.0, B=0.0).warnings() == []
    assert SMCGains(K=550.0, c=16.0, J=1.0, B=0.0, psi_max=500.0).warnings() == []
    (w,) = SMCGains(K=450.0, c=16.0, J=1.0, B=0.0, psi_max=500.0).warnings()
    assert "Eq. 30" in w and "500" in w
    assert PDSMCGains(K=275.0, kp=8.0, kd=0.5, psi_max=500.0).warnings() == []  # Table 2: 275 > 250
    (w,) = PDSMCGains(K=240.0, kp=8.0, kd=0.5, psi_max=500.0).warnings()
    assert "Eq. 30" in w and "250" in w
    ws = SMCSPOGains.from_mapping({"lam": 30, "K": 9000, "psi_max": 9500}).warnings()
    assert any("Eq. 30" in w for w in ws) and any("k2 > |psi|" in w for w in ws)
    (w,) = PDSMCGains(K=275.0, kp=8.0, kd=1.5).warnings()
    assert "0 < kd < 1" in w
    assert any("eps0 = 0" in w for w in SMCSPOGains(K=1, c=1, k1=1, k2=1, alpha3=1, eps0=0).warnings())
