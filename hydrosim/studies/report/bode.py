"""Frequency responses: the complex gain of a signal by a sine fit (:func:`phasor`), the time steps of a
frequency-response run, a first-order low-pass fitted through measured gains, and the paper's analytic
transfer functions (Eqs. 48-52, and Eq. 32's first order inside the boundary layer).
"""

from __future__ import annotations

import math

import numpy as np


def bode_steps(omega: float) -> tuple[float, float]:
    """(physics_dt, control_dt) of a frequency-response run: 1e-4 s only where the frequency needs it."""
    return (1e-4 if omega >= 10.0 else 1e-3), (1e-4 if omega >= 100.0 else 1e-3)


def phasor(t: np.ndarray, x: np.ndarray, omega: float) -> complex:
    """X with x(t) ~ Re(X exp(j omega t)) + const, by least squares (sin, cos, constant)."""
    basis = np.column_stack([np.cos(omega * t), np.sin(omega * t), np.ones_like(t)])
    (b, a, _), *_ = np.linalg.lstsq(basis, x, rcond=None)
    return complex(b, -a)


def fit_first_order(omegas, gains) -> tuple[float, float]:
    """(G0, break frequency) of |H| = G0/sqrt(1 + (w/wb)^2) through measured |H|: 1/|H|^2 = A + B w^2 is
    linear in w^2; solved by relative least squares."""
    w2 = np.asarray(omegas, float) ** 2
    y = 1.0 / np.asarray(gains, float) ** 2
    basis = np.column_stack([np.ones_like(w2), w2]) / y[:, None]
    (a, b), *_ = np.linalg.lstsq(basis, np.ones_like(y), rcond=None)
    return float(1.0 / math.sqrt(a)), float(math.sqrt(a / b))


def eq48(p, lam):
    return lam ** 3 / (p + lam) ** 3


def eq50(p, lam):
    """s/psi of SMCSPO in the sliding phase (Eq. 50)."""
    return (p ** 3 + 5 * lam * p ** 2 + 10 * lam ** 2 * p) / (p + lam) ** 4


def eq49(p, lam, kp, kd):
    """s/psi of PDSMCSPO in the sliding phase (Eq. 49; = kd * Eq. 50 when kp = kd*lam)."""
    return (kd * p ** 3 + p ** 2 * (kp + 4 * kd * lam) + p * (kp * lam + 9 * lam ** 2 * kd)) / (p + lam) ** 4


def eq52(p, lam):
    """e/psi of SMCSPO (Eq. 52)."""
    return eq50(p, lam) / (p + lam)


def eq51(p, lam, kp, kd):
    """e/psi of PDSMCSPO, Eq. 51 corrected: denominator kd*(p + lam)^5 (equals Eq. 52 when kp = kd*lam)."""
    return eq49(p, lam, kp, kd) / (kd * (p + lam))


def first_order(p, gain, pole):
    """gain/(p + pole): s/psi inside the layer, SMC (1, K/eps_c) and PDSMC (kd, K'/eps_c, Eq. 32)."""
    return gain / (p + pole)
