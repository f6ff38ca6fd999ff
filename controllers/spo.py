"""The sliding perturbation observer (SPO, Eqs. 8-13 corrected) and the ``spo`` monitoring controller.

Model (Eq. 8): th'' = alpha3*ubar + psi, with psi an acceleration (rad/s^2). On the plant
J*th'' + B*th' = u + D driven by u = J*alpha3*ubar + B*x2_hat (Eq. 60, corrected) this holds with
psi = D/J + (B/J)*(x2_hat - x2) (+ model error/J); the physical disturbance estimate is D_hat = J*psi_hat.

Observer, sampled at period Ts, with x1_err = x1_hat - y (y the measured position), sigma = sat(x1_err/eps0)
(sign() when eps0 = 0) and psi_hat = alpha3*(alpha3*x2_hat - x3_hat) (Eq. 12)::

    x1_hat' = x2_hat - k1*sigma                                       (Eq. 11; alpha1 = 0)
    x2_hat' = -k2*sigma + alpha3*ubar + psi_hat                       (Eq. 11 + psi_hat; alpha2 = 0)
    x3_hat' = alpha3^2*(alpha3*x2_hat + ubar - x3_hat)                (Eq. 12)

integrated by forward Euler with the values at the sample (step 5 of "One control step" in
docs/paper.md). Departures from the printed text and why:

- Eq. 11: ``+ psi_hat`` added to x2_hat' (as in Eq. 5). Without it the estimation-error dynamics are not
  Eq. 14 and psi_hat/psi is not Eq. 48.
- Eqs. 11, 13: the saturation is sat(x1_err/eps0) of the estimation error x1_err (Eq. 13 prints
  sat(x1_hat)); alpha1 = alpha2 = 0 (the paper's design uses k1, k2 only).
- Eq. 14 row 3: alpha3^3 (not alpha3) multiplies x2_err, consistent with Eq. 12.

With these, inside the layer the errors obey x1e' = -(k1/eps0)*x1e + x2e, x2e' = -(k2/eps0)*x1e + psi_hat
- psi and psi_hat' = -alpha3^2*(k2/eps0)*x1e: psi_hat/psi = alpha3^2 (k2/eps0) / (p^3 + (k1/eps0) p^2 +
(k2/eps0) p + alpha3^2 (k2/eps0)), which is lam^3/(p+lam)^3 (Eq. 48) for the Eq. 47 gains. Forward Euler
makes psi_hat an exact discrete integrator: psi_hat[k+1] = psi_hat[k] - Ts*alpha3^2*k2*sigma[k].

Units: positions rad, x2_hat rad/s, psi_hat rad/s^2, x3_hat rad/s^(3/2) (alpha3*x2), ubar such that
alpha3*ubar is in rad/s^2, D_hat and torques N m.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from . import law_layouts
from .base import KernelController
from .design import SPOGains


class Innovation(NamedTuple):
    """What the observer makes of a measurement y before its update (all at the current sample).

    x1_err = x1_hat - y (rad); sigma = sat(x1_err/eps0); inside: |x1_err| <= eps0; psi_hat (rad/s^2);
    x1_hat_dot = x2_hat - k1*sigma (rad/s), the observer's estimate of the velocity used by s_hat.
    """

    x1_err: float
    sigma: float
    inside: bool
    psi_hat: float
    x1_hat_dot: float


class SPOEstimates(NamedTuple):
    """The observer's state: x1_hat (rad), x2_hat (rad/s), x3_hat, psi_hat (rad/s^2), D_hat (N m)."""

    x1_hat: float
    x2_hat: float
    x3_hat: float
    psi_hat: float
    D_hat: float


class SPO:
    """Sliding perturbation observer: a pure state machine (no torque output).

    Use: ``reset(y0)``; then at every sample ``step(y, ubar)`` with the measured position y (rad) and the
    normalised control ubar applied over the coming period (convert a torque with :meth:`ubar_from_torque`).
    A control law that needs the innovation to compute ubar calls ``inn = innovation(y)``, computes ubar,
    then ``advance(inn, ubar)`` (same result as ``step(y, ubar)``, without recomputing).
    """

    def __init__(self, gains: SPOGains, dt: float):
        dt = float(dt)
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt: expected a sample period > 0 s, got {dt}")
        self.gains = gains
        self.dt = dt
        #: x1_hat, x2_hat, x3_hat (law_layouts.SPO_STATE; advanced in place by kernels.spo_advance)
        self.state = law_layouts.SPO_STATE.zeros()
        self.reset(0.0)

    def reset(self, y0: float, y_dot0: float = 0.0) -> None:
        """Start at x1_hat = y0, x2_hat = y_dot0 (the known initial velocity, 0 by default), psi_hat = 0."""
        self.state[0] = float(y0)
        self.state[1] = float(y_dot0)
        self.state[2] = self.gains.alpha3 * self.state[1]  # psi_hat = alpha3*(alpha3*x2_hat - x3_hat) = 0

    # -- conversions (Eq. 60 corrected: u = J*alpha3*ubar + B*x2_hat) ------------------------------
    def ubar_from_torque(self, u: float) -> float:
        """ubar = (u - B*x2_hat)/(J*alpha3) for a joint torque u (N m), at the current estimate."""
        g = self.gains
        return (u - g.B * self.x2_hat) / (g.J * g.alpha3)

    def torque_from_ubar(self, ubar: float) -> float:
        """u = J*alpha3*ubar + B*x2_hat (N m), Eq. 60 corrected."""
        g = self.gains
        return g.J * g.alpha3 * ubar + g.B * self.x2_hat

    # -- the observer (kernels.spo_innovation / spo_advance) ----------------------------------------
    @property
    def psi_hat(self) -> float:
        a3 = self.gains.alpha3
        return a3 * (a3 * self.x2_hat - self.x3_hat)

    @property
    def x1_hat(self) -> float:
        return float(self.state[0])

    @property
    def x2_hat(self) -> float:
        return float(self.state[1])

    @property
    def x3_hat(self) -> float:
        return float(self.state[2])

    @property
    def estimates(self) -> SPOEstimates:
        psi_hat = self.psi_hat
        return SPOEstimates(self.x1_hat, self.x2_hat, self.x3_hat, psi_hat, self.gains.J * psi_hat)

    def innovation(self, y: float) -> Innovation:
        """Step 1 of the control step: x1_err, sigma, inside, psi_hat, x1_hat_dot (no state change)."""
        g = self.gains
        x1_err, sigma, inside, psi_hat, x1_hat_dot = _kernels().spo_innovation(
            self.x1_hat, self.x2_hat, self.x3_hat, float(y), g.k1, g.alpha3, g.eps0)
        return Innovation(x1_err, sigma, inside != 0.0, psi_hat, x1_hat_dot)

    def advance(self, inn: Innovation, ubar: float) -> None:
        """Step 5: one forward-Euler step of Eqs. 11-12 (corrected) over dt with the sample's values."""
        g = self.gains
        _kernels().spo_advance(self.state, self.dt, g.k2, g.alpha3, inn.x1_hat_dot, inn.sigma, inn.psi_hat, float(ubar),
                            1.0 if "eq11" in g.printed else 0.0)

    def step(self, y: float, ubar: float) -> None:
        """Observe y (rad) with the normalised control ubar held over the coming period."""
        self.advance(self.innovation(y), ubar)


class SPOController(KernelController):
    """``spo``: the sliding perturbation observer on a joint, as a controller that outputs zero torque.

    It estimates x1_hat, x2_hat, psi_hat (rad/s^2) and D_hat = J*psi_hat (N m) from the position only.

    Applied torque: call :meth:`observe` with the torque u (N m) that is held on the joint from the
    current sample on, *before* :meth:`update` at that sample (the observer then uses
    ubar = (u - B*x2_hat)/(J*alpha3), Eq. 60); the value is kept until changed, and ``observe(None)`` or
    :meth:`reset` forgets it. Until told, ubar = 0: the model is th'' = psi, so psi_hat estimates the
    joint's whole acceleration and D_hat = J*psi_hat the net torque u + D - B*th'.
    If the torque is told one sample late (after update), the observer runs with a one-sample delay.
    Gains: the "plant-aware" design assumes the torque is told (its pole placement relies on the
    B*x2_hat term of Eq. 60: psi = D/J + (B/J)*(x2_hat - x2)); with ubar = 0 that loop is absent, so use
    the "paper" design (on the J = 303 link the plant-aware lam = 30 gains would leave the observer with
    poles at -0.18 +- 26.3j, nearly undamped).

    The returned torque is always 0 N m: as a controller of its own joint this is ``hold`` plus logging.
    """

    name = "spo"
    Gains = SPOGains
    signal_names = law_layouts.SPO_SIGNALS.names
    needs_velocity = False
    kernel = "spo"
    params_layout = law_layouts.SPO_PARAMS
    state_layout = law_layouts.SPO_STATE

    def __init__(self, gains: SPOGains, dt: float):
        super().__init__()
        self.gains = gains
        self.dt = float(dt)
        self.observer = SPO(gains, dt)
        self.state = self.observer.state  # one state: the observer's
        self.params = self.params_layout.pack(J=gains.J, B=gains.B, k1=gains.k1, k2=gains.k2, alpha3=gains.alpha3,
                                              eps0=gains.eps0, dt=self.dt,
                                              printed_eq11=1.0 if "eq11" in gains.printed else 0.0)
        self._torque: float | None = None
        self.reset(0.0, 0.0)

    def observe(self, torque: float | None) -> None:
        """The joint torque (N m) applied from the current sample on; None: unknown (ubar = 0)."""
        self._torque = None if torque is None else float(torque)

    def reset(self, t0: float, y0: float, y_dot0: float = 0.0) -> None:
        self.observer.reset(y0, y_dot0)
        self._torque = None
        self.signal_values[:] = 0.0

    def update(self, t, y, xd, xd_dot, xd_ddot, y_dot=0.0):
        told = self._torque is not None
        return _kernels().spo_observe(self.params, self.state, self.signal_values, float(y),
                                      self._torque if told else 0.0, 1.0 if told else 0.0)

    def warnings(self) -> list[str]:
        return self.gains.warnings()


__all__ = ["Innovation", "SPO", "SPOController", "SPOEstimates"]


def _kernels():
    """The laws' compiled kernels, imported on first use (loading a scenario does not need the compiler)."""
    from . import kernels

    return kernels
