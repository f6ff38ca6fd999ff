"""Equal-effort comparisons of the tracking claims: error against what each law spends, as a front over gains.

A smaller error bought with more torque is not a better law. For each tracking scenario (Fig. 14's unit-plant sine
and the Fig. 16 analogue on the hydraulic elbow) both laws are run along Table 4's gain rule at several lam
(:data:`LAMS`), each run measured by its RMS error in the claims' window and by three efforts
(:func:`hydrosim.studies.report.maps.effort`): the RMS torque (N m), the RMS torque rate (N m/s) and the
chattering, the RMS torque above 50 Hz (N m). PDSMCSPO at Table 4's lam is then compared with SMCSPO *at the same
effort* (its front interpolated, log-log, at PD's effort) by the claim's own rule.

Beside Table 4's gains: the laws at switching gains that meet the paper's reaching conditions, Eq. 26
(K > k1^2/eps0) and Eq. 42 (K' > kd k1^2/eps0), taken :data:`REACH_FACTOR` times the bound, once with Table 4's
boundary layer eps_c = 1 and once with the layer widened to keep Table 4's slope K/eps_c = lam.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from hydrosim.studies.report.claims import SINE_WINDOW
from hydrosim.studies.report.maps import Group, both_laws
from hydrosim.studies.report.rules import Judgement, smaller_rule

CASES = {"unit": ("fig14_sine", "link", 30.0, 1.0, 0.0, "paper"),
         "elbow": ("fig16_hydraulic_sine_lam20", "elbow", 20.0, 303.0, 15355.0, "plant-aware")}
"""case -> (scenario, joint, Table 4's lam there, nominal J, B, observer design)."""
LAMS = (20.0, 25.0, 30.0, 40.0, 50.0, 60.0)
EFFORTS = {"rms_u": "RMS torque (N m)", "rms_du": "RMS torque rate (N m/s)", "hf_u": "chattering: RMS torque above "
                                                                                      "50 Hz (N m)"}
REACH_FACTOR = 1.1
LABELS = ("smcspo", "pdsmcspo", "smcspo_matched")


def reaching_gain(case: str, kd: float = 0.5, eps0: float = 1.0) -> tuple[float, float, float]:
    """(k1, K, K') at Table 4's lam of ``case``: K = REACH_FACTOR k1^2/eps0 (Eq. 26), K' = kd K (Eq. 42)."""
    from controllers.design import observer_gains

    _sc, _j, lam, J, B, design = CASES[case]
    k1 = float(observer_gains(lam, eps0, design, J, B)[0])
    K = REACH_FACTOR * k1 ** 2 / eps0
    return k1, K, kd * K


def _gains(case: str, name: str) -> dict:
    _sc, j, lam, _J, _B, _d = CASES[case]
    if name.startswith("lam_"):
        return both_laws(j, "pdsmcspo", "lam", float(name[4:]))
    _k1, K, Kp = reaching_gain(case)
    eps_c = 1.0 if name == "reaching_layer_1" else K / lam
    return {f"joints.{j}.gains.K": K, f"joints.{j}.gains_for.pdsmcspo.K": Kp, **both_laws(j, "pdsmcspo", "eps_c",
                                                                                         eps_c)}


def group(quick: bool) -> Group:
    lams = LAMS if not quick else (20.0, 30.0)
    names = (*(f"lam_{lam:g}" for lam in lams), "reaching_layer_1", *(() if quick else ("reaching_slope_lam",)))
    return Group("effort", "fig14_sine", "link", "pdsmcspo", "track", {"case": tuple(CASES), "gains": names},
                 lambda p: {**_gains(p["case"], p["gains"]),
                            **({"duration": 6.0} if quick and p["case"] == "unit" else {})},
                 scenario_of=lambda p: CASES[p["case"]][0],
                 joint_of=lambda p: CASES[p["case"]][1])


def interp_loglog(x: Sequence[float], y: Sequence[float], x0: float) -> float:
    """y at x0 on the piecewise log-log line through the points sorted by x; nan outside their range."""
    pts = sorted((a, b) for a, b in zip(x, y, strict=True) if a > 0 and b > 0 and math.isfinite(a) and
                 math.isfinite(b))
    tol = 1e-6 * pts[-1][0] if pts else 0.0  # the front's own end points (PD = SMCSPO inside the layer) count
    if len(pts) < 2 or not pts[0][0] - tol <= x0 <= pts[-1][0] + tol:
        return math.nan
    x0 = min(max(x0, pts[0][0]), pts[-1][0])
    lx, ly = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(np.exp(np.interp(math.log(x0), lx, ly)))


def judge(results: Sequence[tuple[dict, dict]]) -> dict:
    """``{"fronts": case -> law -> [points], "equal_effort": case -> effort -> judgement row, "reaching": rows}``."""
    fronts: dict = {}
    reaching = []
    for p, r in results:
        m = r.get("metrics")
        case, name = p["case"], p["gains"]
        if name.startswith("lam_"):
            for lab in LABELS:
                pt = {"lam": float(name[4:]), "error": r.get("error")}
                if m is not None:
                    pt.update({"rms_e": m[f"{lab}.after.rms_e"], **{k: m[f"{lab}.{k}"] for k in EFFORTS}})
                fronts.setdefault(case, {}).setdefault(lab, []).append(pt)
        else:
            k1, K, Kp = reaching_gain(case)
            row = {"case": case, "gains": name, "k1": k1, "K": K, "Kprime": Kp, "error": r.get("error"),
                   "eps_c": 1.0 if name == "reaching_layer_1" else K / CASES[case][2]}
            if m is not None:
                row.update({f"{lab}.{k}": m[f"{lab}.{k}"] for lab in LABELS for k in ("after.rms_e", *EFFORTS)})
            reaching.append(row)
    equal: dict = {}
    every: dict = {}
    for case, laws in fronts.items():
        smc = [q for q in laws.get("smcspo", []) if "rms_e" in q]
        for pd in laws.get("pdsmcspo", []):
            smc0 = next((q for q in smc if q["lam"] == pd["lam"]), None)
            for k in EFFORTS:
                if "rms_e" not in pd or smc0 is None:
                    row = {"lam": pd["lam"], "verdict": "not_testable", "reason": "a run failed"}
                else:
                    at = interp_loglog([q[k] for q in smc], [q["rms_e"] for q in smc], pd[k])
                    j: Judgement = smaller_rule(pd["rms_e"], at, None, what="SMCSPO error at PD's effort",
                                                why="PD's effort is outside SMCSPO's front")
                    row = {"lam": pd["lam"], "pd_effort": pd[k], "smcspo_effort_same_lam": smc0[k],
                           "pd_rms_e": pd["rms_e"], "smcspo_rms_e_same_lam": smc0["rms_e"],
                           "smcspo_rms_e_at_pd_effort": at, "verdict": j.verdict, "margin": j.margin,
                           "unit": j.unit, "reason": j.reason,
                           "pd_smaller_at_same_lam": bool(pd["rms_e"] < 0.95 * smc0["rms_e"])}
                every.setdefault(case, {}).setdefault(k, []).append(row)
                if pd["lam"] == CASES[case][2]:
                    equal.setdefault(case, {})[k] = row
    return {"fronts": fronts, "equal_effort": equal, "every_lam": every, "reaching": reaching}


def survives(res: Mapping, lam_claim: bool = False) -> str:
    """The equal-effort line of a tracking claim in report.md (generated from :func:`judge`'s result)."""
    if lam_claim:
        return "not a same-effort comparison: raising lam raises every effort (see the front)"
    equal = res.get("equal_effort", {})
    vs = {(c, k): e["verdict"] for c, per in equal.items() for k, e in per.items()}
    if not vs:
        return "not measured"
    held = [f"{c} by {k}" for (c, k), v in vs.items() if v in ("holds", "holds_only_unmatched")]
    if len(held) == len(vs):
        out = "yes at Table 4's lam: PD's error is smaller than SMCSPO's at PD's effort in every scenario and measure"
    elif not held:
        out = ("no at Table 4's lam: at PD's effort SMCSPO's error is not larger by the margin in any scenario "
               "or measure")
    else:
        out = "partly at Table 4's lam: it holds at equal effort only for " + ", ".join(held)
    other = [(c, e["lam"], k, e["verdict"]) for c, per in res.get("every_lam", {}).items() for k, es in per.items()
             for e in es if e.get("pd_smaller_at_same_lam") and e["lam"] != CASES[c][2]]
    if other:
        kept = [f"{c} lam {lam:g} by {k}" for c, lam, k, v in other if v in ("holds", "holds_only_unmatched")]
        out += (f"; where PD is smaller at the same lam ({len({(c, lam) for c, lam, _k, _v in other})} front "
                f"points), it stays smaller at equal effort in {len(kept)} of {len(other)} comparisons"
                + (f" ({', '.join(kept)})" if kept else ""))
    return out


def _g(x, d=3) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{d}g}"


def section(res: Mapping, table) -> str:
    rows = [("scenario", "lam", "effort", "PD: error (mrad) / effort", "SMCSPO at the same lam",
             "SMCSPO's error at PD's effort (mrad)", "verdict at equal effort", "margin (unit)")]
    for case, per in res["every_lam"].items():
        for k, es in per.items():
            for e in es:
                shown = e["lam"] == CASES[case][2] or e.get("pd_smaller_at_same_lam")
                if not shown:
                    continue
                if "pd_rms_e" not in e:
                    rows.append((case, f"{e['lam']:g}", EFFORTS[k], "-", "-", "-", e["verdict"], e.get("reason", "")))
                    continue
                rows.append((case, f"{e['lam']:g}" + (" (Table 4)" if e["lam"] == CASES[case][2] else ""),
                             EFFORTS[k], f"{1e3 * e['pd_rms_e']:.4g} / {_g(e['pd_effort'], 4)}",
                             f"{1e3 * e['smcspo_rms_e_same_lam']:.4g} / {_g(e['smcspo_effort_same_lam'], 4)}",
                             _g(1e3 * e["smcspo_rms_e_at_pd_effort"], 4) if e["smcspo_rms_e_at_pd_effort"]
                             is not None else "-", f"`{e['verdict']}`" + (f" ({e['reason']})" if e.get("reason")
                                                                         else ""),
                             f"{_g(e['margin'])} ({e['unit']})"))
    front = [("scenario", "law", *(f"lam = {q['lam']:g}" for q in next(iter(res["fronts"].values()))["smcspo"]))]
    for case, laws in res["fronts"].items():
        for lab, pts in laws.items():
            front.append((case, lab, *(f"{1e3 * q['rms_e']:.3g} mrad / {_g(q['rms_u'])} N m / {_g(q['rms_du'])} N m/s"
                                       f" / {_g(q['hf_u'])} N m" if "rms_e" in q else "failed" for q in pts)))
    reach = [("scenario", "gains", "K / K' (rad/s^2)", "eps_c", "law", "RMS e after (mrad)", "RMS u (N m)",
              "RMS du/dt (N m/s)", "RMS u above 50 Hz (N m)")]
    for r in res["reaching"]:
        for lab in LABELS:
            if r.get("error"):
                reach.append((r["case"], r["gains"], f"{r['K']:.4g} / {r['Kprime']:.4g}", _g(r["eps_c"], 4), lab,
                              f"failed: {r['error']}"[:90], "", "", ""))
                break
            reach.append((r["case"], r["gains"], f"{r['K']:.4g} / {r['Kprime']:.4g}", _g(r["eps_c"], 4), lab,
                          _g(1e3 * r[f"{lab}.after.rms_e"], 4), _g(r[f"{lab}.rms_u"], 4), _g(r[f"{lab}.rms_du"], 4),
                          _g(r[f"{lab}.hf_u"], 4)))
    k1u = reaching_gain("unit")[0]
    lams = ", ".join(f"{q['lam']:g}" for q in next(iter(res["fronts"].values()))["smcspo"])
    return "\n".join([
        "## Equal effort: error against what each law spends", "",
        "Each tracking scenario run along Table 4's gain rule (K = K' = lam eps_c, c = lam, kp = kd lam, eps_c = 1) "
        f"at lam = {lams}; the RMS error in the claims' window (t >= {SINE_WINDOW:g} s) "
        "against the "
        "RMS torque, the RMS torque rate and the torque above 50 Hz. PDSMCSPO at Table 4's lam ("
        + ", ".join(f"{c}: {v[2]:g}" for c, v in CASES.items()) + ") is judged against SMCSPO at the same effort "
        "(SMCSPO's front interpolated log-log at PD's effort) by the tracking claim's rule (5 % margin). "
        "Shown: Table 4's lam, and every lam where PD's error is smaller than SMCSPO's at the same lam (where the "
        "claim holds with the paper's gains). claims.json `equal_effort`.", "",
        table(rows), "", "The fronts (each cell: RMS error / RMS torque / RMS torque rate / torque above 50 Hz):", "",
        table(front), "",
        f"At gains that meet the paper's reaching conditions (Eq. 26: K > k1^2/eps0, k1 = {k1u:g} rad/s on the "
        f"unit plant at lam = {CASES['unit'][2]:g}; Eq. 42: K' > kd k1^2/eps0), {REACH_FACTOR:g} times the bound, "
        "with Table 4's "
        "layer eps_c = 1 (`reaching_layer_1`: the sampled layer loop Ts K/eps_c is then far above its bound and the "
        "torque chatters) and with the layer widened to keep K/eps_c = lam (`reaching_slope_lam`), beside Table 4's "
        "rows of the fronts above:", "", table(reach)])
