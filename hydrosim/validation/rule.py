"""Hopsan's acceptance rule for a simulated trace against a reference trace (docs/validation.md, "The rule").

Hopsan's model validation (HopsanCLI, ``ModelValidation.cpp`` with ``compareVectors`` in
``CliUtilities.cpp``, repository Hopsan/hopsan) reads a ``.hvc`` file: per variable a reference column and a
tolerance (0.01 when absent). The reference is interpolated linearly at every logged time of the simulation,
held at its first/last value outside its range (``LookupTable1D::interpolate``). A variable fails when at
any sample |1 - sim/ref| > tolerance, except at samples where |sim| < 1e-100 or |ref| < 1e-10 (not tested).
So the rule is a pointwise relative error, with no allowance near a zero crossing other than the 1e-10.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: samples whose |sim| is below this are not tested (Hopsan: 1e-100)
SIM_FLOOR = 1e-100
#: samples whose |ref| is below this are not tested (Hopsan: 1e-10)
REF_FLOOR = 1e-10


@dataclass(frozen=True)
class Verdict:
    """One variable judged by Hopsan's rule."""

    passed: bool
    tolerance: float
    samples: int  # samples compared
    exempt: int  # samples not tested (|sim| < 1e-100 or |ref| < 1e-10)
    failing: int  # samples with |1 - sim/ref| > tolerance
    worst: float  # the largest |1 - sim/ref| over the tested samples (0 if none)
    worst_time: float  # the time of that sample (nan if none)
    median: float  # the median |1 - sim/ref| over the tested samples (0 if none)

    def to_dict(self) -> dict:
        return {k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in self.__dict__.items()}


def reference_at(t_ref, v_ref, t_sim) -> np.ndarray:
    """The reference at the simulation's times: linear interpolation, held at the ends (Hopsan's table)."""
    return np.interp(np.asarray(t_sim, float), np.asarray(t_ref, float), np.asarray(v_ref, float))


def relative_errors(sim, ref) -> tuple[np.ndarray, np.ndarray]:
    """(|1 - sim/ref| at every sample, mask of the samples Hopsan tests)."""
    sim, ref = np.asarray(sim, float), np.asarray(ref, float)
    tested = ~(np.abs(sim) < SIM_FLOOR) & ~(np.abs(ref) < REF_FLOOR)
    with np.errstate(divide="ignore", invalid="ignore"):
        err = np.where(tested, np.abs(1.0 - sim / np.where(tested, ref, 1.0)), 0.0)
    return err, tested


def judge(t_sim, sim, t_ref, v_ref, tolerance: float = 0.01) -> Verdict:
    """Judge one simulated variable against its reference by Hopsan's rule."""
    t_sim = np.asarray(t_sim, float)
    sim = np.asarray(sim, float)
    if sim.shape != t_sim.shape or sim.ndim != 1:
        raise ValueError("judge: the simulated values and times must be 1-D of one length")
    ref = reference_at(t_ref, v_ref, t_sim)
    err, tested = relative_errors(sim, ref)
    bad = tested & ~(err <= tolerance)  # a NaN fails too
    n = int(tested.sum())
    if n:
        i = int(np.argmax(np.where(tested, np.nan_to_num(err, nan=np.inf), -1.0)))
        worst, worst_t, med = float(err[i]), float(t_sim[i]), float(np.median(err[tested]))
    else:
        worst, worst_t, med = 0.0, float("nan"), 0.0
    return Verdict(passed=not bad.any(), tolerance=float(tolerance), samples=int(sim.size), exempt=int(sim.size - n),
                   failing=int(bad.sum()), worst=worst, worst_time=worst_t, median=med)
