"""The Trace: everything a run produced, as numpy columns. Every output is a pure function of it.

One row per base control sample (the greatest common divisor of the joints' control periods). Column
names are ``"<joint>/<signal>"`` with at least ``q`` (rad), ``qd`` (rad/s), ``ref`` (rad), ``ref_d``
(rad/s), ``ref_dd`` (rad/s^2), ``error`` (q - ref, rad), ``u`` (commanded torque, N m), ``applied``
(joint torque MuJoCo applied through the actuator during the step that starts at the sample, N m),
``disturbance`` (N m), ``y`` (the measured position the controller saw, rad), and every internal signal
the joint's controller exposes. A joint whose controller runs slower than the base rate holds its last
values in between (zero-order hold), so the columns show exactly what was applied.

Body poses (world frame, m and unit quaternions w, x, y, z) are kept per row for the 3D view, with the
model's static geometry.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

STATUSES = ("complete", "partial", "diverged", "failed")


@dataclass(frozen=True)
class GeomSpec:
    """A visual geom of the model, in its body's frame.

    type: one of "plane", "sphere", "capsule", "ellipsoid", "cylinder", "box" (MuJoCo's names);
    size: MuJoCo's size triple (m); pos: (3,) m; quat: (4,) w, x, y, z; rgba: (4,) in [0, 1].
    """

    name: str
    body: str
    type: str
    size: tuple[float, float, float]
    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float]
    rgba: tuple[float, float, float, float]


@dataclass(frozen=True)
class Trace:
    """The result of one run.

    ``t``: (N,) sample times in s. ``columns``: name -> (N,) float array. ``joints``: the joints in
    model order; ``controllers``: joint -> controller name. ``body_names``: the moving bodies;
    ``body_pos``: (N, nbody, 3) m; ``body_quat``: (N, nbody, 4) w, x, y, z. ``geometry``: static geoms.
    ``status``: "complete" or, when the run stopped early, "partial" (interrupted), "diverged" (state
    not finite or unstable) or "failed" (a controller raised); ``message`` says why.
    """

    scenario: str
    t: np.ndarray
    columns: dict[str, np.ndarray]
    joints: tuple[str, ...]
    controllers: dict[str, str]
    body_names: tuple[str, ...] = ()
    body_pos: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3)))
    body_quat: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 4)))
    geometry: tuple[GeomSpec, ...] = ()
    status: str = "complete"
    message: str = ""
    warnings: tuple[str, ...] = ()
    events: dict = field(default_factory=dict)  # joint -> actuator event counters (e.g. end-stop hits)

    def __post_init__(self):
        if self.status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {self.status!r}")
        n = len(self.t)
        for name, col in self.columns.items():
            if len(col) != n:
                raise ValueError(f"column {name!r} has {len(col)} rows, t has {n}")

    def __len__(self) -> int:
        return len(self.t)

    def col(self, joint: str, signal: str) -> np.ndarray:
        """The column ``"<joint>/<signal>"``."""
        return self.columns[f"{joint}/{signal}"]

    def signals(self, joint: str) -> list[str]:
        """The signal names recorded for ``joint``, in column order."""
        prefix = joint + "/"
        return [k[len(prefix):] for k in self.columns if k.startswith(prefix)]

    def rows(self, start: int, stop: int) -> Trace:
        """The rows [start, stop) as a Trace (for streaming a run in chunks)."""
        return Trace(
            scenario=self.scenario,
            t=self.t[start:stop],
            columns={k: v[start:stop] for k, v in self.columns.items()},
            joints=self.joints,
            controllers=self.controllers,
            body_names=self.body_names,
            body_pos=self.body_pos[start:stop],
            body_quat=self.body_quat[start:stop],
            geometry=self.geometry,
            status=self.status,
            message=self.message,
            warnings=self.warnings,
            events=self.events,
        )
