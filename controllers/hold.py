"""The ``hold`` controller: a zero torque command (the joint is left to its actuator and the plant)."""

from __future__ import annotations

from dataclasses import dataclass

from .base import KernelController


@dataclass(frozen=True)
class HoldGains:
    """``hold`` takes no gains."""


class Hold(KernelController):
    """u = 0 N m at every sample."""

    name = "hold"
    Gains = HoldGains
    signal_names = ()
    kernel = "hold"

    def __init__(self, gains: HoldGains | None = None, dt: float = 0.0):
        super().__init__()
        self.gains = gains or HoldGains()
        self.dt = float(dt)

    def reset(self, t0, y0, y_dot0=0.0):
        pass

    def update(self, t, y, xd, xd_dot, xd_ddot, y_dot=0.0):
        return 0.0
