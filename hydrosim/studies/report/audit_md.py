"""The audit's sections of report.md: the verdict maps' summary, the printed equations tried, the stress
search of the experiment's analogue, the assumptions, and the table of the paper's figures. Every number
comes from the map entries and rows that :mod:`~hydrosim.studies.report.maps` computed (also in claims.json)
or from the design functions of :mod:`controllers.design`."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from hydrosim.studies.report.claims import CHATTER_FLOOR, CHATTER_WINDOW, SINE_WINDOW
from hydrosim.studies.report.maps import HF_CUTOFF_HZ, PRINTED_CASES, STRESS
from hydrosim.studies.report.rules import IN_LAYER_MIN


def _t(rows) -> str:
    head, *body = rows
    return "\n".join(["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
                     + ["| " + " | ".join(str(c) for c in r) + " |" for r in body])


def _n(x, d=3) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{d}g}"


TRACKING = ("pdsmcspo_smaller_tracking_error",)


def equal_effort_line(cid: str, verdict: str, equal: Mapping) -> str:
    """Whether a claim survives equal effort (generated from its verdict and the equal-effort fronts)."""
    from hydrosim.studies.report import effort

    if cid in TRACKING:
        return effort.survives(equal)
    if cid == "larger_lambda_smaller_error":
        return effort.survives(equal, lam_claim=True)
    if cid == "spo_estimate_lowpass":
        return "n/a: a property of the observer, not a comparison of two laws"
    return {"holds": "yes: it holds against the matched law, which spends exactly the PD law's torque",
            "holds_only_unmatched": "no: the matched conventional law, spending exactly the PD law's torque, does "
                                    "as well (the advantage is the unmatched gains' extra effort)",
            "does_not_hold": "no: it does not hold even at the paper's gains",
            "not_testable": "not testable"}.get(verdict, verdict)


def maps_summary(maps: Mapping[str, Mapping], claims: Mapping[str, Mapping] | None = None,
                 equal: Mapping | None = None) -> str:
    rows = [("claim", "verdict at the headline point", "margin there (unit)", "where it holds on the grid",
             "shares of the judged cells", "outside the domain / not testable", "survives equal effort?")]
    for cid, m in maps.items():
        shares = ", ".join(f"{v} {100 * s:.0f}%" for v, s in m["shares"].items())
        excl = (f"{m.get('excluded', 0)} excluded (" + "; ".join(f"{n}: {r}" for r, n in
                                                                 m.get("excluded_reasons", {}).items()) + ")"
                if m.get("excluded") else "none excluded")
        nt = "; ".join(f"{n} not testable: {r}" for r, n in m.get("not_testable_reasons", {}).items())
        v = (claims or {}).get(cid, {}).get("verdict", m.get("headline_verdict", "-"))
        rows.append((f"[`{cid}`](#{cid})", f"**{m.get('headline_verdict', '-')}**",
                     f"{_n(m.get('margin_at_headline'))} ({m.get('margin_unit', '')})", m.get("holds_region", "-"),
                     f"{shares} of {m.get('judged_points', m['points'])}", excl + (f"; {nt}" if nt else ""),
                     equal_effort_line(cid, v, equal or {})))
    return "\n".join([
        "## Verdict maps: where each claim holds", "",
        "Each claim judged at every point of a grid of what the paper does not state (boundary layer eps_c, "
        "control period Ts, disturbance amplitude and frequencies, evaluation window, lam, the simulated plant's J "
        "and the observer design) by **the same rule as its single-point verdict** (`hydrosim/studies/report/"
        "rules.py`: the headline and every cell call one function per claim). Windows: `whole` (the whole run) and "
        f"`after`, the claim's own window, the one its headline is judged on (t >= {CHATTER_WINDOW[0]:g} s for "
        f"chattering, t >= {SINE_WINDOW:g} s for tracking). A cell whose numbers cannot decide (a run that does not "
        "settle before it ends, a fit without a solution) is `not_testable` with its reason; a cell the claim does "
        "not speak of is `outside_domain` and left "
        "out of the shares (shown hatched in the map figure): chattering and sliding need the disturbance below the "
        "switching gain (D <= K; on Table 2's unit mass K = K'/kd), and the Bode claims (Eqs. 49-52) need every "
        f"surface inside its boundary layer for {100 * IN_LAYER_MIN:g} % of the fit window (the sliding phase). "
        "Chattering is "
        f"measured without a sign-change gate: TV(u) per second (`tv`), the RMS of u above {HF_CUTOFF_HZ:g} Hz "
        f"(`hf`) and the peak-to-peak of that high-passed u (`ripple`), each floored at {CHATTER_FLOOR:g} of the "
        "peak torque. Table 3 is judged twice: by the 3 dB rule relative to each law's own DC gain, and on the "
        "common scale s/kd (PD's gain below SMC's at 300 rad/s by the 5% margin). The margin is how far the "
        "headline point is from flipping, in the unit given (> 0: the claim's inequality holds). Equal effort: the "
        "matched conventional law spends exactly the PD law's torque; the tracking claims are also judged on the "
        "error-effort fronts (section \"Equal effort\").", "",
        _t(rows), "",
        "The region lists, per axis, the values at which a verdict occurs (a projection, not necessarily a box), "
        "within the headline's slice of the judging axes (window, criterion, rule); each claim's map figure shows "
        "every cell."])


def printed_section(rows: Sequence[Mapping]) -> str:
    out = [("case", "printed forms", "SMCSPO RMS e after (rad)", "PDSMCSPO RMS e after (rad)",
            "D_hat bias (N m, mean of D_hat - D, after)", "outcome")]
    base = {r["point"]["case"]: r for r in rows}
    for r in rows:
        case = r["point"]["case"]
        sc, joint, printed, extra = PRINTED_CASES[case]
        m = r["metrics"] or {}
        if r["error"]:
            outcome = f"failed: {r['error']}"
        else:
            ref_name = "unit_corrected" if case.startswith("unit") and "eps0" not in case else (
                "unit_eps0_0.05_corrected" if "eps0" in case else "elbow_paper_corrected")
            ref = (base.get(ref_name) or {}).get("metrics") or {}
            a, b = m.get("smcspo.after.rms_e", math.nan), ref.get("smcspo.after.rms_e", math.nan)
            if not printed:
                outcome = "reference (corrected)"
            elif not all(m.get(f"{lab}.complete", 0.0) for lab in ("smcspo", "pdsmcspo")):
                outcome = "run stopped (diverged)"
            elif math.isfinite(a) and math.isfinite(b) and b > 0:
                ratio = a / b
                outcome = ("changes nothing (within 1%)" if abs(ratio - 1) < 0.01 else
                           f"error x{ratio:.3g} of the corrected law's over this run")
                dr, dref = m.get("smcspo.drift"), ref.get("smcspo.drift")
                if dr is not None and dref is not None and abs(dr) > 100 * max(abs(dref), 1e-9):
                    outcome += (f"; e drifts at {dr:.3g} rad/s (corrected: {dref:.2g}), so the ratio depends on the "
                                "run's length (section Mechanisms)")
            else:
                outcome = "-"
        extra_s = ", ".join(f"{k} = {v:g}" for k, v in extra.items())
        out.append((f"`{case}` ({sc}{', ' + extra_s if extra_s else ''})", "+".join(printed) or "none",
                    _n(m.get("smcspo.after.rms_e")), _n(m.get("pdsmcspo.after.rms_e")),
                    _n(m.get("smcspo.D_hat_bias")), outcome))
    return "\n".join([
        "## The printed equations, tried", "",
        "Each correction of docs/paper.md switched back to the form the paper prints, alone, with the `printed` "
        "gain of the observer laws (`printed = [\"eq11\"]` etc.; a parameter of the same kernels, default none). "
        "`eq11`: x2_hat' without + psi_hat; `eq24`: the sigma term as Eqs. 40/61-64 print it, linear in x1_err "
        "with k1^2/eps0 (at eps0 = 1 rad the same inside the observer's layer, so it is also tried at "
        "eps0 = 0.05 rad); `eq47`: k2/eps0 = lam. Eq. 51 is a transfer function: its printed denominator "
        "0.5 (p + lam)^5 equals the corrected kd (p + lam)^5 at Table 4's kd = 0.5 and differs by kd/0.5 "
        "elsewhere (claims.json `pdsmcspo_error_attenuation` evidence). Recordings: none (numbers only).", "",
        _t(out), "",
        "Reading the outcomes: a printed form that leaves the error within 1% 'changes nothing' at that point; "
        "one that multiplies it by orders of magnitude is the evidence that the correction is needed. Eq. 24 as "
        "printed is a different gain on x1_err rather than an instability: at eps0 = 1 rad it is the corrected "
        "law inside the observer's layer, and where it differs (eps0 != 1) its effect on the error may go either "
        "way (the table's ratio); the correction is needed for Eq. 25's cancellation (the derivation), not for "
        "stability."])


def stress_section(rows: Sequence[Mapping]) -> str:
    out = [("stress", "observer design", "SMCSPO RMS e whole / after (mrad)", "PDSMCSPO whole / after (mrad)",
            "PD smaller (whole, after)", "PD smaller than matched (after)", "in layer SMCSPO / PDSMCSPO")]
    found = []
    for r in rows:
        p, m = r["point"], r["metrics"] or {}
        if r["error"]:
            out.append((p["stress"], p["design"], f"failed: {r['error']}", "", "", "", ""))
            continue

        def mr(lab, w, m=m):
            v = m.get(f"{lab}.{w}.rms_e")
            return _n(None if v is None else 1e3 * v)

        out.append((f"`{p['stress']}`", p["design"], f"{mr('smcspo', 'whole')} / {mr('smcspo', 'after')}",
                    f"{mr('pdsmcspo', 'whole')} / {mr('pdsmcspo', 'after')}",
                    f"{r.get('pd_smaller_whole')}, {r.get('pd_smaller_after')}",
                    str(r.get("pd_smaller_than_matched_after")),
                    f"{_n(m.get('smcspo.in_layer_fraction'))} / {_n(m.get('pdsmcspo.in_layer_fraction'))}"))
        if r.get("pd_smaller_after") or r.get("pd_smaller_whole"):
            vs = ("also against the matched SMCSPO" if r.get("pd_smaller_than_matched_after") else
                  "not against the matched SMCSPO, which gives the same error: the wider effective layer")
            found.append(f"{p['stress']} ({p['design']}; {vs})")
    verdict = ("PDSMCSPO's error is smaller than SMCSPO's (paper gains, by the 5% margin) in: " + ", ".join(found)
               if found else "No regime tried gives PDSMCSPO a smaller error than SMCSPO (by the 5% margin): "
               "Fig. 16's shape is not reproduced.")
    stresses = ", ".join(f"`{k}`" for k in STRESS)
    return "\n".join([
        "## The experiment's analogue: observer design and stress search", "",
        "The hydraulic elbow with Table 4's gains (lam = 30, kd = 0.5, eps0 = eps_c = 1) and the paper's own "
        "observer design (Eq. 47 corrected from Table 1's J, B: `scenarios/paper/elbow_table4_paper_observer.toml`) "
        "beside the plant-aware design, under each stress: " + stresses + " (payload in kg at link three; friction "
        "a factor on the cylinder's friction; supply pressure times 0.6 from t = 2 s; sensor noise sd and encoder "
        "step in rad; a valve overlap as a negative underlap, a fraction of the spool stroke; a one-sample "
        "computational delay). Recordings: `recordings/stress_<stress>_<design>.rrd`.", "",
        _t(out), "", f"**Found:** {verdict}", "",
        "The last column is the share of samples with |s_hat| <= eps_c: where both laws stay inside their "
        "boundary layers, Table 4's two laws are the same linear law (K/eps_c = K'/eps_c = lam, c = kp/kd = lam) "
        "and their errors coincide whatever the stress; they can differ only where a law leaves its layer "
        "(the `narrow_layer_eps_c_0.01` row, which narrows eps_c by Table 4's rule K = lam eps_c and so lowers the "
        "switching gain with it; the regimes section holds K fixed)."])


def assumptions_section() -> str:
    from controllers.design import PDSMCSPOGains, SMCSPOGains

    w = SMCSPOGains.table4(J=1.0, B=0.0).warnings() + PDSMCSPOGains.table4(J=1.0, B=0.0).warnings()
    return "\n".join([
        "## Assumptions the paper does not state", "",
        "- **Discretisation.** Every law runs at its joint's control period (1 ms unless a grid says otherwise), "
        "its torque held over the period (zero-order hold). The observer (Eqs. 11-12, corrected) is integrated by "
        "forward Euler at the control period with the sample's values; the plant by MuJoCo at `physics_dt`.",
        "- **Computational delay.** None by default: the command computed from the sample at t_k acts from t_k. "
        "The stress search adds a one-sample delay (`joints.<joint>.computation_delay = 1`), the Fig. 16 regimes "
        "1 and 3 samples, the check of the sampled-layer bound 0 to 3.",
        "- **Observer start.** x1_hat = y(0), x2_hat = the known initial velocity, psi_hat = 0 (the paper assumes "
        "the observer starts on its sliding surface, x1_err = x2_err = 0).",
        "- **Reaching conditions.** Table 4's gains break the paper's own conditions (not enforced, reported): "
        + "; ".join(w) + ".",
        "- **Signs and units.** e = x - x_d (Eq. 17); plant J th'' + B th' = u + D with u, D in N m; psi is an "
        "acceleration (rad/s^2), D_hat = J psi_hat; angles in rad; the simulation section's tables on a unit "
        "plant (J = 1 kg m^2, B = 0); docs/paper.md lists every convention and correction."])


FIGURES = (
    ("Fig. 3", "psi_hat/psi low-pass (Eq. 48)", "fig03_spo_bode.png", ("spo_estimate_lowpass",)),
    ("Fig. 4", "s/psi, PD below SMC", "fig04_surface_bode.png", ("pdsmcspo_surface_attenuation",)),
    ("Fig. 5", "e/psi, PD below SMC", "fig05_error_bode.png", ("pdsmcspo_error_attenuation",)),
    ("Figs. 6-7", "SMC chatters, PDSMC less", "fig06_07_chattering.png", ("pdsmc_less_chattering",)),
    ("Fig. 8", "PD break frequency lower", "fig08_break_frequency.png", ("pdsmc_lower_break_frequency",)),
    ("Figs. 9-11", "Table 3's frequency cases", "fig09_11_table3.png", ("table3_frequency_cases",)),
    ("Fig. 12", "PD step converges faster", "fig12_step.png", ("pdsmcspo_faster_step",)),
    ("Fig. 13", "PD surface reaches 0 sooner", "fig13_surface.png", ("pdsmcspo_faster_surface",)),
    ("Fig. 14", "PD sine tracking error smaller", "fig14_sine_error.png", ("pdsmcspo_smaller_tracking_error",)),
    ("Fig. 15", "PD sine surface smaller", "fig15_sine_surface.png", ("pdsmcspo_surface_attenuation",)),
    ("Fig. 16", "arm: PD error smaller (lam = 20)", "fig16_17_hydraulic_error.png",
     ("pdsmcspo_smaller_tracking_error",)),
    ("Fig. 17", "arm: lam = 30 smaller than lam = 20", "fig16_17_hydraulic_error.png",
     ("larger_lambda_smaller_error",)),
)


def figures_section(claims: Mapping[str, Mapping], maps: Mapping[str, Mapping], stress: Sequence[Mapping],
                    regimes: Sequence[Mapping] = ()) -> str:
    shape = {"holds": "yes", "holds_only_unmatched": "yes with the paper's gains, not against the matched law",
             "does_not_hold": "no", "not_testable": "not testable"}
    rows = [("paper", "shape", "counterpart", "verdict (single point)", "shape reproduces?", "where the map differs")]
    for fig, what, png, cids in FIGURES:
        cid = cids[0]
        v = claims[cid]["verdict"]
        repro = shape.get(v, v)
        if fig == "Fig. 16":
            hit = [r for r in stress if r.get("pd_smaller_after")]
            names = ", ".join(f"{r['point']['stress']} ({r['point']['design']})" for r in hit)
            both = all(r.get("pd_smaller_than_matched_after") for r in hit)
            repro = (f"only under {names}" + ("" if both else ", with the paper's gains, not against the matched law")
                     if hit else "no stress inside the layer gives it (see the stress search)")
            better = [r["regime"] for r in regimes if r.get("gap_smcspo.whole.outcome") == "smaller"]
            if better:
                same = all(r.get("gap_smcspo_matched.whole.outcome") == "same" for r in regimes
                           if r["regime"] in better)
                repro += (f"; regimes that leave the layer: {', '.join(better)}"
                          + (" (the matched SMCSPO does as well)" if same else ""))
        m = maps.get(cid, {})
        other = [f"{k} {100 * s:.0f}%" for k, s in m.get("shares", {}).items() if k != m.get("headline_verdict")]
        rows.append((fig, what, f"`{png}`, `map_{cid}.png`", f"`{v}`", repro, ", ".join(other) or "-"))
    return "\n".join(["## The paper's figures and their counterparts", "", _t(rows)])
