"""Controllers shared by the tests (importable as ``tests_support``; pytest puts tests/ on sys.path)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from controllers.base import Controller

ROOT = Path(__file__).resolve().parents[1]
ELBOW_STEP = str(ROOT / "scenarios" / "elbow_step.toml")


@dataclass(frozen=True)
class NoGains:
    """No gains."""


class RaisingController(Controller):
    """Zero torque until ``at`` s, then raises RuntimeError."""

    name = "raising"
    Gains = NoGains

    def __init__(self, gains=None, dt=0.0, at=0.3):
        super().__init__()
        self.at = at

    def reset(self, t0, y0, y_dot0=0.0):
        pass

    def update(self, t, y, xd, xd_dot, xd_ddot, y_dot=0.0):
        if t >= self.at - 1e-12:
            raise RuntimeError("deliberate failure")
        return 0.0


class ConstantTorque(Controller):
    """A constant torque command ``u`` N m."""

    name = "constant_torque"
    Gains = NoGains

    def __init__(self, u=0.0, dt=0.0):
        super().__init__()
        self.u = float(u)

    def reset(self, t0, y0, y_dot0=0.0):
        pass

    def update(self, t, y, xd, xd_dot, xd_ddot, y_dot=0.0):
        return self.u
