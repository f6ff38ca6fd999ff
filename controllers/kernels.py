"""The numerical cores of the control laws: plain functions on floats and float64 arrays.

This is the one implementation of each law. The controller classes (:mod:`controllers.pid`,
:mod:`controllers.smc`, :mod:`controllers.spo`) hold their gains and state in small arrays and call these
functions; the testbed's sample pipeline (:mod:`hydrosim.core.pipeline`) calls the same functions from its one
compiled loop. They are compiled by :func:`controllers.jit.jit` (numba) when it is on, else they run as
the Python functions below; both give the same numbers.

Every vector is laid out by a :class:`~controllers.layout.Layout` of :mod:`controllers.law_layouts` (re-exported
here): the parameter vector (``*_PARAMS``), the state (``*_STATE``) and the signals (``*_SIGNALS``, the
controller's ``signal_names``). The classes pack their vectors with these layouts; the kernels index them with
the constants unpacked from the same layouts. ``LAWS`` maps a law's name to the identifier the pipeline
dispatches on (:func:`law_update`); an identifier outside ``LAWS`` raises, it never commands 0.
"""

from __future__ import annotations

import math

import numpy as np

from .jit import JIT, jit
from .law_layouts import (  # noqa: F401 - re-exported: kernels.PID_PARAMS etc. are the laws' layouts
    A3,
    B_,
    DT,
    EMPTY,
    EPS0,
    EPSC,
    F_B,
    F_C,
    F_EPSC,
    F_J,
    F_KD,
    F_KP,
    F_KSW,
    FG_ASW,
    FG_LAYER,
    FG_S,
    FG_S_KD,
    FULL_STATE,
    FULL_STATE_PARAMS,
    FULL_STATE_SIGNALS,
    G_DTERM,
    G_ITERM,
    G_PTERM,
    G_SAT,
    GIN,
    GOUT,
    HOLD,
    J_,
    K1,
    K2,
    KD,
    KP,
    KSW,
    LAWS,
    OBSERVER,
    OBSERVER_PARAMS,
    OBSERVER_SIGNALS,
    OG_ASW,
    OG_CTRL_LAYER,
    OG_D,
    OG_OBS_LAYER,
    OG_PSI,
    OG_S,
    OG_S_HAT,
    OG_S_HAT_KD,
    OG_S_KD,
    OG_UBAR,
    OG_X1,
    OG_X1_ERR,
    OG_X2,
    OG_X3,
    P_KD,
    P_KI,
    P_KP,
    P_TF,
    P_TS,
    P_UMAX,
    P_VFB,
    PID,
    PID_PARAMS,
    PID_SIGNALS,
    PID_STATE,
    PR11,
    PR24,
    S_A3,
    S_B,
    S_EPS0,
    S_J,
    S_K1,
    S_K2,
    S_PR11,
    S_TS,
    SG_D,
    SG_OBS_LAYER,
    SG_PSI,
    SG_UBAR,
    SG_X1,
    SG_X1_ERR,
    SG_X2,
    SG_X3,
    SPO,
    SPO_PARAMS,
    SPO_SIGNALS,
    SPO_STATE,
    X1_HAT,
    X2_HAT,
    X3_HAT,
    X_D,
    X_EPREV,
    X_HASPREV,
    X_INT,
    C,
)

__all__ = ["JIT", "LAWS", "law_update", "jit"]


def _sat_layer(s, eps):
    """sat(s/eps), with eps = 0 meaning sign(s) (sign(0) = 0)."""
    if eps > 0.0:
        z = s / eps
        return -1.0 if z < -1.0 else (1.0 if z > 1.0 else z)
    return 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)


sat_layer = jit(_sat_layer)


def _pid_law(p, x, sig, y, xd, xd_dot, y_dot):
    kp, ki, kd, tf, u_max, vel_fb, ts = p[P_KP], p[P_KI], p[P_KD], p[P_TF], p[P_UMAX], p[P_VFB], p[P_TS]
    e = xd - y
    pt = kp * e
    if vel_fb != 0.0:
        d = kd * (xd_dot - y_dot)
    else:
        de = e - x[X_EPREV] if x[X_HASPREV] != 0.0 else 0.0
        d = (tf * x[X_D] + kd * de) / (tf + ts)
    x[X_D] = d
    x[X_EPREV] = e
    x[X_HASPREV] = 1.0
    integral = x[X_INT] + ts * e
    u = pt + ki * integral + d
    saturated = 0.0
    if abs(u) > u_max:
        saturated = 1.0
        if e * u > 0:  # conditional integration: keep the integrator when e would wind it further
            integral = x[X_INT]
            u = pt + ki * integral + d
        u = max(-u_max, min(u_max, u))
    x[X_INT] = integral
    sig[G_PTERM] = pt
    sig[G_ITERM] = ki * integral
    sig[G_DTERM] = d
    sig[G_SAT] = saturated
    return u


pid_law = jit(_pid_law)


def _full_state_law(p, sig, y, xd, xd_dot, xd_ddot, y_dot):
    j, b, kp, kd, c, k_sw, eps_c = p[F_J], p[F_B], p[F_KP], p[F_KD], p[F_C], p[F_KSW], p[F_EPSC]
    e = y - xd
    e_dot = y_dot - xd_dot
    s = kd * e_dot + kp * e
    a_sw = -k_sw * sat_layer(s, eps_c)
    u = j * (a_sw + xd_ddot - c * e_dot) + b * y_dot
    sig[FG_S] = s
    sig[FG_S_KD] = s / kd
    sig[FG_LAYER] = 1.0 if abs(s) <= eps_c else 0.0
    sig[FG_ASW] = a_sw
    return u


full_state_law = jit(_full_state_law)


def _spo_innovation(x1, x2, x3, y, k1, alpha3, eps0):
    """(x1_err, sigma, inside, psi_hat, x1_hat_dot) of the observer state at measurement y (Eqs. 11-13)."""
    x1_err = x1 - y
    sigma = sat_layer(x1_err, eps0)
    inside = 1.0 if abs(x1_err) <= eps0 else 0.0
    psi_hat = alpha3 * (alpha3 * x2 - x3)
    return x1_err, sigma, inside, psi_hat, x2 - k1 * sigma


spo_innovation = jit(_spo_innovation)


def _spo_advance(x, ts, k2, alpha3, x1_hat_dot, sigma, psi_hat, ubar, printed_eq11):
    """One forward-Euler step of Eqs. 11-12 (corrected) with the sample's values, in place on x.

    ``printed_eq11`` = 0.0 (the default of every parameter vector): Eq. 11 corrected, x2_hat' has
    + psi_hat (as Eq. 5); 1.0: Eq. 11 as printed, without it (docs/paper.md, "Eq. 11").
    """
    x2 = x[X2_HAT]
    x[X1_HAT] += ts * x1_hat_dot
    if printed_eq11 == 0.0:
        x[X2_HAT] = x2 + ts * (-k2 * sigma + alpha3 * ubar + psi_hat)
    else:
        x[X2_HAT] = x2 + ts * (-k2 * sigma + alpha3 * ubar)
    x[X3_HAT] += ts * alpha3 * alpha3 * (alpha3 * x2 + ubar - x[X3_HAT])


spo_advance = jit(_spo_advance)


def _observer_law(p, x, sig, y, xd, xd_dot, xd_ddot, y_dot):
    kp, kd, c, alpha3 = p[KP], p[KD], p[C], p[A3]
    x1_hat, x2_hat = x[X1_HAT], x[X2_HAT]
    x1_err, sigma, inside, psi_hat, x1_hat_dot = spo_innovation(x1_hat, x2_hat, x[X3_HAT], y, p[K1], alpha3, p[EPS0])
    s_hat = kd * (x1_hat_dot - xd_dot) + kp * (x1_hat - xd)
    a_sw = -p[KSW] * sat_layer(s_hat, p[EPSC])
    if p[PR24] != 0.0:  # Eqs. 24/40 as printed: x1_err*{...}, linear at every x1_err (docs/paper.md, "Eq. 24")
        a = a_sw + p[GIN] * (x1_err / p[EPS0]) - c * (x2_hat - xd_dot) - psi_hat + xd_ddot
    else:
        a = (a_sw + (p[GIN] if inside != 0.0 else p[GOUT]) * sigma - c * (x2_hat - xd_dot) - psi_hat + xd_ddot)
    ubar = a / alpha3
    u = p[J_] * a + p[B_] * x2_hat
    s = kd * (y_dot - xd_dot) + kp * (y - xd)
    sig[OG_S] = s
    sig[OG_S_HAT] = s_hat
    sig[OG_S_KD] = s / kd
    sig[OG_S_HAT_KD] = s_hat / kd
    sig[OG_PSI] = psi_hat
    sig[OG_D] = p[J_] * psi_hat
    sig[OG_X1] = x1_hat
    sig[OG_X2] = x2_hat
    sig[OG_X3] = x[X3_HAT]
    sig[OG_X1_ERR] = x1_err
    sig[OG_OBS_LAYER] = inside
    sig[OG_CTRL_LAYER] = 1.0 if abs(s_hat) <= p[EPSC] else 0.0
    sig[OG_UBAR] = ubar
    sig[OG_ASW] = a_sw
    spo_advance(x, p[DT], p[K2], alpha3, x1_hat_dot, sigma, psi_hat, ubar, p[PR11])
    return u


observer_law = jit(_observer_law)


def _spo_observe(p, x, sig, y, torque, told):
    """The SPO alone: observe y with the torque held from this sample on (``told`` = 0: unknown, ubar = 0)."""
    j, b, k1, k2, alpha3, eps0, ts = p[S_J], p[S_B], p[S_K1], p[S_K2], p[S_A3], p[S_EPS0], p[S_TS]
    x1_err, sigma, inside, psi_hat, x1_hat_dot = spo_innovation(x[X1_HAT], x[X2_HAT], x[X3_HAT], y, k1, alpha3, eps0)
    ubar = (torque - b * x[X2_HAT]) / (j * alpha3) if told != 0.0 else 0.0
    sig[SG_PSI] = psi_hat
    sig[SG_D] = j * psi_hat
    sig[SG_X1] = x[X1_HAT]
    sig[SG_X2] = x[X2_HAT]
    sig[SG_X3] = x[X3_HAT]
    sig[SG_X1_ERR] = x1_err
    sig[SG_OBS_LAYER] = inside
    sig[SG_UBAR] = ubar
    spo_advance(x, ts, k2, alpha3, x1_hat_dot, sigma, psi_hat, ubar, p[S_PR11])
    return 0.0


spo_observe = jit(_spo_observe)


def _law_update(law, p, x, sig, y, xd, xd_dot, xd_ddot, y_dot):
    """Dispatch on the law identifier (the pipeline's inner call); an unknown identifier raises."""
    if law == PID:
        return pid_law(p, x, sig, y, xd, xd_dot, y_dot)
    if law == FULL_STATE:
        return full_state_law(p, sig, y, xd, xd_dot, xd_ddot, y_dot)
    if law == OBSERVER:
        return observer_law(p, x, sig, y, xd, xd_dot, xd_ddot, y_dot)
    if law == SPO:
        return spo_observe(p, x, sig, y, 0.0, 0.0)
    if law == HOLD:
        return 0.0
    raise ValueError("unknown law identifier")


law_update = jit(_law_update)


def array(values) -> np.ndarray:
    """A float64 vector of ``values`` (None stands for inf: 'no limit')."""
    return np.array([math.inf if v is None else float(v) for v in values], dtype=np.float64)
