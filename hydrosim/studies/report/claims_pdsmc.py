"""The claims of Sec. 3.1, SMC against PDSMC with Table 2's and Table 3's set-ups: less chattering (Figs. 6-7),
a smaller switching gain (Eq. 30), a lower break frequency of s/psi (Eq. 32, Fig. 8) and Table 3's frequency
cases (Figs. 9-11).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hydrosim.core.trace import Trace
from hydrosim.outputs.metrics import db
from hydrosim.studies.compare import compare_scenarios
from hydrosim.studies.report.bode import bode_steps, first_order, fit_first_order
from hydrosim.studies.report.claims import (
    AFFECT_DB,
    BODE_TOL_DB,
    CHATTER_FLOOR,
    CHATTER_WINDOW,
    DC_OMEGA,
    HOLD_BAND,
    MARGIN,
    TABLE3_OMEGAS,
    Claim,
    num,
    smallest_holding_gain,
    step_held,
)
from hydrosim.studies.report.rules import RULES, best_of
from hydrosim.studies.report.runs import PAPER_DIR, Runner, format_gains, gains_of, repo
from hydrosim.studies.report.signals import switch_rate, total_variation_per_s, window


def chattering_claim(runner: Runner, figs: dict) -> Claim:
    configs = {}
    for layer in (False, True):
        name = "table2_step_layer" if layer else "table2_step"
        for ts in (1e-3, 1e-4):
            over = {"physics_dt": 1e-4, "joints.link.control_dt": 1e-4} if ts < 1e-3 else None
            res = runner.compare(name, "link", "pdsmc", over, group=f"{name}_Ts{ts:.0e}")
            row = {}
            for label, r in res.items():
                tr = r.trace
                m = window(tr.t, CHATTER_WINDOW[0])
                t = tr.t[m]
                row[label] = {"tv": total_variation_per_s(t, tr.col("link", "u")[m]),
                              "switch": switch_rate(t, tr.col("link", "a_sw")[m]),
                              "e_mean": float(np.mean(tr.col("link", "error")[m])),
                              "s_p2p": float(np.ptp(tr.col("link", "s_over_kd")[m])),
                              "u_peak": float(np.max(np.abs(tr.col("link", "u"))))}
            configs[(layer, ts)] = (name, res, row)
    figs["chattering"] = {k: v[1] for k, v in configs.items()}
    figs["chattering_tv"] = {k: {label: x["tv"] for label, x in v[2].items()} for k, v in configs.items()}

    def judged(row):  # the map's rule (TV(u) floored at CHATTER_FLOOR of the peak torque), one setting
        floor = CHATTER_FLOOR * max(row["smc"]["u_peak"], row["pdsmc"]["u_peak"])
        return RULES["pdsmc_less_chattering"](row["pdsmc"]["tv"], row["smc"]["tv"], row["smc_matched"]["tv"], floor)

    verdict = best_of([judged(row) for _, _, row in configs.values()])
    ev, table = {}, []
    for (layer, ts), (_name, _res, row) in configs.items():
        tag = f"{'layer' if layer else 'sign'}_Ts{ts:.0e}"
        for label in ("smc", "pdsmc", "smc_matched"):
            ev[f"{tag}_{label}_tv_u_Nm_per_s"] = row[label]["tv"]
        ev[f"{tag}_smc_switch_rate_per_s"] = row["smc"]["switch"]
        ev[f"{tag}_pdsmc_switch_rate_per_s"] = row["pdsmc"]["switch"]
        ev[f"{tag}_smc_mean_error_rad"] = row["smc"]["e_mean"]
        ev[f"{tag}_pdsmc_mean_error_rad"] = row["pdsmc"]["e_mean"]
        for label in ("smc", "pdsmc", "smc_matched"):
            x = row[label]
            table.append((f"{'eps_c = 1' if layer else 'sign (eps_c = 0)'}, Ts = {ts:g} s", label, num(x["tv"]),
                          num(x["switch"]), num(x["s_p2p"]), num(x["e_mean"]), num(x["u_peak"])))
    sign = configs[(False, 1e-3)][2]
    lay = configs[(True, 1e-3)][2]
    sign4 = configs[(False, 1e-4)][2]
    same_sign = max(float(np.max(np.abs(configs[(False, ts)][1]["pdsmc"].trace.col("link", "u")
                                       - configs[(False, ts)][1]["smc"].trace.col("link", "u"))))
                    for ts in (1e-3, 1e-4))
    ev["sign_max_abs_u_difference_smc_pdsmc_Nm"] = same_sign
    g_pd = configs[(False, 1e-3)][1]["pdsmc"].scenario.joint("link").gains
    g_smc = configs[(False, 1e-3)][1]["smc"].scenario.joint("link").gains
    g_lay = configs[(True, 1e-3)][1]["pdsmc"].scenario.joint("link").gains
    pair = math.isclose(g_pd.K / g_pd.kd, g_smc.K) and math.isclose(g_pd.kp / g_pd.kd, g_smc.c)
    same = "the same torque sequence" if same_sign < 1e-9 else "torque sequences"
    quiet = lay["smc"]["switch"] == 0 and lay["pdsmc"]["switch"] == 0
    note = (f"Metric: total variation of the torque u per second, TV(u), and the switching rate of the switching "
            f"term a_sw, in the window t = {CHATTER_WINDOW[0]:g}-{CHATTER_WINDOW[1]:g} s (after the reaching phase "
            f"and the surface's transient). With sign switching (Table 2 as printed) SMC and PDSMC give {same} "
            f"(largest difference {same_sign:.3g} N m): Table 2's gains are {'' if pair else 'not '}a matched pair "
            f"(K'/kd = {g_pd.K / g_pd.kd:g} against K = {g_smc.K:g}, kp/kd = {g_pd.kp / g_pd.kd:g} against "
            f"c = {g_smc.c:g}); TV(u) {num(sign['smc']['tv'])} vs {num(sign['pdsmc']['tv'])} N m/s at Ts = 1e-3 s, "
            f"{num(sign4['smc']['tv'])} vs {num(sign4['pdsmc']['tv'])} at 1e-4 s. With the boundary layer "
            f"eps_c = {g_lay.eps_c:g} for both (unmatched: the PD layer is eps_c/kd = {g_lay.eps_c / g_lay.kd:g} "
            f"in SMC terms) the switching rates in the window are {num(lay['smc']['switch'])} and "
            f"{num(lay['pdsmc']['switch'])} /s and TV(u) {num(lay['smc']['tv'], 3)} vs {num(lay['pdsmc']['tv'], 3)} "
            f"N m/s{' (no switching: the tail of the transient)' if quiet else ''}; the PD law's wider layer "
            f"multiplies the steady error against D = 500 by {num(lay['pdsmc']['e_mean'] / lay['smc']['e_mean'], 3)} "
            f"({num(lay['pdsmc']['e_mean'], 3)} vs {num(lay['smc']['e_mean'], 3)} rad). Less chattering needs a "
            f"PD TV(u) smaller by more than {MARGIN:.0%} in one of the four settings, each TV(u) floored at "
            f"{CHATTER_FLOOR:g} of the peak torque (the map's rule: rules.RULES; below the floor neither chatters).")
    key = (f"TV(u), sign: {num(sign['smc']['tv'], 3)} vs {num(sign['pdsmc']['tv'], 3)} N m/s; eps_c = 1: "
           f"{num(lay['smc']['tv'], 2)} vs {num(lay['pdsmc']['tv'], 2)} N m/s"
           f"{' (no switching)' if quiet else ''}, mean e {num(lay['smc']['e_mean'], 2)} vs "
           f"{num(lay['pdsmc']['e_mean'], 2)} rad")
    return Claim("pdsmc_less_chattering", "PDSMC chatters less than SMC (Sec. 2.3.1a, Figs. 6-7)",
                 "less chattering in output and surface", verdict.verdict, ev,
                 [repo(PAPER_DIR / "table2_step.toml"), repo(PAPER_DIR / "table2_step_layer.toml")], "both", note,
                 key, ("fig06_07_chattering.png",),
                 {**{f"sign, {k}": v for k, v in gains_of(configs[(False, 1e-3)][1], "link").items()},
                  **{f"eps_c = 1, {k}": v for k, v in gains_of(configs[(True, 1e-3)][1], "link").items()}},
                 evidence_table=[("setting", "run", "TV(u) N m/s", "a_sw switches /s", "p-p s/kd rad/s",
                                  "mean e rad", "peak u N m"), *table])


def switching_gain_claim(runner: Runner, figs: dict) -> Claim:
    base = runner.load("table2_step")
    d = float(base.data()["joints"]["link"]["disturbance"]["value"])
    kd = float(base.data()["joints"]["link"]["gains_for"]["pdsmc"]["kd"])
    hi0 = 2.0 * float(base.joint("link").gains.K)
    traces: dict[str, Trace] = {}
    samples: dict[str, list] = {"smc": [], "pdsmc": []}

    def holds(law: str, k: float) -> tuple[bool, Any]:
        sc = base.replace({"joints.link.gains.K": float(k)}, controllers={"link": law})
        r = runner.run(sc)
        held, worst = step_held(r.trace, "link")
        samples[law].append((k, worst))
        traces[f"{law}_K{k:.6g}"] = r.trace
        return held, r

    kmin, at = {}, {}
    for law in ("smc", "pdsmc"):
        kmin[law], best = smallest_holding_gain(lambda k, law=law: holds(law, k), hi0, runner.plan.bisect_iterations)
        if best is not None:
            at[law] = best
    runner.record("table2_switching_gain", traces)
    figs["switching_gain"] = {"samples": samples, "kd": kd, "d": d, "band": HOLD_BAND}
    ev = {"K_min_smc_rad_s2": kmin["smc"], "Kprime_min_pdsmc_rad_s2": kmin["pdsmc"],
          "Kprime_min_over_kd_rad_s2": kmin["pdsmc"] / kd, "ratio_Kprime_min_to_K_min": kmin["pdsmc"] / kmin["smc"],
          "ratio_effective_Kprime_over_kd_to_K_min": kmin["pdsmc"] / kd / kmin["smc"],
          "eq30_bound_smc_psi_rad_s2": d, "eq30_bound_pdsmc_kd_psi_rad_s2": kd * d,
          "table2_K": float(base.joint("link").gains.K),
          "table2_Kprime": float(base.data()["joints"]["link"]["gains_for"]["pdsmc"]["K"])}
    matched_check = None
    if "pdsmc" in at and "smc" in at:
        ev["u_peak_at_K_min_smc_Nm"] = float(np.max(np.abs(at["smc"].trace.col("link", "u"))))
        ev["u_peak_at_Kprime_min_pdsmc_Nm"] = float(np.max(np.abs(at["pdsmc"].trace.col("link", "u"))))
        # the matched SMC of the threshold PD design gives the same torques
        pd_sc = at["pdsmc"].scenario
        matched_sc = compare_scenarios(pd_sc, "link", ["pdsmc"], matched=True)["smc_matched"]
        mr = runner.run(matched_sc)
        traces_m = {"pdsmc_at_Kprime_min": at["pdsmc"].trace, "smc_matched": mr.trace}
        runner.record("table2_switching_gain_matched", traces_m)
        matched_check = float(np.max(np.abs(mr.trace.col("link", "u") - at["pdsmc"].trace.col("link", "u"))))
        ev["matched_smc_K_rad_s2"] = float(mr.scenario.joint("link").gains.K)
        ev["matched_max_abs_u_difference_Nm"] = matched_check
    verdict = RULES["pdsmc_smaller_switching_gain"](kmin["smc"], kmin["pdsmc"], kd).verdict
    res = (f"{num(kmin['smc'])} rad/s^2 for SMC's K and {num(kmin['pdsmc'])} for PDSMC's K' "
           f"(ratio {num(kmin['pdsmc'] / kmin['smc'], 3)})")
    note = (f"Measured by bisection ({runner.plan.bisect_iterations} steps on [0, {hi0:g}] rad/s^2) on Table 2's step "
            f"against D = {d:g} with sign switching, Ts = 1e-3 s: the smallest switching gain that holds the step "
            f"(|e| <= {HOLD_BAND:g} rad over the last 0.5 s) is {res}; Eq. 30's bounds are |psi| = {d:g} and "
            f"kd*|psi| = {kd * d:g}. The printed K' is smaller because it is defined on the kd-scaled surface: the "
            f"switching acceleration the PD law commands is K'/kd = {num(kmin['pdsmc'] / kd)} rad/s^2, the same as "
            f"SMC's K, and so is the torque (peak {num(ev.get('u_peak_at_Kprime_min_pdsmc_Nm'))} vs "
            f"{num(ev.get('u_peak_at_K_min_smc_Nm'))} N m). The matched SMC of the threshold PD design "
            f"(K = K'/kd = {num(ev.get('matched_smc_K_rad_s2'))}) gives the PD law's torques (largest difference "
            f"{num(matched_check, 3)} N m): what differs is the effective switching gain's name, not its size.")
    key = (f"K_min {num(kmin['smc'])} vs K'_min {num(kmin['pdsmc'])} rad/s^2; K'_min/kd = "
           f"{num(kmin['pdsmc'] / kd)}")
    return Claim("pdsmc_smaller_switching_gain",
                 "PDSMC needs a smaller switching gain K' than SMC's K for the same disturbance (Eq. 30, Table 2)",
                 "K' = 275 < K = 550 suffices", verdict, ev, [repo(PAPER_DIR / "table2_step.toml")], "both", note, key,
                 ("table2_switching_gain.png",),
                 {"smc (swept K)": "K swept, c = 16, eps_c = 0, J = 1, B = 0",
                  "pdsmc (swept K')": "K' swept, kp = 8, kd = 0.5, eps_c = 0, J = 1, B = 0",
                  "smc_matched": "K = K'_min/kd, c = 16, eps_c = 0"})


def surface_bode_claims(runner: Runner, figs: dict) -> tuple[Claim, Claim]:
    base = runner.load("fig08_surface_bode")
    series = compare_scenarios(base, "link", ["smc", "pdsmc"], matched=True)
    omegas = tuple(sorted(set(runner.plan.smc_omegas) | set(TABLE3_OMEGAS) | {DC_OMEGA}))
    sw = runner.sweep("fig08_surface_bode", series, omegas, ("s", "s_over_kd"), settle=0.2, keep=TABLE3_OMEGAS)
    gains = {label: sc.joint("link").gains for label, sc in series.items()}
    # analytic: s/psi = kd/(p + K'/eps_c) raw for the PD law, s/kd/psi = 1/(p + K'/eps_c)
    analytic = {}
    for label, g in gains.items():
        kd = getattr(g, "kd", 1.0)
        analytic[label] = (kd, g.K / g.eps_c)
    figs["surface_bode"] = {"gain": sw["gain"], "analytic": analytic, "traces": sw["traces"], "omegas": omegas}
    points, devs, fits = {}, {}, {}
    for label, per in sw["gain"].items():
        kd, pole = analytic[label]
        rows = []
        for omega, pt in per.items():
            a_raw = first_order(1j * omega, kd, pole)
            a_skd = first_order(1j * omega, 1.0, pole)
            rows.append({"omega": omega, "measured_db": db(pt["s_over_kd"]), "analytic_db": db(a_skd),
                         "measured_raw_db": db(pt["s"]), "analytic_raw_db": db(a_raw),
                         "phase_deg": float(np.degrees(np.angle(pt["s_over_kd"])))})
        points[label] = {"signal": "s_over_kd / psi (and raw s / psi)", "theory_applies": True,
                         "analytic": f"{'kd' if kd != 1 else '1'}/(p + {pole:g})", "points": rows}
        devs[label] = max(max(abs(r["measured_db"] - r["analytic_db"]),
                              abs(r["measured_raw_db"] - r["analytic_raw_db"])) for r in rows)
        ws = sorted(per)
        fits[label] = fit_first_order(ws, [abs(per[w]["s_over_kd"]) for w in ws])
    runner.bode["fig08_surface_bode"] = points
    wb = {label: fits[label][1] for label in fits}
    agree = all(v <= BODE_TOL_DB for v in devs.values())
    verdict = RULES["pdsmc_lower_break_frequency"](wb["pdsmc"], wb["smc"], wb["smc_matched"]).verdict
    ev = {"break_frequency_smc_rad_s": wb["smc"], "break_frequency_pdsmc_rad_s": wb["pdsmc"],
          "break_frequency_smc_matched_rad_s": wb["smc_matched"],
          "analytic_K_over_eps_c_smc": analytic["smc"][1], "analytic_Kprime_over_eps_c_pdsmc": analytic["pdsmc"][1],
          "analytic_K_over_eps_c_smc_matched": analytic["smc_matched"][1],
          **{f"sampled_loop_pole_{k}_rad_s": -math.log(1.0 - analytic[k][1] * bode_steps(1e3)[1]) / bode_steps(1e3)[1]
             for k in analytic},
          "dc_gain_s_over_kd_smc_db": db(sw["gain"]["smc"][DC_OMEGA]["s_over_kd"]),
          "dc_gain_s_over_kd_pdsmc_db": db(sw["gain"]["pdsmc"][DC_OMEGA]["s_over_kd"]),
          "dc_gain_raw_s_pdsmc_db": db(sw["gain"]["pdsmc"][DC_OMEGA]["s"]),
          **{f"max_deviation_from_analytic_{k}_db": v for k, v in devs.items()}}
    note = (f"Measured gain of s/psi (psi = D, unit plant) at {len(omegas)} frequencies inside the boundary layer "
            f"eps_c = 1, with a first-order low-pass fitted through the points: break frequency "
            f"{num(wb['smc'])} rad/s (SMC, K/eps_c = {analytic['smc'][1]:g}), {num(wb['pdsmc'])} (PDSMC, "
            f"K'/eps_c = {analytic['pdsmc'][1]:g}) and {num(wb['smc_matched'])} for the matched SMC (K = 550, "
            f"eps_c = eps_c/kd = 2). Every point is within {num(max(devs.values()), 2)} dB of its analytic transfer "
            f"function (tolerance {BODE_TOL_DB} dB{'' if agree else ': NOT met'}); the fitted breaks sit a few "
            f"per cent above K/eps_c because the loop is sampled: at Ts = 1e-4 s its pole is -ln(1 - Ts K/eps_c)/Ts = "
            f"{num(ev['sampled_loop_pole_smc_rad_s'])} and {num(ev['sampled_loop_pole_pdsmc_rad_s'])} rad/s. "
            f"What differs with the paper's gains "
            f"is the boundary layer width: the same eps_c = 1 on the PD surface is a layer twice as wide in SMC terms "
            f"(eps_c/kd = 2), i.e. a softer loop K/eps_c = 275 instead of 550. On the common scale s/kd the PD "
            f"law's lower break comes with a "
            f"{ev['dc_gain_s_over_kd_pdsmc_db'] - ev['dc_gain_s_over_kd_smc_db']:.2f} dB larger low-frequency gain "
            f"({num(ev['dc_gain_s_over_kd_pdsmc_db'])} vs {num(ev['dc_gain_s_over_kd_smc_db'])} dB): it is more "
            f"sensitive to the perturbation at every frequency, not less.")
    c1 = Claim("pdsmc_lower_break_frequency",
               "PDSMC's s/psi is a low-pass with break frequency K'/eps_c below SMC's K/eps_c (Eq. 32, Fig. 8)",
               "break 275 rad/s (PDSMC) vs 550 (SMC)", verdict, ev,
               [repo(PAPER_DIR / "fig08_surface_bode.toml")], "both", note,
               f"break {num(wb['pdsmc'], 3)} vs {num(wb['smc'], 3)} rad/s; matched SMC {num(wb['smc_matched'], 3)}",
               ("fig08_break_frequency.png",), {k: format_gains(v) for k, v in gains.items()})

    # ---- Table 3: relative gain to DC at the three frequencies
    pattern = {50.0: (True, True), 300.0: (True, False), 1000.0: (False, False)}
    rel = {label: {w: db(sw["gain"][label][w]["s_over_kd"]) - db(sw["gain"][label][DC_OMEGA]["s_over_kd"])
                   for w in TABLE3_OMEGAS} for label in sw["gain"]}
    affected = {label: {w: rel[label][w] > -AFFECT_DB for w in TABLE3_OMEGAS} for label in rel}
    verdict3 = RULES["table3_frequency_cases"](rel, TABLE3_OMEGAS, AFFECT_DB).verdict
    ev3 = {}
    for label in ("smc", "pdsmc", "smc_matched"):
        for w in TABLE3_OMEGAS:
            ev3[f"{label}_gain_rel_dc_at_{w:g}_db"] = rel[label][w]
    for label in ("smc", "pdsmc", "smc_matched"):
        for w in TABLE3_OMEGAS:
            ev3[f"{label}_abs_gain_s_over_kd_at_{w:g}_db"] = db(sw["gain"][label][w]["s_over_kd"])
    figs["table3"] = {"rel": rel, "affected": affected}

    def word(b):
        return "affected" if b else "not affected"

    rows = [(f"{w:g} rad/s", f"{word(pattern[w][0])} / {word(pattern[w][1])}",
             f"{num(rel['smc'][w], 3)} dB ({word(affected['smc'][w])})",
             f"{num(rel['pdsmc'][w], 3)} dB ({word(affected['pdsmc'][w])})",
             f"{num(rel['smc_matched'][w], 3)} dB ({word(affected['smc_matched'][w])})",
             f"{num(db(sw['gain']['smc'][w]['s_over_kd']), 4)} / {num(db(sw['gain']['pdsmc'][w]['s_over_kd']), 4)}")
            for w in TABLE3_OMEGAS]
    d300 = db(sw["gain"]["pdsmc"][300.0]["s_over_kd"]) - db(sw["gain"]["smc"][300.0]["s_over_kd"])
    note3 = (f"\"Affects\" = the gain of s/kd to psi at that frequency is within {AFFECT_DB:g} dB of its own DC gain "
             f"(measured at {DC_OMEGA:g} rad/s); the paper gives no amplitude, no set-up and no frequency for its "
             f"third case: the link held at 0, D = 100 sin(w t), eps_c = 1, and 1000 rad/s for \"above 550\". With the "
             f"paper's gains the pattern is Table 3's; with the matched SMC (eps_c = 2) both laws are the same filter "
             f"and the 300 rad/s case affects both. On an absolute scale the 300 rad/s disturbance moves the PD "
             f"surface s/kd more than SMC's ({d300:+.2f} dB): \"not affected\" is relative to a DC gain twice SMC's "
             f"(the wider layer); on the raw s it is the factor kd = 0.5 that makes it smaller.")
    c2 = Claim("table3_frequency_cases",
               "a 50 rad/s disturbance affects both sliding surfaces, 300 rad/s only SMC's, above 550 rad/s neither "
               "(Table 3, Figs. 9-11)", "50: both; 300: SMC only; >550: neither",
               verdict3, ev3, [repo(PAPER_DIR / "fig08_surface_bode.toml")],
               "both", note3,
               "rel. to DC at 50/300/1000 rad/s: SMC " + "/".join(num(rel["smc"][w], 2) for w in TABLE3_OMEGAS)
               + " dB, PDSMC " + "/".join(num(rel["pdsmc"][w], 2) for w in TABLE3_OMEGAS) + " dB, matched SMC "
               + "/".join(num(rel["smc_matched"][w], 2) for w in TABLE3_OMEGAS) + " dB",
               ("fig09_11_table3.png",), {k: format_gains(v) for k, v in gains.items()},
               evidence_table=[("case", "paper (SMC / PDSMC)", "SMC, gain rel. DC", "PDSMC", "SMC matched",
                                "abs. s/kd gain SMC / PDSMC, dB"), *rows])
    return c1, c2
