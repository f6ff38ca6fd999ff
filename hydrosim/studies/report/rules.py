"""One judging rule per claim, used by its single-point (headline) verdict and by every cell of its verdict map.

A rule takes the numbers a claim is judged on (the PD law's, the conventional law's with the paper's gains, the
matched conventional law's) and returns a :class:`Judgement`: the verdict, the margin to flipping with its unit,
and the reason where the numbers cannot decide (``not_testable``: a run that did not settle, a fit without a
solution). Where the claim does not speak of a cell at all (no sliding mode is possible because the disturbance
is above the switching gain; the surface leaves the boundary layer that a linear transfer function assumes) the
cell is ``outside_domain``: shown in the map, left out of its shares (:func:`domain`).

The headline and the map both call :data:`RULES` ``[claim id]``; nothing else encodes a claim's inequality.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from hydrosim.studies.report.claims import BODE_TOL_DB, MARGIN, MARGIN_DB, classify

OUTSIDE = "outside_domain"
"""The verdict of a cell outside the claim's domain (excluded from the map's shares)."""
IN_LAYER_MIN = 0.999
"""A Bode cell is inside the sliding phase the transfer functions describe when every law's estimated surface
stays inside its boundary layer (|s_hat| <= eps_c) for at least this share of the fit window."""

REL_UNIT = "fraction of the conventional law's value: (1 - 0.05) - PD/conventional"
DB_UNIT = "dB: -0.446 dB - (PD - conventional)"


@dataclass(frozen=True)
class Judgement:
    verdict: str
    margin: float
    unit: str
    reason: str = ""


def _finite(*xs: float) -> bool:
    return all(x is not None and math.isfinite(float(x)) for x in xs)


def rel_margin(a: float, b: float) -> float:
    """How far 'a smaller than b by the margin' is from flipping: (1 - MARGIN) - a/b (> 0: holds)."""
    if not _finite(a, b) or b == 0:
        return math.nan
    return (1.0 - MARGIN) - a / b


def _smaller(a: float, b: float) -> bool:
    return bool(a < (1.0 - MARGIN) * b)


def smaller_rule(pd: float, conv: float, matched: float | None, *, what: str = "value",
                 floor: float | None = None, why: str = "did not settle / not reached within the run") -> Judgement:
    """'PD's ``what`` is smaller than the conventional law's by the 5 % margin', with the paper's gains and against
    the matched law. A value that is not finite (a run that did not settle, a bisection that found no gain) makes the
    cell not testable with that reason. ``floor``: values below it count as it (none of them 'less')."""
    vals = {"PD": pd, "conventional": conv, **({} if matched is None else {"matched": matched})}
    bad = [k for k, v in vals.items() if not _finite(v)]
    if bad:
        return Judgement("not_testable", math.nan, REL_UNIT, f"no finite {what} for {', '.join(bad)} ({why})")
    if floor is not None:
        pd, conv = max(pd, floor), max(conv, floor)
        matched = None if matched is None else max(matched, floor)
    return Judgement(classify(_smaller(pd, conv), None if matched is None else _smaller(pd, matched)),
                     rel_margin(pd, conv), REL_UNIT)


def db_rule(diff_paper: Sequence[float], diff_matched: Sequence[float]) -> Judgement:
    """'PD's gain lower than the conventional law's by more than the margin (-0.446 dB) at every frequency'."""
    if not (diff_paper and all(_finite(d) for d in (*diff_paper, *diff_matched))):
        return Judgement("not_testable", math.nan, DB_UNIT, "a gain could not be measured")
    d, dm = max(diff_paper), max(diff_matched)
    return Judgement(classify(d < MARGIN_DB, dm < MARGIN_DB), MARGIN_DB - d, DB_UNIT)


def tolerance_rule(deviation_db: float, tol_db: float = BODE_TOL_DB) -> Judgement:
    """'The measured gain is the analytic transfer function within the tolerance' (no matched law)."""
    if not _finite(deviation_db):
        return Judgement("not_testable", math.nan, "dB", "a gain could not be measured")
    return Judgement(classify(deviation_db <= tol_db, None), tol_db - deviation_db,
                     f"dB: {tol_db:g} dB - largest deviation from the analytic gain")


def table3_rule(rel: dict[str, dict[float, float]], omegas: Sequence[float], affect_db: float) -> Judgement:
    """Table 3's pattern by the 3 dB rule: SMC affected at the first two cases, PD at the first only. ``rel``:
    law -> omega -> gain relative to the law's DC gain (dB). Margin: the closest case's distance from -3 dB."""
    if not all(_finite(rel[lab][w]) for lab in rel for w in omegas):
        return Judgement("not_testable", math.nan, "dB", "a gain could not be measured")
    aff = {lab: [rel[lab][w] > -affect_db for w in omegas] for lab in rel}
    want_smc, want_pd = [True, True, False], [True, False, False]
    paper = aff["smc"] == want_smc and aff["pdsmc"] == want_pd
    matched = aff["smc_matched"] == want_smc and aff["pdsmc"] == want_pd
    margin = min(abs(rel[lab][w] + affect_db) for lab in ("smc", "pdsmc") for w in omegas)
    return Judgement(classify(paper, matched), margin if paper else -margin,
                     "dB: distance of the closest case from the -3 dB threshold (negative: the pattern fails)")


def common_scale_rule(pd_minus_smc_db: float, pd_minus_matched_db: float) -> Judgement:
    """Table 3 on the common scale s/kd: PD's gain at 300 rad/s below SMC's by the margin."""
    return db_rule([pd_minus_smc_db], [pd_minus_matched_db])


def lambda_rule(lo: dict[str, float], hi: dict[str, float]) -> Judgement:
    """'lam 20 -> 30 lowers the error of both laws' (each by the margin); against the matched law likewise.
    ``lo``, ``hi``: law -> RMS error at lam = 20 and 30."""
    labs = ("pdsmcspo", "smcspo", "smcspo_matched")
    if not all(_finite(lo[k], hi[k]) for k in labs):
        return Judgement("not_testable", math.nan, REL_UNIT, "an RMS error is not finite")
    ok = {k: _smaller(hi[k], lo[k]) for k in labs}
    worst = min(rel_margin(hi[k], lo[k]) for k in ("pdsmcspo", "smcspo"))
    return Judgement(classify(ok["pdsmcspo"] and ok["smcspo"], ok["smcspo_matched"]), worst,
                     "fraction of the lam = 20 error: the worse law's (1 - 0.05) - RMS(lam 30)/RMS(lam 20)")


def switching_gain_rule(k_smc: float, k_pd: float, kd: float) -> Judgement:
    """'K' smaller than K' as printed, and K'/kd smaller than K on the common scale (the matched SMC's K)."""
    if not _finite(k_smc, k_pd):
        return Judgement("not_testable", math.nan, REL_UNIT, "no gain up to the search's top holds the step")
    return Judgement(classify(_smaller(k_pd, k_smc), _smaller(k_pd / kd, k_smc)), rel_margin(k_pd, k_smc),
                     "fraction of SMC's K_min: (1 - 0.05) - K'_min/K_min")


_ORDER = ("holds", "holds_only_unmatched", "not_testable", "does_not_hold")


def best_of(js: Sequence[Judgement]) -> Judgement:
    """A claim that holds if it holds in one of several settings (chattering: the paper gives neither the layer
    nor the period): the best verdict, and the largest margin among the judgements that have it."""
    v = min((j.verdict for j in js), key=_ORDER.index)
    hit = [j for j in js if j.verdict == v]
    return max(hit, key=lambda j: j.margin if math.isfinite(j.margin) else -math.inf)


def all_of(js: Sequence[Judgement]) -> Judgement:
    """A claim that must hold in every one of several scenarios (Figs. 14 and 16): the worst verdict, with the
    smallest margin among the judgements that have it."""
    v = max((j.verdict for j in js), key=_ORDER.index)
    hit = [j for j in js if j.verdict == v]
    return min(hit, key=lambda j: j.margin if math.isfinite(j.margin) else math.inf)


RULES: dict[str, Callable[..., Judgement]] = {
    "pdsmc_less_chattering": lambda pd, smc, matched, floor: smaller_rule(pd, smc, matched, what="chattering",
                                                                          floor=floor),
    "pdsmc_smaller_switching_gain": switching_gain_rule,
    "pdsmc_lower_break_frequency": lambda pd, smc, matched: smaller_rule(
        pd, smc, matched, what="break frequency", why="the measured gains fit no first-order low-pass"),
    "table3_frequency_cases": table3_rule,
    "spo_estimate_lowpass": tolerance_rule,
    "pdsmcspo_surface_attenuation": db_rule,
    "pdsmcspo_error_attenuation": db_rule,
    "pdsmcspo_faster_step": lambda pd, smc, matched: smaller_rule(pd, smc, matched, what="settling time"),
    "pdsmcspo_faster_surface": lambda pd, smc, matched: smaller_rule(pd, smc, matched, what="reaching time"),
    "pdsmcspo_smaller_tracking_error": lambda pd, smc, matched: smaller_rule(pd, smc, matched, what="RMS error"),
    "larger_lambda_smaller_error": lambda_rule,
}


def domain(cid: str, point: dict, numbers: dict) -> str:
    """'' if the claim speaks of the cell, else why not (the cell is then ``outside_domain``).

    - Chattering (Figs. 6-7) and the settling claims are claims about a sliding mode: with a constant disturbance
      D above the switching gain (K for SMC, K'/kd for PDSMC: the same 550 rad/s^2 on Table 2's unit plant) no
      law can hold the surface, and both lose it.
    - The Bode claims (Eqs. 49-52) describe the sliding phase inside the boundary layer; a cell where a law's
      surface leaves its layer (a larger disturbance amplitude) is outside what the equations say."""
    if cid == "pdsmc_less_chattering":
        k = numbers.get("K_switch")
        if k is not None and abs(point.get("D", 0.0)) > k:
            return f"D = {point['D']:g} N m above the switching gain {k:g} rad/s^2 (unit mass): no sliding mode"
    if cid in ("pdsmcspo_surface_attenuation", "pdsmcspo_error_attenuation"):
        inside = numbers.get("min_in_layer_fraction")
        if inside is not None and inside < IN_LAYER_MIN:
            return ("a surface leaves its boundary layer during the fit (numbers.min_in_layer_fraction): not the "
                    "sliding phase Eqs. 49-52 describe")
    return ""
