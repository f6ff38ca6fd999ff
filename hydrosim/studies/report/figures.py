"""The report's figures: one PNG per paper figure reproduced (Figs. 3-17 and Table 2's switching gain), drawn
with matplotlib (Agg, no display) from what the claims kept in ``figs``; the line styles of the laws.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from hydrosim.outputs.metrics import db
from hydrosim.studies.report.bode import eq48, eq49, eq50, eq51, eq52, first_order
from hydrosim.studies.report.claims import BODE_TOL_DB, CHATTER_WINDOW, SINE_WINDOW, TABLE3_OMEGAS
from hydrosim.studies.report.runs import Plan
from hydrosim.studies.report.signals import window

STYLE = {
    "smc": dict(color="tab:red", lw=1.6, ls="-", label="SMC (paper gains)"),
    "pdsmc": dict(color="tab:blue", lw=2.6, ls="-", alpha=0.75, label="PDSMC (paper gains)"),
    "smc_matched": dict(color="black", lw=1.2, ls="--", label="SMC, matched gains"),
    "smcspo": dict(color="tab:red", lw=1.6, ls="-", label="SMCSPO (paper gains)"),
    "pdsmcspo": dict(color="tab:blue", lw=2.6, ls="-", alpha=0.75, label="PDSMCSPO (paper gains)"),
    "smcspo_matched": dict(color="black", lw=1.2, ls="--", label="SMCSPO, matched gains"),
}
MARK = {"smc": dict(marker="o", ms=7, mfc="none", mec="tab:red", mew=1.6, ls="none"),
        "pdsmc": dict(marker="s", ms=5, mfc="tab:blue", mec="tab:blue", ls="none"),
        "smc_matched": dict(marker="x", ms=7, color="black", mew=1.4, ls="none")}
MARK["smcspo"], MARK["pdsmcspo"], MARK["smcspo_matched"] = MARK["smc"], MARK["pdsmc"], MARK["smc_matched"]


def _figure(nrows: int, ncols: int, size: tuple[float, float], title: str):
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, dpi=100, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False)
    fig.suptitle(title, fontsize=12, fontweight="bold")
    for ax in axes.flat:
        ax.grid(True, which="both", alpha=0.3)
    return fig, axes


def _save(fig, path: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    fig.savefig(str(path), format="png", metadata={"Software": None})


def _dense(lo: float, hi: float) -> np.ndarray:
    return np.logspace(np.log10(lo), np.log10(hi), 400)


def _fig03(path: Path, f: dict, omegas) -> None:
    pts, gains, b = f["points"], f["gains"], f["b"]
    fig, ax = _figure(2, 1, (9, 8.5), "Fig. 3: estimated over actual perturbation, psi_hat/psi (Eq. 48), "
                                      "measured as psi_hat/(D/J)")
    w = _dense(0.5, 200.0)
    top, bot = ax[0, 0], ax[1, 0]
    top.semilogx(w, [db(eq48(1j * x, 30.0)) for x in w], color="tab:red", lw=1.6, label="Eq. 48, lam = 30")
    top.semilogx(w, [db(eq48(1j * x, 50.0)) for x in w], color="tab:blue", lw=1.6, label="Eq. 48, lam = 50")
    from controllers.design import psi_hat_over_disturbance

    g = gains["table1_paper_design"]
    top.semilogx(w, [db(psi_hat_over_disturbance(1j * x, g.k1, g.k2, g.alpha3, g.eps0, b)) for x in w],
                 color="tab:gray", lw=1.4, ls=":", label=f"Eq. 47 gains on J = 303, B = 15,355 (b = B/J = {b:.1f})")
    marks = {"table1_paper_design": ("^", "tab:gray", 7, "measured, Table 1 plant, paper (Eq. 47) design, lam = 30"),
             "table1_plant_aware": ("D", "tab:green", 5, "measured, Table 1 plant, plant-aware design, lam = 30"),
             "unit_lam50": ("s", "tab:blue", 6, "measured, unit plant, lam = 50"),
             "unit_lam30": ("o", "tab:red", 10, "measured, unit plant, lam = 30")}
    for label, (m, c, ms, text) in marks.items():
        rows = pts[label]["points"]
        x = [r["omega"] for r in rows]
        style = dict(marker=m, color=c, mfc="none" if m == "o" else c, ms=ms, mew=1.5)
        top.semilogx(x, [r["measured_db"] for r in rows], ls="none", label=text, **style)
        bot.semilogx(x, [r["measured_db"] - r["analytic_db"] for r in rows], lw=0.8,
                     ls="-" if label.startswith("table1_paper") else "none", label=text.replace("measured, ", ""),
                     **style)
    top.set_ylabel("|psi_hat / (D/J)|  (dB)")
    top.set_xlabel("perturbation frequency omega (rad/s)")
    top.set_ylim(-70, 5)
    top.legend(fontsize=8, loc="lower left")
    top.set_title("Eq. 48 and the measured sine response (unit plant J = 1; Table 1's J = 303 kg m^2, "
                  "B = 15,355 N m s/rad)", fontsize=9)
    bot.axhspan(-BODE_TOL_DB, BODE_TOL_DB, color="tab:green", alpha=0.15, label=f"+-{BODE_TOL_DB} dB")
    bot.set_xlim(top.get_xlim())
    bot.set_ylabel("measured - Eq. 48  (dB)")
    bot.set_xlabel("perturbation frequency omega (rad/s)")
    bot.set_title("Deviation from Eq. 48: within the band where the theory applies; the paper design on the "
                  "Table 1 plant ignores B/J", fontsize=9)
    bot.legend(fontsize=8, loc="lower left")
    _save(fig, path)


def _fig04(path: Path, f: dict) -> None:
    G, lam, kp, kd = f["gain"], f["lam"], f["kp"], f["kd"]
    ws = sorted(G["smcspo"])
    w = _dense(min(ws) / 2, max(ws) * 2)
    fig, ax = _figure(1, 2, (13, 5.5), "Fig. 4: sliding surface over perturbation, s/psi (Eqs. 49-50), lam = 30")
    a, b = ax[0, 0], ax[0, 1]
    a.semilogx(w, [db(eq50(1j * x, lam)) for x in w], color="tab:red", lw=1.6, label="Eq. 50 (SMCSPO)")
    a.semilogx(w, [db(eq49(1j * x, lam, kp, kd)) for x in w], color="tab:blue", lw=1.6,
               label="Eq. 49 (PDSMCSPO) = kd * Eq. 50")
    b.semilogx(w, [db(eq50(1j * x, lam)) for x in w], color="tab:purple", lw=1.6, label="Eq. 50 = Eq. 49 / kd")
    for label in ("smcspo", "pdsmcspo", "smcspo_matched"):
        a.semilogx(ws, [db(G[label][x]["s"]) for x in ws], **MARK[label], label=f"measured, {STYLE[label]['label']}")
        b.semilogx(ws, [db(G[label][x]["s_over_kd"]) for x in ws], **MARK[label],
                   label=f"measured, {STYLE[label]['label']}")
    a.set_title("raw surface s (the paper's Fig. 4)", fontsize=10)
    b.set_title("common scale s/kd: the two laws coincide", fontsize=10)
    for x in (a, b):
        x.set_xlabel("perturbation frequency omega (rad/s)")
        x.legend(fontsize=8, loc="lower center")
    a.set_ylabel("|s / psi|  (dB re 1 s)")
    b.set_ylabel("|(s/kd) / psi|  (dB re 1 s)")
    _save(fig, path)


def _fig05(path: Path, f: dict) -> None:
    G, lam, kp, kd = f["gain"], f["lam"], f["kp"], f["kd"]
    ws = sorted(G["smcspo"])
    w = _dense(min(ws) / 2, max(ws) * 2)
    fig, ax = _figure(2, 1, (9, 8), "Fig. 5: output error over perturbation, e/psi (Eqs. 51-52), lam = 30")
    top, bot = ax[0, 0], ax[1, 0]
    top.semilogx(w, [db(eq52(1j * x, lam)) for x in w], color="tab:red", lw=1.6, label="Eq. 52 (SMCSPO)")
    top.semilogx(w, [db(eq51(1j * x, lam, kp, kd)) for x in w], color="tab:blue", lw=2.4, ls=(0, (4, 4)),
                 label="Eq. 51 corrected, kd (p+lam)^5 (PDSMCSPO)")
    for label in ("smcspo", "pdsmcspo", "smcspo_matched"):
        top.semilogx(ws, [db(G[label][x]["error"]) for x in ws], **MARK[label],
                     label=f"measured, {STYLE[label]['label']}")
        an = [db(eq51(1j * x, lam, kp, kd) if label == "pdsmcspo" else eq52(1j * x, lam)) for x in ws]
        bot.semilogx(ws, [db(G[label][x]["error"]) - y for x, y in zip(ws, an, strict=True)], **MARK[label],
                     label=STYLE[label]["label"])
    bot.set_xlim(top.get_xlim())
    top.set_ylabel("|e / psi|  (dB re 1 s^2)")
    top.set_xlabel("perturbation frequency omega (rad/s)")
    top.legend(fontsize=8, loc="lower center")
    top.set_title("unit plant, inside both layers: the two laws have the same e/psi", fontsize=10)
    bot.axhspan(-BODE_TOL_DB, BODE_TOL_DB, color="tab:green", alpha=0.15, label=f"+-{BODE_TOL_DB} dB")
    bot.set_ylim(-1.0, 1.0)
    bot.set_ylabel("measured - analytic  (dB)")
    bot.set_xlabel("perturbation frequency omega (rad/s)")
    bot.legend(fontsize=8)
    _save(fig, path)


def _draw_order(labels):
    """The PD law first (thick, light), then the conventional law, then the matched one (dashed) on top:
    all three stay visible where they coincide."""
    return sorted(labels, key=lambda k: (0 if k.startswith("pd") else 2 if k.endswith("_matched") else 1))


def _plot_runs(ax, res: Mapping, joint: str, signal: str, scale: float = 1.0, t0: float = 0.0,
               t1: float | None = None, labels=None) -> None:
    for label in _draw_order(labels or res):
        tr = res[label].trace
        m = window(tr.t, t0, t1)
        ax.plot(tr.t[m], scale * tr.col(joint, signal)[m], **STYLE[label])


def _fig06_07(path: Path, f: dict, tv: dict) -> None:
    fig, ax = _figure(3, 2, (13, 11), "Figs. 6-7: SMC vs PDSMC (Table 2), unit step, D = 500, Ts = 1 ms")
    for col, layer in enumerate((False, True)):
        res = f[(layer, 1e-3)]
        name = "boundary layer eps_c = 1 (both laws)" if layer else "sign switching (eps_c = 0, Table 2)"
        a, b, c = ax[0, col], ax[1, col], ax[2, col]
        _plot_runs(a, res, "link", "q", t1=1.0)
        a.plot(res["smc"].trace.t, res["smc"].trace.col("link", "ref"), color="tab:gray", lw=0.8, ls=":",
               label="reference")
        a.set_xlim(0, 1.0)
        a.set_title(f"Fig. 6, output: {name}", fontsize=10)
        a.set_ylabel("q (rad)")
        _plot_runs(b, res, "link", "s_over_kd", t1=1.0)
        b.set_xlim(0, 1.0)
        b.set_title("Fig. 7, sliding surface on the common scale s/kd", fontsize=10)
        b.set_ylabel("s/kd (rad/s)")
        _plot_runs(c, res, "link", "u", t0=1.0, t1=1.05)
        v = tv[(layer, 1e-3)]
        c.set_title(f"torque u, 1.00-1.05 s\nTV(u) over {CHATTER_WINDOW[0]:g}-{CHATTER_WINDOW[1]:g} s: SMC "
                    f"{v['smc']:.3g}, PDSMC {v['pdsmc']:.3g}, matched {v['smc_matched']:.3g} N m/s", fontsize=9)
        c.set_ylabel("u (N m)")
        c.set_ylim(-700, 700)
        for x in (a, b, c):
            x.set_xlabel("t (s)")
            x.legend(fontsize=8, loc="best")
    _save(fig, path)


def _fig_switching(path: Path, f: dict) -> None:
    s, kd, d = f["samples"], f["kd"], f["d"]
    fig, ax = _figure(1, 2, (13, 5), f"Eq. 30 / Table 2: the smallest switching gain that holds the step against "
                                     f"D = {d:g}")
    a, b = ax[0, 0], ax[0, 1]
    for law, key, name in (("smc", "smc", "SMC, K"), ("pdsmc", "pdsmc", "PDSMC, K'")):
        k = np.array([x[0] for x in s[law]])
        e = np.array([x[1] for x in s[law]])
        order = np.argsort(k)
        a.semilogy(k[order], e[order], **MARK[key], label=name)
        b.semilogy(k[order] / (kd if law == "pdsmc" else 1.0), e[order], **MARK[key],
                   label="PDSMC, K'/kd" if law == "pdsmc" else name)
    for x in (a, b):
        x.axhline(f["band"], color="tab:green", lw=1, ls="--", label=f"hold band |e| <= {f['band']:g} rad")
        x.set_ylabel("max |e| over the last 0.5 s (rad)")
        x.legend(fontsize=8)
    a.axvline(d, color="tab:red", lw=0.8, ls=":")
    a.axvline(kd * d, color="tab:blue", lw=0.8, ls=":")
    a.set_xlabel("switching gain as printed, K or K' (rad/s^2); dotted: Eq. 30's |psi| and kd |psi|")
    b.axvline(d, color="black", lw=0.8, ls=":")
    b.set_xlabel("effective switching acceleration K (SMC) or K'/kd (PDSMC) (rad/s^2)")
    a.set_title("on the printed gains", fontsize=10)
    b.set_title("on the common scale: the same threshold", fontsize=10)
    _save(fig, path)


def _fig08(path: Path, f: dict) -> None:
    G, an = f["gain"], f["analytic"]
    ws = sorted(G["smc"])
    w = _dense(min(ws) / 2, max(ws) * 2)
    fig, ax = _figure(1, 2, (13, 5.5), "Fig. 8: sliding surface over perturbation inside the layer, eps_c = 1 (Eq. 32)")
    a, b = ax[0, 0], ax[0, 1]
    for label in _draw_order(("smc", "pdsmc", "smc_matched")):
        kd, pole = an[label]
        st = dict(STYLE[label])
        st["label"] = f"{'kd' if kd != 1 else '1'}/(p + {pole:g}), {STYLE[label]['label']}"
        a.semilogx(w, [db(first_order(1j * x, kd, pole)) for x in w], **st)
        st2 = dict(st)
        st2["label"] = f"1/(p + {pole:g}), {STYLE[label]['label']}"
        b.semilogx(w, [db(first_order(1j * x, 1.0, pole)) for x in w], **st2)
    for label in ("smc", "pdsmc", "smc_matched"):
        text = f"measured, {STYLE[label]['label']}"
        a.semilogx(ws, [db(G[label][x]["s"]) for x in ws], **MARK[label], label=text)
        b.semilogx(ws, [db(G[label][x]["s_over_kd"]) for x in ws], **MARK[label], label=text)
    for x in (a, b):
        for pole, c in ((an["smc"][1], "tab:red"), (an["pdsmc"][1], "tab:blue")):
            x.axvline(pole, color=c, lw=0.8, ls=":")
        x.set_xlabel(f"perturbation frequency omega (rad/s); dotted: {an['pdsmc'][1]:g} and {an['smc'][1]:g} rad/s")
        x.legend(fontsize=8, loc="lower left")
    a.set_ylabel("|s / psi|  (dB re 1 s)")
    b.set_ylabel("|(s/kd) / psi|  (dB re 1 s)")
    a.set_title("raw s (the paper's Fig. 8); markers: measured", fontsize=10)
    b.set_title("common scale s/kd: lower break = larger low-frequency gain", fontsize=10)
    _save(fig, path)


def _fig09_11(path: Path, f: dict, t3: dict) -> None:
    fig, ax = _figure(2, 3, (15, 8), "Figs. 9-11 / Table 3: sliding surface under D = 100 sin(omega t), eps_c = 1")
    for col, omega in enumerate(TABLE3_OMEGAS):
        period = 2 * math.pi / omega
        for row, sig in enumerate(("s", "s_over_kd")):
            x = ax[row, col]
            for label in _draw_order(("smc", "pdsmc", "smc_matched")):
                tr = f["traces"][label][omega]
                m = window(tr.t, tr.t[-1] - 3 * period)
                x.plot((tr.t[m] - tr.t[m][0]) * 1e3, tr.col("link", sig)[m], **STYLE[label])
            x.set_xlabel("t (ms, last three periods)")
            x.set_ylabel("s (rad/s, raw)" if sig == "s" else "s/kd (rad/s)")
            x.legend(fontsize=7, loc="upper right")
        rel = t3["rel"]
        ax[0, col].set_title(f"Fig. {9 + col}: omega = {omega:g} rad/s, raw s", fontsize=10)
        ax[1, col].set_title(f"s/kd; gain re DC: SMC {rel['smc'][omega]:.1f}, PDSMC {rel['pdsmc'][omega]:.1f}, "
                             f"matched {rel['smc_matched'][omega]:.1f} dB", fontsize=9)
    _save(fig, path)


def _fig12(path: Path, res: Mapping) -> None:
    fig, ax = _figure(2, 1, (9, 8), "Fig. 12: unit step, SMCSPO vs PDSMCSPO (Table 4, lam = 30), unit plant")
    a, b = ax[0, 0], ax[1, 0]
    _plot_runs(a, res, "link", "q")
    a.plot(res["smcspo"].trace.t, res["smcspo"].trace.col("link", "ref"), color="tab:gray", lw=0.8, ls=":",
           label="reference")
    a.axhspan(0.98, 1.02, color="tab:green", alpha=0.12, label="2 % band")
    a.set_ylabel("q (rad)")
    a.set_title("output", fontsize=10)
    _plot_runs(b, res, "link", "u")
    b.set_ylabel("u (N m)")
    b.set_title("torque: the PD column switches with K'/kd = 60 outside the layer, SMCSPO with 30", fontsize=10)
    for x in (a, b):
        x.set_xlabel("t (s)")
        x.legend(fontsize=8)
    _save(fig, path)


def _fig13(path: Path, res: Mapping) -> None:
    fig, ax = _figure(2, 1, (9, 8), "Fig. 13: sliding surface, unit step (Table 4, lam = 30), unit plant")
    a, b = ax[0, 0], ax[1, 0]
    _plot_runs(a, res, "link", "s", t1=1.0)
    a.set_ylabel("s (rad/s, raw)")
    s0 = {k: res[k].trace.col("link", "s")[0] for k in ("pdsmcspo", "smcspo")}
    a.set_title(f"raw s (the paper's Fig. 13): the PD surface starts at kp e(0) = {s0['pdsmcspo']:g}, SMCSPO's at "
                f"c e(0) = {s0['smcspo']:g}", fontsize=10)
    _plot_runs(b, res, "link", "s_over_kd", t1=1.0)
    b.set_ylabel("s/kd (rad/s)")
    b.set_title("common scale s/kd: both start at -30", fontsize=10)
    for x in (a, b):
        x.set_xlabel("t (s)")
        x.legend(fontsize=8)
    _save(fig, path)


def _fig14(path: Path, res: Mapping) -> None:
    fig, ax = _figure(2, 1, (10, 8), "Fig. 14: tracking error, 1 rad/s unit sine, D = 100 + 10 sin 2t + 10 cos 5t "
                                      "(lam = 30, unit plant)")
    a, b = ax[0, 0], ax[1, 0]
    _plot_runs(a, res, "link", "error")
    a.axvspan(SINE_WINDOW, res["smcspo"].trace.t[-1], color="tab:green", alpha=0.08, label="judged window")
    a.set_title("whole run: the start-up transient (D = 100 steps in at t = 0)", fontsize=10)
    _plot_runs(b, res, "link", "error", t0=SINE_WINDOW)
    b.set_title(f"window t >= {SINE_WINDOW:g} s: inside the layers the two laws coincide", fontsize=10)
    for x in (a, b):
        x.set_xlabel("t (s)")
        x.set_ylabel("e = q - q_ref (rad)")
        x.legend(fontsize=8)
    _save(fig, path)


def _fig15(path: Path, res: Mapping) -> None:
    fig, ax = _figure(2, 1, (10, 8), "Fig. 15: sliding surface under perturbation, sine tracking "
                                      "(lam = 30, unit plant)")
    a, b = ax[0, 0], ax[1, 0]
    _plot_runs(a, res, "link", "s", t0=SINE_WINDOW)
    a.set_ylabel("s (rad/s, raw)")
    a.set_title("raw s (the paper's Fig. 15): the PD surface is kd = 0.5 times SMCSPO's", fontsize=10)
    _plot_runs(b, res, "link", "s_over_kd", t0=SINE_WINDOW)
    b.set_ylabel("s/kd (rad/s)")
    b.set_title("common scale s/kd: the same", fontsize=10)
    for x in (a, b):
        x.set_xlabel("t (s)")
        x.legend(fontsize=8)
    _save(fig, path)


def _fig16_17(path: Path, hyd: Mapping, unit: Mapping) -> None:
    fig, ax = _figure(2, 2, (14, 9), "Figs. 16-17: tracking error at lam = 20 and lam = 30")
    for col, lam in enumerate((20, 30)):
        a = ax[0, col]
        _plot_runs(a, hyd[lam], "elbow", "error", scale=1e3)
        a.set_title(f"Fig. {16 + col} analogue: hydraulic elbow (servo valve, Table 1 nominal), lam = {lam}",
                    fontsize=10)
        a.set_ylabel("e (mrad)")
        b = ax[1, col]
        _plot_runs(b, unit[lam], "link", "error", t0=SINE_WINDOW)
        b.set_title(f"unit plant sine (Fig. 14 set-up), lam = {lam}, t >= {SINE_WINDOW:g} s", fontsize=10)
        b.set_ylabel("e (rad)")
        a.axvspan(SINE_WINDOW, hyd[lam]["smcspo"].trace.t[-1], color="tab:green", alpha=0.08, label="judged window")
        for x in (a, b):
            x.set_xlabel("t (s)")
            x.legend(fontsize=8, loc="upper right")
    for row in range(2):
        lo = min(x.get_ylim()[0] for x in ax[row])
        hi = max(x.get_ylim()[1] for x in ax[row])
        for x in ax[row]:
            x.set_ylim(lo, hi)
    _save(fig, path)


def write_report_figures(out: Path, figs: dict, plan: Plan) -> None:
    _fig03(out / "fig03_spo_bode.png", figs["spo"], plan.spo_omegas)
    _fig04(out / "fig04_surface_bode.png", figs["spo_laws_bode"])
    _fig05(out / "fig05_error_bode.png", figs["spo_laws_bode"])
    _fig06_07(out / "fig06_07_chattering.png", figs["chattering"], figs["chattering_tv"])
    _fig_switching(out / "table2_switching_gain.png", figs["switching_gain"])
    _fig08(out / "fig08_break_frequency.png", figs["surface_bode"])
    _fig09_11(out / "fig09_11_table3.png", figs["surface_bode"], figs["table3"])
    _fig12(out / "fig12_step.png", figs["step"])
    _fig13(out / "fig13_surface.png", figs["step"])
    _fig14(out / "fig14_sine_error.png", figs["sine"][30])
    _fig15(out / "fig15_sine_surface.png", figs["sine"][30])
    _fig16_17(out / "fig16_17_hydraulic_error.png", figs["hydraulic"], figs["sine"])
