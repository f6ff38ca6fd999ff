"""Judging the verdict maps: every cell of a claim's grid by the claim's own rule
(:data:`~hydrosim.studies.report.rules.RULES`, the function its headline verdict calls), the cells outside the
claim's domain marked and left out of the shares, and each claim's map entry for claims.json (grid, shares,
headline point, margin with its unit, the region in words, the cells).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from hydrosim.studies.report.bode import eq48, fit_first_order
from hydrosim.studies.report.claims import AFFECT_DB, BODE_TOL_DB, CHATTER_FLOOR, smaller
from hydrosim.studies.report.maps import DC_OMEGA, TABLE3, WINDOWS, gain_key
from hydrosim.studies.report.rules import OUTSIDE, RULES, Judgement, common_scale_rule, domain

SHARED = ("holds", "holds_only_unmatched", "does_not_hold", "not_testable", "failed")
"""The verdicts a map's shares are taken over (``outside_domain`` cells are counted apart)."""


def _break(omegas, gains) -> float:
    """The break frequency of a first-order low-pass fitted through the gains; nan where the measured response
    is not a first-order low-pass (the fit has no real solution): the claim is then not testable there."""
    try:
        return fit_first_order(omegas, gains)[1]
    except (ValueError, ZeroDivisionError):
        return math.nan


def cell(point: dict, j: Judgement | None, cid: str = "", **numbers) -> dict:
    """A map cell: the point, the verdict of judgement ``j`` (``failed`` for None), its margin, unit and reason,
    the numbers it comes from; ``outside_domain`` (with the reason) where the claim does not speak of the point."""
    nums = {k: float(v) for k, v in numbers.items()}
    if j is None:
        return {"point": dict(point), "verdict": "failed", "margin": math.nan, "unit": "", "reason": "the run failed",
                "numbers": nums}
    out = domain(cid, point, nums) if cid else ""
    return {"point": dict(point), "verdict": OUTSIDE if out else j.verdict, "margin": float(j.margin),
            "unit": j.unit, "reason": out or j.reason, "numbers": nums}


def judge(results: Mapping[str, list]) -> dict[str, list[dict]]:
    """claim id -> the grid's cells."""
    cells: dict[str, list[dict]] = {}
    cid = "pdsmc_less_chattering"
    rows = []
    for p, r in results.get("chatter", []):
        m = r.get("metrics")
        for w in WINDOWS:
            for crit in ("tv", "hf", "ripple"):
                q = {**p, "window": w, "criterion": crit}
                if m is None:
                    rows.append(cell(q, None))
                    continue
                a, b, c = m[f"pdsmc.{w}.{crit}"], m[f"smc.{w}.{crit}"], m[f"smc_matched.{w}.{crit}"]
                floor = CHATTER_FLOOR * max(m["smc.u_peak"], m["pdsmc.u_peak"])
                rows.append(cell(q, RULES[cid](a, b, c, floor), cid, pdsmc=a, smc=b, smc_matched=c, floor=floor,
                                 K_switch=m["K_switch"]))
    cells[cid] = rows
    cid = "pdsmc_smaller_switching_gain"
    rows = []
    for p, r in results.get("gain", []):
        m = r.get("metrics")
        if m is None:
            rows.append(cell(p, None))
            continue
        k, kp, kd = m["smc.K_min"], m["pdsmc.K_min"], 0.5
        rows.append(cell(p, RULES[cid](k, kp, kd), cid, K_min=k, Kprime_min=kp, Kprime_min_over_kd=kp / kd))
    cells[cid] = rows
    brk, t3 = [], []
    for p, r in results.get("surface_bode", []):
        m = r.get("metrics")
        if m is None:
            brk.append(cell(p, None))
            t3.extend(cell({**p, "rule": rule}, None) for rule in ("3dB_relative", "common_scale"))
            continue
        om = sorted({float(k.split("|")[2]) for k in m if k.startswith("smc|")})
        fit = {lab: _break(om, [10 ** (m[gain_key(lab, "s_over_kd", w)] / 20) for w in om])
               for lab in ("smc", "pdsmc", "smc_matched")}
        brk.append(cell(p, RULES["pdsmc_lower_break_frequency"](fit["pdsmc"], fit["smc"], fit["smc_matched"]),
                        "pdsmc_lower_break_frequency", break_smc=fit["smc"], break_pdsmc=fit["pdsmc"],
                        break_smc_matched=fit["smc_matched"]))
        rel = {lab: {w: m[gain_key(lab, "s_over_kd", w)] - m[gain_key(lab, "s_over_kd", DC_OMEGA)] for w in TABLE3}
               for lab in ("smc", "pdsmc", "smc_matched")}
        t3.append(cell({**p, "rule": "3dB_relative"}, RULES["table3_frequency_cases"](rel, TABLE3, AFFECT_DB),
                       "table3_frequency_cases", **{f"{lab}_{w:g}_rel_db": rel[lab][w] for lab in rel for w in TABLE3}))
        d = m[gain_key("pdsmc", "s_over_kd", 300.0)] - m[gain_key("smc", "s_over_kd", 300.0)]
        dm = m[gain_key("pdsmc", "s_over_kd", 300.0)] - m[gain_key("smc_matched", "s_over_kd", 300.0)]
        t3.append(cell({**p, "rule": "common_scale"}, common_scale_rule(d, dm), "table3_frequency_cases",
                       pd_minus_smc_300_db=d, pd_minus_matched_300_db=dm))
    cells["pdsmc_lower_break_frequency"] = brk
    cells["table3_frequency_cases"] = t3
    rows = []
    for p, r in results.get("spo", []):
        m = r.get("metrics")
        if m is None:
            rows.append(cell(p, None))
            continue
        lam = p["lam"]
        dev = max(abs(v - 20 * math.log10(abs(eq48(1j * float(k.split("|")[2]), lam))))
                  for k, v in m.items() if "|" in k)
        rows.append(cell(p, RULES["spo_estimate_lowpass"](dev, BODE_TOL_DB), "spo_estimate_lowpass",
                         max_deviation_db=dev))
    cells["spo_estimate_lowpass"] = rows
    surf, err = [], []
    for p, r in results.get("spo_laws", []):
        m = r.get("metrics")
        if m is None:
            surf.append(cell(p, None))
            err.append(cell(p, None))
            continue
        inside = min(v for k, v in m.items() if k.startswith("in_layer."))
        for sig, out, cid in (("s_over_kd", surf, "pdsmcspo_surface_attenuation"),
                              ("error", err, "pdsmcspo_error_attenuation")):
            d = [m[gain_key("pdsmcspo", sig, w)] - m[gain_key("smcspo", sig, w)] for w in (3.0, 30.0)]
            dm = [m[gain_key("pdsmcspo", sig, w)] - m[gain_key("smcspo_matched", sig, w)] for w in (3.0, 30.0)]
            out.append(cell(p, RULES[cid](d, dm), cid, pd_minus_smc_max_db=max(d), pd_minus_matched_max_db=max(dm),
                            min_in_layer_fraction=inside))
    cells["pdsmcspo_surface_attenuation"] = surf
    cells["pdsmcspo_error_attenuation"] = err
    st, sf = [], []
    for p, r in results.get("step", []):
        m = r.get("metrics")
        if m is None:
            st.append(cell(p, None))
            sf.append(cell(p, None))
            continue
        for key, out, cid in (("settle", st, "pdsmcspo_faster_step"), ("reach", sf, "pdsmcspo_faster_surface")):
            a, b, c = m[f"pdsmcspo.{key}"], m[f"smcspo.{key}"], m[f"smcspo_matched.{key}"]
            out.append(cell(p, RULES[cid](a, b, c), cid, pdsmcspo=a, smcspo=b, smcspo_matched=c))
    cells["pdsmcspo_faster_step"] = st
    cells["pdsmcspo_faster_surface"] = sf
    tr, lam = [], []
    by: dict[tuple, dict] = {}
    cid = "pdsmcspo_smaller_tracking_error"
    for p, r in results.get("track", []):
        by.setdefault(tuple((k, v) for k, v in p.items() if k != "lam"), {})[p["lam"]] = r.get("metrics")
        m = r.get("metrics")
        for w in WINDOWS:
            if m is None:
                tr.append(cell({**p, "window": w}, None))
                continue
            a, b, c = (m[f"{lab}.{w}.rms_e"] for lab in ("pdsmcspo", "smcspo", "smcspo_matched"))
            tr.append(cell({**p, "window": w}, RULES[cid](a, b, c), cid, pdsmcspo=a, smcspo=b, smcspo_matched=c))
    labs = ("pdsmcspo", "smcspo", "smcspo_matched")
    for key, ms in by.items():
        if not {20.0, 30.0} <= set(ms):
            continue
        for w in WINDOWS:
            point = {**dict(key), "window": w}
            lo, hi = ms[20.0], ms[30.0]
            if lo is None or hi is None:
                lam.append(cell(point, None))
                continue
            a = {k: lo[f"{k}.{w}.rms_e"] for k in labs}
            b = {k: hi[f"{k}.{w}.rms_e"] for k in labs}
            lam.append(cell(point, RULES["larger_lambda_smaller_error"](a, b), "larger_lambda_smaller_error",
                            **{f"{k}_lam20": a[k] for k in labs[:2]}, **{f"{k}_lam30": b[k] for k in labs[:2]}))
    cells[cid] = tr
    cells["larger_lambda_smaller_error"] = lam
    return cells


HEADLINE: dict[str, dict] = {
    "pdsmc_less_chattering": {"eps_c": 0.0, "Ts": 1e-3, "D": 500.0, "window": "after", "criterion": "tv"},
    "pdsmc_smaller_switching_gain": {"D": 500.0, "Ts": 1e-3},
    "pdsmc_lower_break_frequency": {"eps_c": 1.0, "Ts": 1e-4},
    "table3_frequency_cases": {"eps_c": 1.0, "Ts": 1e-4, "rule": "3dB_relative"},
    "spo_estimate_lowpass": {"plant": "unit", "lam": 30.0, "Ts": 1e-3},
    "pdsmcspo_surface_attenuation": {"lam": 30.0, "D": 5.0, "Ts": 1e-3},
    "pdsmcspo_error_attenuation": {"lam": 30.0, "D": 5.0, "Ts": 1e-3},
    "pdsmcspo_faster_step": {"lam": 30.0, "eps_c": 1.0, "Ts": 1e-3},
    "pdsmcspo_faster_surface": {"lam": 30.0, "eps_c": 1.0, "Ts": 1e-3},
    "pdsmcspo_smaller_tracking_error": {"plant": "unit", "lam": 30.0, "A": 10.0, "w": "2,5", "window": "after"},
    "larger_lambda_smaller_error": {"plant": "unit", "A": 10.0, "w": "2,5", "window": "after"},
}
"""The point of each grid that the report's headline verdict (the single-point audit) stands for."""


def _fmt(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def region_text(cells: Sequence[dict], verdict: str, list_up_to: int = 6) -> str:
    """Where ``verdict`` occurs: its points if there are at most ``list_up_to``, else the axis values it occurs
    at (axes on which it is not restricted left out; a projection on each axis, not necessarily a box)."""
    hit = [c for c in cells if c["verdict"] == verdict]
    if not hit:
        return "nowhere on the grid"
    if len(hit) == len(cells):
        return "everywhere on the grid"
    axes = [a for a in cells[0]["point"] if len({c["point"][a] for c in cells}) > 1]
    if len(hit) <= list_up_to and axes:
        pts = ["(" + ", ".join(f"{a} = {_fmt(c['point'][a])}" for a in axes) + ")" for c in hit]
        return "at " + ", ".join(pts)
    parts = []
    for a in axes:
        allv = sorted({c["point"][a] for c in cells}, key=str)
        got = sorted({c["point"][a] for c in hit}, key=lambda v: (str(type(v)), v))
        if len(got) < len(allv):
            parts.append(f"{a} in {{{', '.join(_fmt(v) for v in got)}}}")
    return "at scattered points (no single axis value excludes it)" if not parts else "at " + "; ".join(parts)


SLICE_AXES = ("window", "criterion", "rule")
"""Axes of how a claim is judged (not of the run): a map's region is stated within the headline's slice of them."""


def _clean(x):
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    return None if isinstance(x, float) and not math.isfinite(x) else x


def summarize(cid: str, cells: list[dict]) -> dict:
    """The map entry of a claim for claims.json: shares over the cells inside the claim's domain (``excluded``:
    the cells outside it, with their reasons; ``not_testable_reasons`` likewise)."""
    if not cells:
        return {"grid": {}, "points": 0, "shares": {}, "headline": "no grid", "cells": []}
    axes = list(cells[0]["point"])
    grid = {a: sorted({c["point"][a] for c in cells}, key=lambda v: (str(type(v)), v)) for a in axes}
    inside = [c for c in cells if c["verdict"] != OUTSIDE]
    n = len(inside)
    shares = ({v: sum(c["verdict"] == v for c in inside) / n for v in sorted({c["verdict"] for c in inside})}
              if n else {})
    excluded = [c for c in cells if c["verdict"] == OUTSIDE]
    hp = HEADLINE.get(cid, {})
    head = next((c for c in cells if all(c["point"].get(k) == v for k, v in hp.items())), None)
    hv = head["verdict"] if head else "not_on_grid"
    hm = head["margin"] if head else math.nan
    unit = head["unit"] if head and head.get("unit") else next((c["unit"] for c in cells if c.get("unit")), "")
    text = f"{hv} at the headline point ({', '.join(f'{k} = {_fmt(v)}' for k, v in hp.items())})"
    fixed = {k: v for k, v in hp.items() if k in SLICE_AXES}
    part = [c for c in inside if all(c["point"].get(k) == v for k, v in fixed.items())]
    if fixed:
        text += "; with " + ", ".join(f"{k} = {_fmt(v)}" for k, v in fixed.items())
    others = sorted({c["verdict"] for c in part} - {hv})
    if not others:
        text += (": " if fixed else "; ") + "the same on the whole grid" + (" inside the claim's domain"
                                                                            if excluded else "")
    else:
        text += (": " if fixed else "; ") + "; ".join(
            f"{v} {region_text(part, v)} ({sum(c['verdict'] == v for c in part)} of {len(part)} points)"
            for v in others)
    if excluded:
        text += f"; {len(excluded)} of {len(cells)} cells outside the claim's domain ({excluded[0]['reason']}, ...)"
    holds_region = "; ".join(f"{v} {region_text(part, v)} ({sum(c['verdict'] == v for c in part)} of {len(part)})"
                             for v in ("holds", "holds_only_unmatched") if any(c["verdict"] == v for c in part)
                             ) or f"nowhere on the grid ({len(part)} cells judged)"
    slices: dict = {}
    for c in cells:
        key = ", ".join(f"{k} = {c['point'][k]}" for k in SLICE_AXES if k in c["point"]) or "all"
        slices.setdefault(key, {}).setdefault(c["verdict"], 0)
        slices[key][c["verdict"]] += 1
    reasons: dict[str, int] = {}
    for c in cells:
        if c["verdict"] == "not_testable":
            reasons[c["reason"]] = reasons.get(c["reason"], 0) + 1
    out_reasons: dict[str, int] = {}
    for c in excluded:
        out_reasons[c["reason"]] = out_reasons.get(c["reason"], 0) + 1
    return {"grid": grid, "points": len(cells), "judged_points": n, "shares": shares, "excluded": len(excluded),
            "excluded_reasons": out_reasons, "not_testable_reasons": reasons, "headline_point": hp,
            "headline_verdict": hv, "margin_at_headline": _clean(hm), "margin_unit": unit, "headline": text,
            "holds_region": holds_region,
            "slices": slices, "cells": [_clean(c) for c in cells]}


def judge_outcomes(results: Sequence[tuple[dict, dict]]) -> list[dict]:
    """Rows of the printed-form and stress runs: the point, each law's numbers, and whether PD's error is
    smaller than SMCSPO's (paper gains) by the margin, whole run and after the transient."""
    rows = []
    for p, r in results:
        m = r.get("metrics")
        row = {"point": p, "error": r.get("error"), "metrics": None if m is None else _clean(dict(m))}
        if m is not None:
            for w in WINDOWS:
                a, b = m.get(f"pdsmcspo.{w}.rms_e", math.nan), m.get(f"smcspo.{w}.rms_e", math.nan)
                c = m.get(f"smcspo_matched.{w}.rms_e", math.nan)
                row[f"pd_smaller_{w}"] = bool(smaller(a, b)) if math.isfinite(a) and math.isfinite(b) else None
                row[f"pd_smaller_than_matched_{w}"] = (bool(smaller(a, c)) if math.isfinite(a) and math.isfinite(c)
                                                       else None)
        rows.append(row)
    return rows
