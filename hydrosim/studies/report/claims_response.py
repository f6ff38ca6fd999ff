"""The claims on time responses, SMCSPO against PDSMCSPO: a faster step and a faster surface (Table 4, Figs.
12-13), a smaller sine-tracking error (Figs. 14, 16) and a smaller error at a larger lam (Figs. 16-17).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from hydrosim.outputs.metrics import rms
from hydrosim.studies.report.claims import MARGIN, SINE_WINDOW, SURFACE_BAND, Claim, num
from hydrosim.studies.report.rules import RULES, all_of
from hydrosim.studies.report.runs import PAPER_DIR, Runner, format_gains, gains_of, repo
from hydrosim.studies.report.signals import settle_time, window


def step_claims(runner: Runner, figs: dict) -> tuple[Claim, Claim]:
    res = runner.compare("table4_step", "link", "pdsmcspo")
    figs["step"] = res
    m = {label: r.metrics["joints"]["link"] for label, r in res.items()}
    ts = {label: m[label]["settling_time_s"] if m[label]["settling_time_s"] is not None else math.nan for label in m}
    verdict = RULES["pdsmcspo_faster_step"](ts["pdsmcspo"], ts["smcspo"], ts["smcspo_matched"]).verdict
    ev = {}
    for label in m:
        ev[f"settling_time_2pct_{label}_s"] = ts[label]
        ev[f"rise_time_{label}_s"] = m[label]["rise_time_s"] if m[label]["rise_time_s"] is not None else math.nan
        ev[f"overshoot_{label}_pct"] = m[label]["overshoot_pct"] if m[label]["overshoot_pct"] is not None else math.nan
        ev[f"u_peak_{label}_Nm"] = m[label]["u_peak"]
        ev[f"ctrl_in_layer_fraction_{label}"] = m[label].get("ctrl_in_layer_fraction", math.nan)
    du = float(np.max(np.abs(res["pdsmcspo"].trace.col("link", "u") - res["smcspo_matched"].trace.col("link", "u"))))
    ev["max_abs_u_difference_pd_vs_matched_Nm"] = du
    g = {label: r.scenario.joint("link").gains for label, r in res.items()}
    note = (f"2 % settling time of the unit step (metrics.json settling_time_s): {num(ts['pdsmcspo'])} s (PDSMCSPO) "
            f"vs {num(ts['smcspo'])} s (SMCSPO, Table 4). Table 4's columns are not matched: outside the boundary "
            f"layer the PD law switches with K'/kd = {g['pdsmcspo'].K / g['pdsmcspo'].kd:g} rad/s^2 against SMCSPO's "
            f"K = {g['smcspo'].K:g}, and its layer is eps_c/kd = {g['pdsmcspo'].eps_c / g['pdsmcspo'].kd:g} wide "
            f"in SMC terms: the peak torque is {num(m['pdsmcspo']['u_peak'])} vs {num(m['smcspo']['u_peak'])} N m. "
            f"The "
            f"matched SMCSPO (K = {g['smcspo_matched'].K:g}, eps_c = {g['smcspo_matched'].eps_c:g}) settles in "
            f"{num(ts['smcspo_matched'])} s (largest torque difference to the PD law {du:.3g} N m): the faster "
            f"step is "
            f"bought with {g['pdsmcspo'].K / g['pdsmcspo'].kd / g['smcspo'].K:g} times the switching gain, not by "
            f"the PD surface.")
    c1 = Claim("pdsmcspo_faster_step", "PDSMCSPO converges to a step faster than SMCSPO (Fig. 12)",
               "PD output converges faster", verdict, ev, [repo(PAPER_DIR / "table4_step.toml")],
               "both", note,
               f"settling {num(ts['pdsmcspo'], 3)} s vs {num(ts['smcspo'], 3)} s; "
               f"matched {num(ts['smcspo_matched'], 3)} s; "
               f"peak u {num(m['pdsmcspo']['u_peak'], 3)} vs {num(m['smcspo']['u_peak'], 3)} N m",
               ("fig12_step.png",), {k: format_gains(v) for k, v in g.items()})
    # ---- surface
    s0, s0kd, treach = {}, {}, {}
    for label, r in res.items():
        tr = r.trace
        skd = tr.col("link", "s_over_kd")
        s0[label] = float(tr.col("link", "s")[0])
        s0kd[label] = float(skd[0])
        treach[label] = settle_time(tr.t, skd, SURFACE_BAND * abs(skd[0]))
    verdict_s = RULES["pdsmcspo_faster_surface"](treach["pdsmcspo"], treach["smcspo"], treach["smcspo_matched"]).verdict
    half_raw = s0["pdsmcspo"] / s0["smcspo"]
    half_kd = s0kd["pdsmcspo"] / s0kd["smcspo"]
    ev_s = {**{f"s0_raw_{k}": v for k, v in s0.items()}, **{f"s0_over_kd_{k}": v for k, v in s0kd.items()},
            "start_ratio_raw_pd_to_smc": half_raw, "start_ratio_s_over_kd_pd_to_smc": half_kd,
            **{f"t_reach_2pct_{k}_s": v for k, v in treach.items()}}
    note_s = (f"Reaching time: the first time after which |s/kd| stays within {SURFACE_BAND:.0%} of |s/kd(0)|: "
              f"{num(treach['pdsmcspo'])} s (PDSMCSPO) vs {num(treach['smcspo'])} s (SMCSPO), "
              f"{num(treach['smcspo_matched'])} s for the matched SMCSPO. The verdict is on this reaching time "
              f"(on s/kd). The raw surface starts at kp*e(0) = {num(s0['pdsmcspo'])} against c*e(0) = "
              f"{num(s0['smcspo'])} (ratio {num(half_raw, 3)}: the paper's 'almost half', Eqs. 55-59 with r' = 0), "
              f"but on s/kd both start at {num(s0kd['pdsmcspo'])} and {num(s0kd['smcspo'])} (ratio "
              f"{num(half_kd, 3)}): the half is the kd scaling, and it is not why the PD surface converges sooner "
              f"(Eq. 59's argument); the effective switching gain K'/kd = {g['pdsmcspo'].K / g['pdsmcspo'].kd:g} vs "
              f"{g['smcspo'].K:g} is, as the matched run shows.")
    c2 = Claim("pdsmcspo_faster_surface",
               "PDSMCSPO's sliding surface reaches zero faster and starts near half of SMCSPO's (Fig. 13, Eqs. 53-59)",
               "PD surface reaches 0 sooner, starts at half", verdict_s, ev_s,
               [repo(PAPER_DIR / "table4_step.toml")], "both", note_s,
               f"reach {num(treach['pdsmcspo'], 3)} vs {num(treach['smcspo'], 3)} s "
               f"(matched {num(treach['smcspo_matched'], 3)}); s(0) {num(s0['pdsmcspo'])} vs {num(s0['smcspo'])}, "
               f"s/kd(0) {num(s0kd['pdsmcspo'])} vs {num(s0kd['smcspo'])}",
               ("fig13_surface.png",), {k: format_gains(v) for k, v in g.items()})
    return c1, c2


def _sine_numbers(res: Mapping, joint: str) -> dict:
    out: dict = {"rms_error": {}, "rms_error_whole": {}, "rms_s_over_kd": {}, "rms_s": {}, "in_layer": {},
                 "max_error": {}}
    for label, r in res.items():
        tr = r.trace
        m = window(tr.t, SINE_WINDOW)
        e = tr.col(joint, "error")
        out["rms_error"][label] = rms(e[m])
        out["rms_error_whole"][label] = rms(e)
        out["max_error"][label] = float(np.max(np.abs(e[m])))
        out["rms_s_over_kd"][label] = rms(tr.col(joint, "s_over_kd")[m])
        out["rms_s"][label] = rms(tr.col(joint, "s")[m])
        out["in_layer"][label] = float(np.mean(tr.col(joint, "ctrl_in_layer")[m]))
    return out


def tracking_claims(runner: Runner, figs: dict) -> tuple[Claim, Claim, dict]:
    unit = {lam: runner.compare(name, "link", "pdsmcspo")
            for lam, name in ((30, "fig14_sine"), (20, "fig14_sine_lam20"))}
    hyd = {lam: runner.compare(name, "elbow", "pdsmcspo") for lam, name in ((20, "fig16_hydraulic_sine_lam20"),
                                                                             (30, "fig17_hydraulic_sine_lam30"))}
    figs["sine"] = unit
    figs["hydraulic"] = hyd
    un = {lam: _sine_numbers(r, "link") for lam, r in unit.items()}
    hn = {lam: _sine_numbers(r, "elbow") for lam, r in hyd.items()}
    # ---- smaller tracking error: Fig. 14 (unit plant, lam = 30) and Fig. 16 (hydraulic elbow, lam = 20)
    cases = {"fig14_unit_lam30": un[30], "fig16_hydraulic_lam20": hn[20]}
    verdict = all_of([RULES["pdsmcspo_smaller_tracking_error"](*(c["rms_error"][k] for k in
                                                                 ("pdsmcspo", "smcspo", "smcspo_matched")))
                      for c in cases.values()])
    ev = {}
    for case, c in {**cases, "unit_lam20": un[20], "hydraulic_lam30": hn[30]}.items():
        for label in ("smcspo", "pdsmcspo", "smcspo_matched"):
            ev[f"{case}_rms_error_window_{label}_rad"] = c["rms_error"][label]
            ev[f"{case}_rms_error_whole_{label}_rad"] = c["rms_error_whole"][label]
        ev[f"{case}_smcspo_in_layer_fraction_window"] = c["in_layer"]["smcspo"]
    u30, u20, h20 = un[30], un[20], hn[20]
    note = (f"RMS of e from t = {SINE_WINDOW:g} s to the end (the start-up transient excluded) and over the whole run. "
            f"Fig. 14 (unit plant, lam = 30): {num(u30['rms_error']['smcspo'])} (SMCSPO) vs "
            f"{num(u30['rms_error']['pdsmcspo'])} rad (PDSMCSPO) in the window, both inside their layer "
            f"({u30['in_layer']['smcspo']:.0%} / {u30['in_layer']['pdsmcspo']:.0%} of the samples); over the "
            f"whole run {num(u30['rms_error_whole']['smcspo'])} vs {num(u30['rms_error_whole']['pdsmcspo'])} rad, "
            f"the difference being the start-up transient (D = 100 steps in at t = 0 outside the layer, where the PD "
            f"law switches with K'/kd = 60 against 30), which the matched SMCSPO reproduces "
            f"({num(u30['rms_error_whole']['smcspo_matched'])} rad). Fig. 16 analogue (hydraulic elbow, lam = 20): "
            f"{num(h20['rms_error']['smcspo'] * 1e3)} vs {num(h20['rms_error']['pdsmcspo'] * 1e3)} mrad (whole run "
            f"{num(h20['rms_error_whole']['smcspo'] * 1e3)} vs {num(h20['rms_error_whole']['pdsmcspo'] * 1e3)}): "
            f"inside their layer {h20['in_layer']['smcspo']:.0%} / {h20['in_layer']['pdsmcspo']:.0%} of the "
            f"window, where Table 4's laws are the same. On the unit plant at lam = 20, "
            f"SMCSPO leaves its narrower layer (inside {u20['in_layer']['smcspo']:.0%} of the window) and the PD "
            f"law's error is smaller ({num(u20['rms_error']['pdsmcspo'])} vs {num(u20['rms_error']['smcspo'])} rad), "
            f"but so is the matched SMCSPO's ({num(u20['rms_error']['smcspo_matched'])}): the wider layer, not the "
            f"PD surface. Judged on the windowed RMS in both figures' scenarios.")
    g_unit = {f"unit lam = 30, {k}": v for k, v in gains_of(unit[30], "link").items()}
    g_hyd = {f"elbow lam = 20, {k}": v for k, v in gains_of(hyd[20], "elbow").items()}
    c1 = Claim("pdsmcspo_smaller_tracking_error",
               "PDSMCSPO tracks a sine under perturbation with a smaller error (Figs. 14, 16)",
               "PD tracking error smaller", verdict.verdict, ev,
               [repo(PAPER_DIR / "fig14_sine.toml"), repo(PAPER_DIR / "fig16_hydraulic_sine_lam20.toml"),
                repo(PAPER_DIR / "fig14_sine_lam20.toml")], "both", note,
               f"window RMS e: unit {num(u30['rms_error']['smcspo'], 3)} vs "
               f"{num(u30['rms_error']['pdsmcspo'], 3)} rad; elbow {num(h20['rms_error']['smcspo'] * 1e3, 3)} vs "
               f"{num(h20['rms_error']['pdsmcspo'] * 1e3, 3)} mrad; whole run unit "
               f"{num(u30['rms_error_whole']['smcspo'], 3)} vs {num(u30['rms_error_whole']['pdsmcspo'], 3)}",
               ("fig14_sine_error.png", "fig16_17_hydraulic_error.png"), {**g_unit, **g_hyd})
    # ---- larger lambda
    verdict_l = all_of([RULES["larger_lambda_smaller_error"](n[20]["rms_error"], n[30]["rms_error"]) for n in (hn, un)])
    ev_l = {}
    for scope, n in (("hydraulic", hn), ("unit", un)):
        for lam in (20, 30):
            for label in ("smcspo", "pdsmcspo", "smcspo_matched"):
                ev_l[f"{scope}_lam{lam}_rms_error_window_{label}_rad"] = n[lam]["rms_error"][label]
                ev_l[f"{scope}_lam{lam}_rms_error_whole_{label}_rad"] = n[lam]["rms_error_whole"][label]
    note_l = (f"Windowed RMS error (t >= {SINE_WINDOW:g} s), lam = 20 -> 30. Hydraulic elbow (Figs. 16-17 analogue): "
              f"SMCSPO {num(hn[20]['rms_error']['smcspo'] * 1e3, 3)} -> "
              f"{num(hn[30]['rms_error']['smcspo'] * 1e3, 3)} mrad, PDSMCSPO "
              f"{num(hn[20]['rms_error']['pdsmcspo'] * 1e3, 3)} -> {num(hn[30]['rms_error']['pdsmcspo'] * 1e3, 3)} "
              f"mrad (whole run {num(hn[20]['rms_error_whole']['pdsmcspo'] * 1e3, 3)} -> "
              f"{num(hn[30]['rms_error_whole']['pdsmcspo'] * 1e3, 3)}). Unit plant sine: SMCSPO "
              f"{num(un[20]['rms_error']['smcspo'], 3)} -> {num(un[30]['rms_error']['smcspo'], 3)} rad, PDSMCSPO "
              f"{num(un[20]['rms_error']['pdsmcspo'], 3)} -> {num(un[30]['rms_error']['pdsmcspo'], 3)} rad. "
              f"'Reduces' = smaller by more than {MARGIN:.0%} for both laws in both scenarios (the matched SMCSPO "
              f"judged the same way).")
    c2 = Claim("larger_lambda_smaller_error",
               "raising lam from 20 to 30 reduces the tracking error of both (Figs. 16-17)",
               "lam 20 -> 30 lowers both errors", verdict_l.verdict, ev_l,
               [repo(PAPER_DIR / "fig16_hydraulic_sine_lam20.toml"),
                repo(PAPER_DIR / "fig17_hydraulic_sine_lam30.toml"),
                repo(PAPER_DIR / "fig14_sine_lam20.toml"), repo(PAPER_DIR / "fig14_sine.toml")], "both", note_l,
               f"elbow PDSMCSPO {num(hn[20]['rms_error']['pdsmcspo'] * 1e3, 3)} -> "
               f"{num(hn[30]['rms_error']['pdsmcspo'] * 1e3, 3)} mrad, SMCSPO "
               f"{num(hn[20]['rms_error']['smcspo'] * 1e3, 3)} -> {num(hn[30]['rms_error']['smcspo'] * 1e3, 3)}; "
               f"unit SMCSPO {num(un[20]['rms_error']['smcspo'], 2)} -> {num(un[30]['rms_error']['smcspo'], 2)} rad",
               ("fig16_17_hydraulic_error.png",),
               {**{f"elbow lam = {lam}, {k}": v for lam in (20, 30) for k, v in gains_of(hyd[lam], "elbow").items()},
                **{f"unit lam = {lam}, {k}": v for lam in (20, 30) for k, v in gains_of(unit[lam], "link").items()}})
    return c1, c2, un[30]
