"""The audit's sections of report.md: the verdict maps' summary, the printed equations tried, the stress
search of the experiment's analogue, the assumptions, and the table of the paper's figures. Every number
comes from the map entries and rows that :mod:`~hydrosim.studies.report.maps` computed (also in claims.json)
or from the design functions of :mod:`controllers.design`."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from hydrosim.studies.report.maps import CHATTER_FLOOR, HF_CUTOFF_HZ, PRINTED_CASES, STRESS


def _t(rows) -> str:
    head, *body = rows
    return "\n".join(["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
                     + ["| " + " | ".join(str(c) for c in r) + " |" for r in body])


def _n(x, d=3) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{d}g}"


def maps_summary(maps: Mapping[str, Mapping]) -> str:
    rows = [("claim", "verdict at the headline point", "margin there", "share of the grid", "region (claims.json "
             "`map.headline`)")]
    for cid, m in maps.items():
        shares = ", ".join(f"{v} {100 * s:.0f}%" for v, s in m["shares"].items())
        rows.append((f"[`{cid}`](#{cid})", f"**{m.get('headline_verdict', '-')}**", _n(m.get("margin_at_headline")),
                     f"{shares} of {m['points']}", m["headline"]))
    return "\n".join([
        "## Verdict maps", "",
        "Each claim judged at every point of a grid of what the paper does not state (boundary layer eps_c, "
        "control period Ts, disturbance amplitude and frequencies, evaluation window, lam, the simulated plant's J "
        "and the observer design), with the same rules as the single-point verdicts below. The window rule is the "
        "same for every windowed measure: `whole` (the whole run) and `after` (t >= duration/2). Chattering is "
        f"measured without a sign-change gate: TV(u) per second (`tv`), the RMS of u above {HF_CUTOFF_HZ:g} Hz "
        f"(`hf`) and the peak-to-peak of that high-passed u (`ripple`), each floored at {CHATTER_FLOOR:g} of the "
        "peak torque. Table 3 is judged twice: by the 3 dB rule relative to each law's own DC gain, and on the "
        "common scale s/kd (PD's gain below SMC's at 300 rad/s by the 5% margin). Margins: how far the headline "
        "point is from flipping (`map.margin_means` in claims.json; > 0: the claim's inequality holds).", "",
        _t(rows), "",
        "The region lists, per axis, the values at which a verdict occurs (a projection, not necessarily a box); "
        "each claim's map figure shows every cell."])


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
                           f"error x{ratio:.3g} of the corrected law's")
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
        "(the `narrow_layer_eps_c_0.01` row)."])


def assumptions_section() -> str:
    from controllers.design import PDSMCSPOGains, SMCSPOGains

    w = SMCSPOGains.table4(J=1.0, B=0.0).warnings() + PDSMCSPOGains.table4(J=1.0, B=0.0).warnings()
    return "\n".join([
        "## Assumptions the paper does not state", "",
        "- **Discretisation.** Every law runs at its joint's control period (1 ms unless a grid says otherwise), "
        "its torque held over the period (zero-order hold). The observer (Eqs. 11-12, corrected) is integrated by "
        "forward Euler at the control period with the sample's values; the plant by MuJoCo at `physics_dt`.",
        "- **Computational delay.** None by default: the command computed from the sample at t_k acts from t_k. "
        "The stress search adds a one-sample delay (`joints.<joint>.computation_delay = 1`).",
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


def figures_section(claims: Mapping[str, Mapping], maps: Mapping[str, Mapping], stress: Sequence[Mapping]) -> str:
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
                     if hit else "no (no stress tried gives it, see the stress search)")
        m = maps.get(cid, {})
        other = [f"{k} {100 * s:.0f}%" for k, s in m.get("shares", {}).items() if k != m.get("headline_verdict")]
        rows.append((fig, what, f"`{png}`, `map_{cid}.png`", f"`{v}`", repro, ", ".join(other) or "-"))
    return "\n".join(["## The paper's figures and their counterparts", "", _t(rows)])
