"""The claims on the sliding perturbation observer: its estimate is Eq. 48's low-pass (Sec. 2.3.3, Fig. 3), and
PDSMCSPO against SMCSPO on the surface and the error (Sec. 2.3.4, Eqs. 49-52, Figs. 4-5 and 15).
"""

from __future__ import annotations

import numpy as np

from hydrosim.outputs.metrics import db
from hydrosim.studies.compare import compare_scenarios
from hydrosim.studies.report.bode import eq48, eq49, eq50, eq51, eq52, phasor
from hydrosim.studies.report.claims import BODE_TOL_DB, MARGIN, MARGIN_DB, SINE_WINDOW, Claim, num
from hydrosim.studies.report.rules import RULES
from hydrosim.studies.report.runs import PAPER_DIR, Runner, format_gains, repo


# ----------------------------------------------------------------------------------- Sec. 2.3.3: SPO
def spo_claim(runner: Runner, figs: dict) -> Claim:
    unit = runner.load("fig03_spo_bode")
    table1 = runner.load("fig03_spo_bode_table1")
    lam = float(unit.joint("link").gains.lam)
    series_unit = {"unit_lam30": unit, "unit_lam50": unit.replace({"joints.link.gains.lam": 50.0})}
    series_t1 = {"table1_paper_design": table1,
                 "table1_plant_aware": table1.replace({"joints.link.gains.design": "plant-aware"})}
    omegas = runner.plan.spo_omegas

    def psi_total(tr, m, joint, omega, psi):
        # the whole perturbation the observer sees: D/J + (B/J)(x2_hat - x2) (Eq. 8 with Eq. 60's B*x2_hat)
        J, B = float(table1.plant_params["J"]), float(table1.plant_params["B"])
        total = tr.col(joint, "disturbance")[m] / J + (B / J) * (tr.col(joint, "x2_hat")[m] - tr.col(joint, "qd")[m])
        return {"psi_hat_over_psi_total": phasor(tr.t[m], tr.col(joint, "psi_hat")[m], omega)
                / phasor(tr.t[m], total, omega)}

    sw1 = runner.sweep("fig03_spo_bode", series_unit, omegas, ("psi_hat",), settle=1.0)
    sw2 = runner.sweep("fig03_spo_bode_table1", series_t1, omegas, ("psi_hat",), settle=3.0, extra=psi_total)
    from controllers.design import psi_hat_over_disturbance

    allseries = {**series_unit, **series_t1}
    gains = {label: sc.joint("link").gains for label, sc in allseries.items()}
    measured = {**sw1["gain"], **sw2["gain"]}
    points, dev48, devmodel = {}, {}, {}
    b = float(table1.plant_params["B"]) / float(table1.plant_params["J"])
    for label, per in measured.items():
        g = gains[label]
        lam_s = float(g.lam)
        bb = b if label.startswith("table1") else 0.0
        rows = []
        for omega, pt in per.items():
            p = 1j * omega
            model = psi_hat_over_disturbance(p, g.k1, g.k2, g.alpha3, g.eps0, bb)
            row = {"omega": omega, "measured_db": db(pt["psi_hat"]), "analytic_db": db(eq48(p, lam_s)),
                   "model_db": db(model), "phase_deg": float(np.degrees(np.angle(pt["psi_hat"])))}
            if "psi_hat_over_psi_total" in pt:
                row["measured_over_psi_total_db"] = db(pt["psi_hat_over_psi_total"])
            rows.append(row)
        applies = label != "table1_paper_design"
        points[label] = {"signal": "psi_hat / (D/J)", "lam": lam_s, "design": g.design, "theory_applies": applies,
                         "analytic": f"Eq. 48, lam^3/(p+lam)^3 with lam = {lam_s:g}",
                         "model": ("psi_hat/(D/J) of these gains on the J, B plant (controllers.design."
                                   f"psi_hat_over_disturbance, b = B/J = {bb:.4g})"), "points": rows}
        dev48[label] = max(abs(r["measured_db"] - r["analytic_db"]) for r in rows)
        devmodel[label] = max(abs(r["measured_db"] - r["model_db"]) for r in rows)
    runner.bode["fig03_spo_bode"] = points
    figs["spo"] = {"points": points, "b": b, "gains": gains}
    applies = [k for k, v in points.items() if v["theory_applies"]]
    worst = max(dev48[k] for k in applies)
    gap_rows = {r["omega"]: r for r in points["table1_paper_design"]["points"]}
    total_dev = max(abs(r["measured_over_psi_total_db"] - r["analytic_db"]) for r in gap_rows.values())
    ev = {f"max_deviation_eq48_{k}_db": dev48[k] for k in measured}
    ev.update({f"max_deviation_model_{k}_db": devmodel[k] for k in measured})
    for w in omegas:
        ev[f"unit_lam30_measured_at_{w:g}_db"] = db(measured["unit_lam30"][w]["psi_hat"])
        ev[f"eq48_lam30_at_{w:g}_db"] = db(eq48(1j * w, lam))
        ev[f"table1_paper_design_measured_at_{w:g}_db"] = gap_rows[w]["measured_db"]
    ev["table1_paper_design_psi_hat_over_psi_total_max_deviation_eq48_db"] = total_dev
    ev["table1_paper_design_slow_pole_rad_s"] = float(min(abs(np.roots([1.0, gains["table1_paper_design"].k1 + b,
                                                                        gains["table1_paper_design"].k1 * b
                                                                        + gains["table1_paper_design"].k2,
                                                                        gains["table1_paper_design"].alpha3 ** 2
                                                                        * gains["table1_paper_design"].k2]).real)))
    verdict = RULES["spo_estimate_lowpass"](worst, BODE_TOL_DB).verdict
    shown = [w for w in omegas if w in (3.0, 10.0, 30.0)] or list(omegas)
    meas = "/".join(num(db(measured["unit_lam30"][w]["psi_hat"]), 3) for w in shown)
    theo = "/".join(num(db(eq48(1j * w, lam)), 3) for w in shown)
    wmax = max(gap_rows, key=lambda w: abs(gap_rows[w]["measured_db"] - gap_rows[w]["analytic_db"]))
    note = (f"psi_hat over psi = D/J measured through MuJoCo by fitting sin/cos over whole periods: on the unit plant "
            f"(lam = 30 and lam = 50, Fig. 3's two curves) and on Table 1's plant with the plant-aware observer, "
            f"every point is within {num(worst, 2)} dB of Eq. 48 (tolerance {BODE_TOL_DB} dB); lam = 30 at "
            f"{'/'.join(f'{w:g}' for w in shown)} rad/s: {meas} dB measured vs {theo} dB. Where the theory does not "
            f"apply: the paper's Eq. 47 observer on Table 1's plant (J = 303, B = 15,355) ignores B/J = {b:.1f} 1/s; "
            f"psi_hat/(D/J) then has a slow pole at -{num(ev['table1_paper_design_slow_pole_rad_s'], 3)} rad/s and "
            f"reads {num(gap_rows[wmax]['measured_db'], 3)} dB at {wmax:g} rad/s against Eq. 48's "
            f"{num(gap_rows[wmax]['analytic_db'], 3)} dB (gap "
            f"{num(gap_rows[wmax]['measured_db'] - gap_rows[wmax]['analytic_db'], 3)} dB). "
            f"The cause is confirmed two ways: the measured points follow that plant's own transfer function within "
            f"{num(devmodel['table1_paper_design'], 2)} dB, and psi_hat over the whole perturbation the observer "
            f"sees, D/J + (B/J)(x2_hat - x2), is Eq. 48 within {num(total_dev, 2)} dB: the observer's own velocity "
            f"error, fed back through B, is part of its psi. The plant-aware design puts the poles back at -lam.")
    key = (f"lam = 30: {meas} dB vs Eq. 48 {theo} dB; Table 1 plant, paper design: "
           f"{num(gap_rows[wmax]['measured_db'], 3)} dB at {wmax:g} rad/s (Eq. 48: "
           f"{num(gap_rows[wmax]['analytic_db'], 3)})")
    return Claim("spo_estimate_lowpass", "psi_hat/psi = lam^3/(p+lam)^3 (Eq. 48, Fig. 3)",
                 "estimate is a 3rd-order low-pass at lam", verdict, ev,
                 [repo(PAPER_DIR / "fig03_spo_bode.toml"), repo(PAPER_DIR / "fig03_spo_bode_table1.toml")], "paper",
                 note, key, ("fig03_spo_bode.png",), {k: format_gains(v) for k, v in gains.items()})


# ------------------------------------------------------------------- Sec. 2.3.4: SMCSPO vs PDSMCSPO
def spo_laws_bode_claims(runner: Runner, figs: dict, sine: dict) -> tuple[Claim, Claim]:
    base = runner.load("fig04_05_spo_bode")
    series = compare_scenarios(base, "link", ["smcspo", "pdsmcspo"], matched=True)
    omegas = runner.plan.surface_omegas
    sw = runner.sweep("fig04_05_spo_bode", series, omegas, ("s", "s_over_kd", "error"), settle=1.0)
    gains = {label: sc.joint("link").gains for label, sc in series.items()}
    g_pd = gains["pdsmcspo"]
    lam, kp, kd = float(g_pd.lam), float(g_pd.kp), float(g_pd.kd)
    figs["spo_laws_bode"] = {"gain": sw["gain"], "lam": lam, "kp": kp, "kd": kd}
    pts_s, pts_e, dev_s, dev_e = {}, {}, {}, {}
    for label, per in sw["gain"].items():
        pd = label == "pdsmcspo"
        rs, re_ = [], []
        for omega, pt in per.items():
            p = 1j * omega
            a_s = eq49(p, lam, kp, kd) if pd else eq50(p, lam)
            a_e = eq51(p, lam, kp, kd) if pd else eq52(p, lam)
            rs.append({"omega": omega, "measured_raw_db": db(pt["s"]), "analytic_raw_db": db(a_s),
                       "measured_db": db(pt["s_over_kd"]), "analytic_db": db(a_s / (kd if pd else 1.0))})
            re_.append({"omega": omega, "measured_db": db(pt["error"]), "analytic_db": db(a_e)})
        pts_s[label] = {"signal": "s / psi (measured_db: s_over_kd)", "theory_applies": True,
                        "analytic": "Eq. 49" if pd else "Eq. 50", "points": rs}
        pts_e[label] = {"signal": "e / psi", "theory_applies": True,
                        "analytic": "Eq. 51 corrected (kd*(p+lam)^5)" if pd else "Eq. 52", "points": re_}
        dev_s[label] = max(max(abs(r["measured_raw_db"] - r["analytic_raw_db"]),
                               abs(r["measured_db"] - r["analytic_db"])) for r in rs)
        dev_e[label] = max(abs(r["measured_db"] - r["analytic_db"]) for r in re_)
    runner.bode["fig04_surface_bode"] = pts_s
    runner.bode["fig05_error_bode"] = pts_e
    G = sw["gain"]

    def diff(sig, conv, ws=omegas):
        return [db(G["pdsmcspo"][w][sig]) - db(G[conv][w][sig]) for w in ws]

    # ---- surface
    raw = diff("s", "smcspo")
    skd_p, skd_m = diff("s_over_kd", "smcspo"), diff("s_over_kd", "smcspo_matched")
    rs_ = sine["rms_s_over_kd"]
    verdict = RULES["pdsmcspo_surface_attenuation"](skd_p, skd_m).verdict
    agree_s = all(v <= BODE_TOL_DB for v in dev_s.values())
    ev = {"raw_s_pd_minus_smc_min_db": min(raw), "raw_s_pd_minus_smc_max_db": max(raw),
          "kd_db": db(kd), "s_over_kd_pd_minus_smc_max_abs_db": max(abs(x) for x in skd_p),
          "s_over_kd_pd_minus_smc_matched_max_abs_db": max(abs(x) for x in skd_m),
          **{f"max_deviation_{k}_db": v for k, v in dev_s.items()},
          **{f"fig15_rms_s_over_kd_{k}_rad_s": v for k, v in rs_.items()},
          **{f"fig15_rms_raw_s_{k}_rad_s": v for k, v in sine["rms_s"].items()}}
    note = (f"Bode of s/psi through MuJoCo, inside both layers (unit plant, D = 5 sin(w t), "
            f"{len(omegas)} frequencies): the raw PDSMCSPO surface is {min(raw):.3f} to {max(raw):.3f} dB "
            f"against SMCSPO's, the factor kd = {kd:g} ({db(kd):.3f} dB): Eq. 49 = kd * Eq. 50 when kp = kd*lam. "
            f"On the common scale s/kd the two are at most {max(abs(x) for x in skd_p):.3f} dB apart (paper gains; "
            f"{max(abs(x) for x in skd_m):.3f} dB against the matched SMCSPO): Table 4's two laws have the same "
            f"K/eps_c = lam inside the layer. Every point is within {max(dev_s.values()):.3f} dB of Eqs. 49/50 "
            f"(tolerance {BODE_TOL_DB} dB{'' if agree_s else ': NOT met'}). In the Fig. 15 run (sine tracking, "
            f"t >= {SINE_WINDOW:g} s) the RMS of s/kd is {num(rs_['smcspo'])} (SMCSPO) vs {num(rs_['pdsmcspo'])} "
            f"(PDSMCSPO) rad/s, the raw s {num(sine['rms_s']['smcspo'])} vs {num(sine['rms_s']['pdsmcspo'])}: the "
            f"paper's 'more attenuation' is the kd scaling of the surface, not a smaller response. 'More' needs the "
            f"PD law's s/kd gain lower by more than {-MARGIN_DB:.3f} dB at every frequency and its RMS s/kd in the "
            f"Fig. 15 run smaller by {MARGIN:.0%}.")
    c1 = Claim("pdsmcspo_surface_attenuation",
               "PDSMCSPO attenuates perturbation on the sliding surface more than SMCSPO (Eqs. 49-50, Figs. 4, 15)",
               "PD surface attenuates psi more", verdict, ev,
               [repo(PAPER_DIR / "fig04_05_spo_bode.toml"), repo(PAPER_DIR / "fig14_sine.toml")], "both", note,
               f"raw s {num(min(raw), 3)} dB (= kd); s/kd at most {max(abs(x) for x in skd_p):.3f} dB apart; "
               f"Fig. 15 RMS s/kd {num(rs_['smcspo'], 3)} vs {num(rs_['pdsmcspo'], 3)} rad/s",
               ("fig04_surface_bode.png", "fig15_sine_surface.png"), {k: format_gains(v) for k, v in gains.items()})
    # ---- error
    e_p, e_m = diff("error", "smcspo"), diff("error", "smcspo_matched")
    re_w = sine["rms_error"]
    verdict_e = RULES["pdsmcspo_error_attenuation"](e_p, e_m).verdict
    agree_e = all(v <= BODE_TOL_DB for v in dev_e.values())
    p0 = 1j * omegas[0]
    ev_e = {"e_pd_minus_smc_max_abs_db": max(abs(x) for x in e_p),
            "e_pd_minus_smc_matched_max_abs_db": max(abs(x) for x in e_m),
            "eq51_corrected_minus_eq52_db": db(eq51(p0, lam, kp, kd)) - db(eq52(p0, lam)),
            "eq51_printed_minus_eq52_db": db(eq49(p0, lam, kp, kd) / (0.5 * (p0 + lam))) - db(eq52(p0, lam)),
            **{f"max_deviation_{k}_db": v for k, v in dev_e.items()},
            **{f"fig14_rms_error_window_{k}_rad": v for k, v in re_w.items()}}
    note_e = (f"Bode of e/psi through MuJoCo in the same runs: PDSMCSPO and SMCSPO are at most "
              f"{ev_e['e_pd_minus_smc_max_abs_db']:.3f} dB apart ({ev_e['e_pd_minus_smc_matched_max_abs_db']:.3f} dB "
              f"against the matched SMCSPO), every point within {max(dev_e.values()):.3f} dB of Eq. 52 / Eq. 51 "
              f"corrected (tolerance {BODE_TOL_DB} dB{'' if agree_e else ': NOT met'}). Eq. 51 corrected (denominator "
              f"kd*(p+lam)^5) equals Eq. 52 for kp = kd*lam ({ev_e['eq51_corrected_minus_eq52_db']:.3f} dB); as "
              f"printed (0.5*(p+lam)^5) it is the same function for kd = 0.5 "
              f"({ev_e['eq51_printed_minus_eq52_db']:.3f} dB): "
              f"the paper's own equations give no extra attenuation, so its Fig. 5 cannot follow from them. Judged "
              f"on e (the common scale): 'more' needs PD's |e/psi| lower by more than {-MARGIN_DB:.3f} dB at every "
              f"frequency. In the Fig. 14 run the windowed RMS error is {num(re_w['smcspo'])} vs "
              f"{num(re_w['pdsmcspo'])} rad (see pdsmcspo_smaller_tracking_error).")
    c2 = Claim("pdsmcspo_error_attenuation",
               "PDSMCSPO attenuates perturbation on the output error more than SMCSPO (Eqs. 51-52, Fig. 5)",
               "PD error attenuates psi more", verdict_e, ev_e,
               [repo(PAPER_DIR / "fig04_05_spo_bode.toml")], "both", note_e,
               f"e/psi, PD minus SMC: at most {ev_e['e_pd_minus_smc_max_abs_db']:.3f} dB apart; "
               "Eq. 51 (corrected) = Eq. 52",
               ("fig05_error_bode.png",), {k: format_gains(v) for k, v in gains.items()})
    return c1, c2
