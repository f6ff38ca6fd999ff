"""The paper's claims and how they are judged: their ids, the verdicts, the judging rules (margins, tolerances,
windows), the verdict of a claim (:func:`classify`) and :class:`Claim`, one judged claim as the report writes it.

The claims themselves are measured in :mod:`~hydrosim.studies.report.claims_pdsmc` (Sec. 3.1, SMC vs PDSMC),
:mod:`~hydrosim.studies.report.claims_spo` (the observer and the SPO laws' Bode plots) and
:mod:`~hydrosim.studies.report.claims_response` (step and sine tracking).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

CLAIM_IDS = (
    "pdsmc_less_chattering",
    "pdsmc_smaller_switching_gain",
    "pdsmc_lower_break_frequency",
    "table3_frequency_cases",
    "spo_estimate_lowpass",
    "pdsmcspo_surface_attenuation",
    "pdsmcspo_error_attenuation",
    "pdsmcspo_faster_step",
    "pdsmcspo_faster_surface",
    "pdsmcspo_smaller_tracking_error",
    "larger_lambda_smaller_error",
)
VERDICTS = ("holds", "holds_only_unmatched", "does_not_hold", "not_testable")
GAINS = ("paper", "matched", "both")

# ------------------------------------------------------------------------------------- judging rules
MARGIN = 0.05
""""A smaller than B" means A < (1 - MARGIN)*B (a 5 % margin); otherwise they count as equal."""
MARGIN_DB = 20.0 * math.log10(1.0 - MARGIN)
"""The same margin on a gain in dB: -0.446 dB."""
BODE_TOL_DB = 0.5
"""A measured Bode point agrees with its analytic transfer function within this (dB)."""
AFFECT_DB = 3.0
"""A perturbation frequency "affects" a surface when the gain of s/kd to psi there is within 3 dB of its
DC gain (i.e. below the low-pass's break frequency); otherwise the surface is "not affected"."""
DC_OMEGA = 5.0
"""rad/s: the frequency whose measured gain stands for the DC gain of s/psi (Table 3's reference)."""
TABLE3_OMEGAS = (50.0, 300.0, 1000.0)
"""Table 3's cases: 50 rad/s (< 275), 300 rad/s (between 275 and 550), 1000 rad/s (> 550; the paper
gives no value for its third case)."""
CHATTER_WINDOW = (0.5, 2.0)
"""s: the window of the step runs (Figs. 6-7) in which chattering is measured; it excludes the reaching
phase and the surface's transient (e decays as exp(-16 t): 3e-4 of the step by 0.5 s)."""
SINE_WINDOW = 2.0
"""s: sine-tracking errors are judged from this time to the end (the start-up transient of D = 100
stepping in at t = 0 is over: both laws are inside their layer from 1.1 s on at lam = 30)."""
SURFACE_BAND = 0.02
"""The sliding surface has "reached zero" when |s/kd| is within 2 % of |s/kd(0)| and stays there."""
CHATTER_FLOOR = 1e-3
"""A chattering measure below 1e-3 of the run's peak |u| (N m; N m/s for the total variation) counts as that
floor: two runs that both sit below it do not chatter, and neither chatters 'less'."""
HOLD_BAND = 0.05
"""rad: a switching gain "holds the step against D" when |e| <= 0.05 rad over the last 0.5 s of the run."""


def step_held(trace, joint: str) -> tuple[bool, float]:
    """Whether a run holds the step (:data:`HOLD_BAND`: complete, |e| <= 0.05 rad over its last 0.5 s), and that
    largest |e| (rad): the one criterion of the switching-gain claim's headline and of its map."""
    last = trace.t >= trace.t[-1] - 0.5 - 1e-12
    worst = float(np.max(np.abs(trace.col(joint, "error")[last])))
    return trace.status == "complete" and worst <= HOLD_BAND, worst


def smallest_holding_gain(holds, hi: float, iterations: int) -> tuple[float, object]:
    """The smallest switching gain in (0, ``hi``] for which ``holds(k)`` (-> (held, what)) is true, by
    ``iterations`` bisections, with the ``what`` of that gain; (nan, None) when ``hi`` itself does not hold."""
    held, best = holds(hi)
    if not held:
        return math.nan, None
    lo = 0.0
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        held, what = holds(mid)
        if held:
            hi, best = mid, what
        else:
            lo = mid
    return hi, best


def smaller(a: float, b: float) -> bool:
    """a < b by more than the margin (a < (1 - MARGIN) b)."""
    return bool(a < (1.0 - MARGIN) * b)


def classify(paper: bool, matched: bool | None) -> str:
    """The verdict of a claim judged with the paper's gains and with the matched conventional law."""
    if not paper:
        return "does_not_hold"
    if matched is None or matched:
        return "holds"
    return "holds_only_unmatched"


def num(x: float, digits: int = 4) -> str:
    if x is None or not math.isfinite(x):
        return "-"
    return f"{x:.{digits}g}"


def finite_evidence(ev: Mapping[str, float]) -> dict[str, float]:
    return {k: float(v) for k, v in ev.items() if v is not None and math.isfinite(float(v))}


@dataclass
class Claim:
    id: str
    statement: str
    paper: str
    verdict: str
    evidence: dict
    scenarios: list
    gains: str
    note: str
    key: str = ""
    figures: tuple = ()
    gains_used: dict = dataclasses.field(default_factory=dict)
    details: str = ""
    evidence_table: list = dataclasses.field(default_factory=list)

    def doc(self) -> dict:
        return {"statement": self.statement, "verdict": self.verdict, "evidence": finite_evidence(self.evidence),
                "scenarios": list(self.scenarios), "gains": self.gains, "note": self.note}
