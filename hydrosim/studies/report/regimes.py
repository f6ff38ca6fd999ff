"""The Fig. 16 question: in which regimes do PDSMCSPO and SMCSPO differ on the hydraulic elbow, and by more than
the run-to-run spread?

Inside their boundary layers Table 4's two laws are the same linear law (K/eps_c = K'/eps_c = lam, c = kp/kd =
lam), so every stress that leaves them inside (payload, friction, supply, noise, quantization, overlap, delay:
the stress search) gives equal errors. The regimes here leave the layer: an initial offset from the reference
(at rest), a reference the valve cannot follow (saturating), a narrow layer with the switching gain K held
(Table 4 ties K = lam eps_c, so narrowing eps_c alone also lowers K: the stress row hides this case), and the
combinations a real arm meets (an offset with a computational delay, with sensor noise). Each is run with the
paper's gains and with the matched SMCSPO (the PD law's own torques), at :data:`SEEDS` seeds of sensor noise
(:data:`SPREAD_NOISE_SD` rad unless the regime sets more): the mean over the seeds is the regime's number and
their standard deviation the spread every gap is judged against (:func:`judge`).

The RMS error is taken over the whole run: an offset's effect is its transient (the paper's Fig. 16 shows the
whole run); the error after the claim's window is reported beside it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from hydrosim.studies.report.claims import MARGIN
from hydrosim.studies.report.maps import Group, both_laws

SCENARIO = "fig16_hydraulic_sine_lam20"
JOINT = "elbow"
SPREAD_NOISE_SD = 2e-4
"""rad: the sensor noise every regime is run with, so that seeds give a run-to-run spread (an encoder-level
noise, a fifth of the stress search's 1 mrad)."""
SEEDS = (1, 2, 3, 4, 5)
SPREAD_K = 2.0
"""A gap counts only where it exceeds SPREAD_K standard deviations of the paired gap over the seeds (and the 5 %
margin)."""

OFFSET_Q = 0.3
"""rad: the initial offset from the reference (the arm at rest)."""
SATURATING = {"kind": "sine", "amplitude": 0.5, "omega": 6.0}
NARROW_EPS_C, FIXED_K = 0.01, 20.0
"""The narrow layer, with K = K' held at Table 4's lam eps_c at eps_c = 1 (lam = 20): eps_c = 0.01 is the widest
layer the elbow's estimated surface leaves (at 0.02 it stays inside; K/eps_c = 2000 1/s^2 is near the sampled
bound at 1 ms)."""
NOISE_SD = 1e-3
_OFFSET = {"joints.elbow.initial.q": OFFSET_Q, "joints.elbow.initial.qd": 0.0}
REGIMES: dict[str, dict] = {
    "paper_analogue": {},
    f"offset_{OFFSET_Q:g}rad": dict(_OFFSET),
    "saturating_reference": {"joints.elbow.reference": dict(SATURATING), "joints.elbow.initial.qd": 0.0},
    "narrow_layer_fixed_K": {**both_laws(JOINT, "pdsmcspo", "eps_c", NARROW_EPS_C),
                             **both_laws(JOINT, "pdsmcspo", "K", FIXED_K)},
    "offset_and_delay_1": {**_OFFSET, "joints.elbow.computation_delay": 1},
    "offset_and_delay_3": {**_OFFSET, "joints.elbow.computation_delay": 3},
    f"offset_and_noise_{NOISE_SD * 1e3:g}mrad": {**_OFFSET, "joints.elbow.sensor.noise_sd": NOISE_SD},
}
"""name -> overrides on ``fig16_hydraulic_sine_lam20`` (lam = 20, plant-aware observer)."""
_off = f"offset {OFFSET_Q:g} rad"
DESCRIBE = dict(zip(REGIMES, (
    "the Fig. 16 analogue as bundled (starts on the reference's slope)",
    f"starts {OFFSET_Q:g} rad off the reference, at rest",
    f"{SATURATING['amplitude']:g} rad at {SATURATING['omega']:g} rad/s from rest (the valve saturates)",
    f"eps_c = {NARROW_EPS_C:g} for both, K and K' held at {FIXED_K:g} rad/s^2",
    f"{_off} and a 1-sample computational delay",
    f"{_off} and a 3-sample computational delay",
    f"{_off} and {NOISE_SD * 1e3:g} mrad sensor noise"), strict=True))


def group(quick: bool) -> Group:
    names = tuple(REGIMES) if not quick else tuple(REGIMES)[:2]
    seeds = SEEDS if not quick else SEEDS[:2]

    def over(p):
        o = dict(REGIMES[p["regime"]])
        o.setdefault("joints.elbow.sensor.noise_sd", SPREAD_NOISE_SD)
        o["seed"] = int(p["seed"])
        return o

    return Group("regimes", SCENARIO, JOINT, "pdsmcspo", "outcome", {"regime": names, "seed": seeds}, over)


LABELS = ("smcspo", "pdsmcspo", "smcspo_matched")


def judge(results: Sequence[tuple[dict, dict]]) -> list[dict]:
    """One row per regime: each law's mean RMS error (whole run, after the window) and its spread over the seeds,
    the paired gaps PD - SMCSPO and PD - matched with their spread, and the outcome of each gap."""
    by: dict[str, list[Mapping]] = {}
    errors: dict[str, list[str]] = {}
    for p, r in results:
        if r.get("metrics") is None:
            errors.setdefault(p["regime"], []).append(str(r.get("error")))
            continue
        by.setdefault(p["regime"], []).append(r["metrics"])
    rows = []
    for name in REGIMES:
        if name not in by and name not in errors:
            continue
        ms = by.get(name, [])
        row: dict = {"regime": name, "what": DESCRIBE[name], "overrides": REGIMES[name], "seeds": len(ms),
                     "errors": errors.get(name, [])}
        complete = [m for m in ms if all(m.get(f"{lab}.complete") == 1.0 for lab in LABELS)]
        row["complete_seeds"] = len(complete)
        if not complete:
            row["outcome"] = "failed"
            rows.append(row)
            continue
        for w in ("whole", "after"):
            for lab in LABELS:
                v = np.array([m[f"{lab}.{w}.rms_e"] for m in complete])
                row[f"{lab}.{w}.mean"] = float(np.mean(v))
                row[f"{lab}.{w}.sd"] = float(np.std(v, ddof=1)) if len(v) > 1 else 0.0
            for other in ("smcspo", "smcspo_matched"):
                g = np.array([m[f"pdsmcspo.{w}.rms_e"] - m[f"{other}.{w}.rms_e"] for m in complete])
                row[f"gap_{other}.{w}.mean"] = float(np.mean(g))
                row[f"gap_{other}.{w}.sd"] = float(np.std(g, ddof=1)) if len(g) > 1 else 0.0
                row[f"gap_{other}.{w}.outcome"] = gap_outcome(row[f"pdsmcspo.{w}.mean"], row[f"{other}.{w}.mean"],
                                                              row[f"gap_{other}.{w}.sd"])
        for lab in LABELS:
            row[f"{lab}.in_layer"] = float(np.mean([m.get(f"{lab}.in_layer_fraction", math.nan) for m in complete]))
        rows.append(row)
    return rows


def gap_outcome(pd: float, other: float, sd: float) -> str:
    """'smaller' / 'larger' where PD's mean error differs from the other law's by the 5 % margin and by more than
    :data:`SPREAD_K` spreads of the paired gap; else 'same'."""
    gap = pd - other
    if abs(gap) <= SPREAD_K * sd:
        return "same"
    if pd < (1.0 - MARGIN) * other:
        return "smaller"
    if other < (1.0 - MARGIN) * pd:
        return "larger"
    return "same"


def verdict(rows: Sequence[Mapping]) -> str:
    """Whether the paper's Fig. 16 (PD's error smaller on the arm) can be explained, and by what (generated)."""
    ok = [r for r in rows if "gap_smcspo.whole.outcome" in r]
    better = [r for r in ok if r["gap_smcspo.whole.outcome"] == "smaller"]
    worse = [r for r in ok if r["gap_smcspo.whole.outcome"] == "larger"]
    same = [r for r in ok if r["gap_smcspo.whole.outcome"] == "same"]

    def names(rs):
        return ", ".join(f"`{r['regime']}`" for r in rs) or "none"

    if not better:
        return ("No regime tried gives PDSMCSPO a smaller whole-run error than SMCSPO beyond the spread: Fig. 16's "
                f"shape is not reproduced (worse in {names(worse)}; the same in {names(same)}).")
    matched_same = [r for r in better if r["gap_smcspo_matched.whole.outcome"] == "same"]
    cause = ("in every one of them the matched SMCSPO (K = K'/kd, eps_c/kd: the PD law's own torques) has the same "
             "error, so the difference is the effective gains of Table 4's unmatched columns (twice the switching "
             "gain outside the layer, a layer twice as wide), not the PD surface"
             if len(matched_same) == len(better) else
             f"the matched SMCSPO has the same error in {names(matched_same)} only")
    return (f"Fig. 16's shape (PDSMCSPO's whole-run error smaller by more than the {MARGIN:.0%} margin and "
            f"{SPREAD_K:g} spreads of the seeded runs) appears only in regimes that leave the boundary layer: "
            f"{names(better)}; {cause}. It is reversed (PD worse) in {names(worse)} and absent in {names(same)}. "
            "The paper's experiment can therefore be explained by an arm that starts away from its reference (or is "
            "knocked out of the layer) with Table 4's unmatched gains; it is not evidence that the PD surface "
            "attenuates the perturbation more.")


def _mrad(row: Mapping, lab: str, w: str) -> str:
    m, sd = row.get(f"{lab}.{w}.mean"), row.get(f"{lab}.{w}.sd")
    return "-" if m is None else f"{1e3 * m:.4g} +- {1e3 * sd:.2g}"


def section(rows: Sequence[Mapping], table) -> str:
    out = [("regime", "what", "SMCSPO RMS e, whole (mrad)", "PDSMCSPO", "SMCSPO matched", "PD - SMCSPO gap (mrad)",
            "PD vs SMCSPO", "PD vs matched", "after the window: SMCSPO / PD (mrad)", "in layer SMCSPO / PD")]
    for r in rows:
        if "smcspo.whole.mean" not in r:
            out.append((f"`{r['regime']}`", r["what"], "failed: " + "; ".join(r["errors"])[:120], "", "", "", "", "",
                        "", ""))
            continue
        out.append((f"`{r['regime']}`", r["what"], _mrad(r, "smcspo", "whole"), _mrad(r, "pdsmcspo", "whole"),
                    _mrad(r, "smcspo_matched", "whole"),
                    f"{1e3 * r['gap_smcspo.whole.mean']:+.3g} +- {1e3 * r['gap_smcspo.whole.sd']:.2g}",
                    r["gap_smcspo.whole.outcome"], r["gap_smcspo_matched.whole.outcome"],
                    f"{1e3 * r['smcspo.after.mean']:.3g} / {1e3 * r['pdsmcspo.after.mean']:.3g}",
                    f"{r['smcspo.in_layer']:.3f} / {r['pdsmcspo.in_layer']:.3f}"))
    seeds = max((r.get("complete_seeds", 0) for r in rows), default=0)
    return "\n".join([
        "## The Fig. 16 question: regimes that leave the boundary layer", "",
        f"The hydraulic elbow of `scenarios/paper/{SCENARIO}.toml` (lam = 20, plant-aware observer), each regime "
        f"run at {seeds} seeds of sensor noise (sd {SPREAD_NOISE_SD * 1e3:g} mrad unless the regime sets more): "
        "mean +- standard deviation over the seeds. A gap counts when PD's mean error differs from the other "
        f"law's by the {MARGIN:.0%} margin and by more than {SPREAD_K:g} standard deviations of the paired gap "
        "(`same` otherwise). RMS over the whole run (an offset acts in the transient; Fig. 16 shows the whole run), "
        "after the claims' window beside it. claims.json `fig16_regimes`.", "",
        table(out), "", f"**Verdict:** {verdict(rows)}"])
