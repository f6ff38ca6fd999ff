"""PID with a filtered derivative, anti-windup by conditional integration, and optional velocity feedback.

Error convention for this law: e_pid = x_d - y (rad), so positive gains push towards the reference.
(The paper's laws use e = x - x_d; the PID is not one of them.)

Discrete law at sample k, period Ts (s)::

    P_k = kp * e_k
    I_k = I_{k-1} + Ts * e_k              (skipped when the output is saturated and e_k drives it further)
    D_k = kd * (x_d' - y')                              if velocity_feedback (y' measured)
    D_k = (tf * D_{k-1} + kd * (e_k - e_{k-1})) / (tf + Ts)   otherwise (backward-Euler filtered derivative)
    u_k = clip(P_k + ki * I_k + D_k, -u_max, u_max)

Units: kp in N m/rad, ki in N m/(rad s), kd in N m s/rad, tf in s, u_max in N m.
"""

from __future__ import annotations

from dataclasses import dataclass

from .base import Controller, GainError


@dataclass(frozen=True)
class PIDGains:
    """Gains of :class:`PID`. ``u_max`` = None means no output limit (and no anti-windup)."""

    kp: float = 0.0
    ki: float = 0.0
    kd: float = 0.0
    tf: float = 0.0
    u_max: float | None = None
    velocity_feedback: bool = False

    def __post_init__(self):
        for name in ("kp", "ki", "kd", "tf"):
            if getattr(self, name) < 0:
                raise GainError(name, f"expected >= 0, got {getattr(self, name)}")
        if self.u_max is not None and self.u_max <= 0:
            raise GainError("u_max", f"expected > 0, got {self.u_max}")


class PID(Controller):
    """PID joint controller (see the module docstring for the law)."""

    name = "pid"
    Gains = PIDGains
    signal_names = ("p_term", "i_term", "d_term", "saturated")

    def __init__(self, gains: PIDGains, dt: float):
        super().__init__()
        self.gains = gains
        self.dt = float(dt)
        self.needs_velocity = gains.velocity_feedback
        self.reset(0.0, 0.0)

    def reset(self, t0: float, y0: float, y_dot0: float = 0.0) -> None:
        self._integral = 0.0
        self._d = 0.0
        self._e_prev: float | None = None
        for k in self._signals:
            self._signals[k] = 0.0

    def update(self, t, y, xd, xd_dot, xd_ddot, y_dot=0.0):
        g, ts = self.gains, self.dt
        e = xd - y
        p = g.kp * e
        if g.velocity_feedback:
            d = g.kd * (xd_dot - y_dot)
        else:
            de = 0.0 if self._e_prev is None else e - self._e_prev
            d = (g.tf * self._d + g.kd * de) / (g.tf + ts)
        self._d = d
        self._e_prev = e
        integral = self._integral + ts * e
        u = p + g.ki * integral + d
        saturated = False
        if g.u_max is not None and abs(u) > g.u_max:
            saturated = True
            # Conditional integration: keep the integrator if this sample's error would wind it further.
            if e * u > 0:
                integral = self._integral
                u = p + g.ki * integral + d
            u = max(-g.u_max, min(g.u_max, u))
        self._integral = integral
        s = self._signals
        s["p_term"], s["i_term"], s["d_term"], s["saturated"] = p, g.ki * integral, d, float(saturated)
        return u
