"""What a step of the step API returns: one world's :class:`Observation` (its external joints'
:class:`JointObservation`) and the array form's :class:`BatchObservation` over N worlds.

Each is a frozen dataclass. The step path builds one or two per call, so each has a maker beside it that fills
its fields without the frozen dataclass's per-field ``object.__setattr__`` (the same object, field for field:
tests/test_session.py, tests/test_batch.py); a maker per class, because a general one (``**fields`` or a
zip of names) costs more than the saving on a path of a few microseconds.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class JointObservation:
    """What one external joint's sensors give at a sample, and its reference.

    ``y``: the measured position (rad; noise, quantization and sensor faults applied); ``y_dot``: the
    measured velocity (rad/s; the joint velocity: the velocity sensor is ideal, as for the bundled laws);
    ``ref``, ``ref_d``, ``ref_dd``: the reference (rad, rad/s, rad/s^2)."""

    y: float
    y_dot: float
    ref: float
    ref_d: float
    ref_dd: float


@dataclass(frozen=True)
class Observation:
    """A sample of the run: its time (s), the due external joints' observations, and whether the run ended
    (``status``: running, complete, diverged, failed, partial; ``message`` says why)."""

    t: float
    joints: Mapping[str, JointObservation]
    due: tuple[str, ...]
    done: bool
    status: str
    message: str = ""


def joint_observation(z: list[float]) -> JointObservation:
    """``JointObservation(*z)``, made as its frozen dataclass makes it but without its five ``object.__setattr__``
    calls (the one-world step path builds one per due joint and sample); equal to it, field for field."""
    d = (o := object.__new__(JointObservation)).__dict__
    d["y"], d["y_dot"], d["ref"], d["ref_d"], d["ref_dd"] = z
    return o


def running(t: float, joints: dict[str, JointObservation]) -> Observation:
    """``Observation(t, joints, tuple(joints), False, "running")``, made as :func:`joint_observation` makes its
    object."""
    d = (o := object.__new__(Observation)).__dict__
    d["t"], d["joints"], d["due"], d["done"], d["status"], d["message"] = t, joints, tuple(joints), False, "running", ""
    return o


@dataclass(frozen=True)
class BatchObservation:
    """Every world's observation as arrays (``BatchSession.step(..., arrays=True)``): ``t`` (N,) s; ``obs``
    (N, externals, 5): per external joint (in ``BatchSession.columns`` order) y, y_dot, ref, ref_d, ref_dd (rad,
    rad/s, rad, rad/s, rad/s^2, as :class:`JointObservation`); ``due`` (N, externals): the joint has a sample
    there (else its y, y_dot are from its last sample); ``done`` (N,): the world's run has ended;
    ``status`` (N,) its status ("running", "complete", "diverged", "failed", "partial"); ``applied`` (N,) int64:
    the trace row at which the world's last step applied its commands (its Session's ``applied_row``), -1 when
    it has none (no step since its reset)."""

    t: np.ndarray
    obs: np.ndarray
    due: np.ndarray
    done: np.ndarray
    status: np.ndarray
    applied: np.ndarray


def batch_observation(t, obs, due, done, status, applied) -> BatchObservation:
    """``BatchObservation(t, obs, due, done, status, applied)``, made without the frozen dataclass's six
    ``object.__setattr__`` calls (as :func:`joint_observation` makes its object; one per array step);
    equal to it, field for field (tests/test_batch.py)."""
    d = (o := object.__new__(BatchObservation)).__dict__
    d["t"], d["obs"], d["due"], d["done"], d["status"], d["applied"] = t, obs, due, done, status, applied
    return o
