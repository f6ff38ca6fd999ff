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

from . import law_layouts
from .base import GainError, KernelController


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


class PID(KernelController):
    """PID joint controller (see the module docstring for the law; :func:`controllers.kernels.pid_law`)."""

    name = "pid"
    Gains = PIDGains
    signal_names = law_layouts.PID_SIGNALS.names
    kernel = "pid"
    params_layout = law_layouts.PID_PARAMS
    state_layout = law_layouts.PID_STATE

    def __init__(self, gains: PIDGains, dt: float):
        super().__init__()
        self.gains = gains
        self.dt = float(dt)
        self.needs_velocity = gains.velocity_feedback
        self.params = self.params_layout.pack(kp=gains.kp, ki=gains.ki, kd=gains.kd, tf=gains.tf, u_max=gains.u_max,
                                              velocity_feedback=1.0 if gains.velocity_feedback else 0.0, dt=self.dt)
        self.reset(0.0, 0.0)

    def reset(self, t0: float, y0: float, y_dot0: float = 0.0) -> None:
        self.state[:] = 0.0
        self.signal_values[:] = 0.0

    def update(self, t, y, xd, xd_dot, xd_ddot, y_dot=0.0):
        return _kernels().pid_law(self.params, self.state, self.signal_values, y, xd, xd_dot, y_dot)


def _kernels():
    """The laws' compiled kernels, imported on first use (loading a scenario does not need the compiler)."""
    from . import kernels

    return kernels
