"""``report.md``: the summary table, how claims are judged, the unit conventions, then a section per claim
(figures, scenarios, gains, note, evidence tables); with the markdown table helper.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from hydrosim.studies.report.claims import (
    AFFECT_DB,
    BODE_TOL_DB,
    CHATTER_FLOOR,
    CHATTER_WINDOW,
    DC_OMEGA,
    HOLD_BAND,
    MARGIN,
    MARGIN_DB,
    SINE_WINDOW,
    SURFACE_BAND,
    TABLE3_OMEGAS,
    Claim,
    finite_evidence,
)
from hydrosim.studies.report.runs import Plan

UNITS = "\n".join((
    "| scenario | unit convention |",
    "|---|---|",
    "| `table2_step`, `table2_step_layer`, `fig08_surface_bode` | the paper's simulation section: unit plant "
    "(mass-damper, J = 1 kg m^2, B = 0), so D in N m is psi in rad/s^2; full-state SMC / PDSMC |",
    "| `fig03_spo_bode`, `fig04_05_spo_bode`, `table4_step`, `fig14_sine`, `fig14_sine_lam20` | unit plant "
    "(J = 1 kg m^2, B = 0), the laws' nominal plant the same |",
    "| `fig03_spo_bode_table1` | mass-damper with Table 1's J = 303 kg m^2, B = 15,355 N m s/rad (nominal the "
    "same), D = J a(t) |",
    "| `fig16_hydraulic_sine_lam20`, `fig17_hydraulic_sine_lam30` | the experiment's analogue: the arm's hydraulic "
    "elbow (servo valve, gravity, the boom moving), physical units; the laws' nominal plant is Table 1 (J = 303, "
    "B = 15,355), plant-aware observer |",
)) + "\n"


def _rules(plan: Plan) -> str:
    return f"""\
- **Two gain sets.** Every PD-versus-conventional comparison runs three laws: the conventional law with the
  paper's gains, the PD law with the paper's gains, and the conventional law with the *matched* gains of the PD
  design, SMC(K'/kd, kp/kd, eps_c/kd) (`hydrosim.studies.compare.compare_scenarios(..., matched=True)`, label
  `*_matched`), which gives exactly the PD law's torques. A claim that holds with the paper's gains but not
  against the matched law is `holds_only_unmatched`: the PD law's advantage is then a different effective
  gain (switching gain, boundary layer width, peak torque), which the note names. `holds` needs both;
  `does_not_hold` means it fails with the paper's gains already; `not_testable` that the testbed cannot
  measure it.
- **Common scale.** Laws are compared on the output error e (rad), the torque u (N m: its total variation
  per second and its peak) and the surface divided by kd, `s_over_kd` (rad/s), never on the raw s alone (the PD
  surface s = kd e' + kp e is kd times an SMC surface). Raw s is reported beside it.
- **"Smaller", "faster", "less".** A < B means A < (1 - {MARGIN:g}) B, a {MARGIN:.0%} margin; on a gain in dB, lower
  by more than {-MARGIN_DB:.3f} dB ({MARGIN:.0%} in amplitude) at every measured frequency. Otherwise the two
  count as equal.
- **Chattering** (Figs. 6-7): the total variation of u per second and the switching rate of the switching
  term a_sw (sign changes per second) in the window {CHATTER_WINDOW[0]:g}-{CHATTER_WINDOW[1]:g} s, which excludes
  the reaching phase and the surface's transient. Measured with sign switching (eps_c = 0, Table 2) and with
  the paper's boundary layer (eps_c = 1, Table 4's value, for both laws), at control periods 1e-3 and 1e-4 s.
  PDSMC "chatters less" in a setting when its TV(u) is smaller by the margin, both floored at {CHATTER_FLOOR:g} of
  the peak torque (below the floor neither chatters; the map's rule); the paper gives neither eps_c nor the
  period, so the claim holds if it holds in one of the four settings.
- **Switching gain** (Eq. 30): bisection ({plan.bisect_iterations} steps) for the smallest K (SMC) and K' (PDSMC)
  that hold Table 2's step against D = 500 (|e| <= {HOLD_BAND:g} rad over the last 0.5 s), compared as printed
  (K' vs K) and on the common scale (K'/kd vs K, the matched SMC's K).
- **Frequency responses.** Each point is a run with a sine disturbance D = A sin(omega t): after a settling
  time the signal and psi = D/J are fitted with sin, cos and a constant over whole periods ({plan.min_periods} or more,
  at least {plan.min_fit_s:g} s), and their complex ratio is the gain. Control period 1e-3 s and physics step
  1e-3 s below 10 rad/s, physics 1e-4 s from 10 rad/s, both 1e-4 s from 100 rad/s. A measured point agrees with its
  analytic transfer function within {BODE_TOL_DB} dB where the theory applies (inside the boundary layers, B/J
  accounted for); where it does not, the gap is shown with its cause. Break frequencies come from a first-order
  low-pass fitted through the measured points.
- **Table 3.** A disturbance frequency "affects" a surface when the gain of s/kd to psi there is within
  {AFFECT_DB:g} dB of its own DC gain (measured at {DC_OMEGA:g} rad/s), i.e. below its break frequency; the cases are
  {", ".join(f"{w:g}" for w in TABLE3_OMEGAS)} rad/s. The claim holds when the pattern is Table 3's.
- **Step** (Fig. 12): the 2 % settling time of the output (inside the band to the end). **Surface** (Fig. 13):
  the time after which |s/kd| stays within {SURFACE_BAND:.0%} of |s/kd(0)|; the verdict is on this reaching time,
  the "starts near half" part is reported on raw s and on s/kd.
- **Tracking** (Figs. 14, 16, 17): the RMS of e from t = {SINE_WINDOW:g} s to the end (the window excludes the
  start-up transient: D = 100 steps in at t = 0 on the unit plant), the whole run reported too. A
  PD-better claim must hold in both figures' scenarios (Fig. 14 unit plant, Fig. 16 hydraulic elbow); the lam
  claim for both laws in both the hydraulic elbow and the unit-plant sine.
- Every number comes from a run through the testbed (scenario file -> `Scenario.replace` -> `run_scenario`
  -> trace); the verdicts are computed from them by one rule per claim (`hydrosim/studies/report/rules.py`), the
  same function for the single-point verdict and every cell of the claim's map; a number that is not finite
  (a run that did not settle, a fit without a solution) makes a verdict `not_testable`; runs are deterministic."""


def _margin(x) -> str:
    return "-" if not isinstance(x, int | float) else f"{x:.4g}"


def _md_table(rows: Sequence[Sequence[str]]) -> str:
    head, *body = rows
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in body]
    return "\n".join(lines)


def claims_markdown(claims: Mapping[str, Claim], plan: Plan, wall: float, runs: int, sim_s: float,
              audit: Mapping | None = None) -> str:
    mode = "quick" if plan.quick else "full"
    cmd = "hydrosim report --quick" if plan.quick else "hydrosim report --out docs/report --force"
    out = [f"# The paper's claims, tested in hydrosim ({mode} report)", "",
           "*PDSMCSPO* (sliding mode control with a PD sliding surface and a sliding perturbation observer) against "
           "SMCSPO, SMC and PDSMC: each claim of the paper run through the testbed and judged by the rules below. "
           f"Regenerate with `{cmd}` (or `python -c \"from hydrosim.studies.report import generate; "
           f"generate('docs/report')\"`); scenarios in `scenarios/paper/`, the corrected laws of "
           "`docs/paper.md` in `controllers/`.", "", "## Summary", ""]
    rows = [("claim", "the paper says", "verdict", "key numbers")]
    for cid, c in claims.items():
        rows.append((f"[`{cid}`](#{cid})", c.paper, f"**{c.verdict}**", c.key))
    out += [_md_table(rows), "",
            "Verdicts: `holds`; `holds_only_unmatched` (holds with the paper's gains, not against the matched "
            "conventional law); `does_not_hold`; `not_testable`.", ""]
    if audit is not None:
        from hydrosim.studies.report import audit_md

        maps = {cid: c["map"] for cid, c in audit["claims"].items()}
        out += [audit_md.maps_summary(maps, audit["claims"], audit["equal_effort"]), "",
                audit_md.figures_section(audit["claims"], maps, audit["stress_search"], audit["fig16_regimes"]), "",
                audit_md.assumptions_section(), ""]
    out += ["## How claims are judged", "", _rules(plan), "", "## Unit conventions", "", UNITS]
    for cid, c in claims.items():
        out += [f"## {cid}", "", f"<a id=\"{cid}\"></a>", "", f"**Claim:** {c.statement}", "",
                f"**Verdict: `{c.verdict}`** (gains: {c.gains})", ""]
        if audit is not None:
            mp = audit["claims"][cid]["map"]
            out += [f"**Over the grid:** {mp['headline']}", "",
                    f"**Where it holds:** {mp.get('holds_region', '-')}; **margin at the headline point:** "
                    f"{_margin(mp.get('margin_at_headline'))} ({mp.get('margin_unit', '')})", ""]
        for fig in c.figures:
            out += [f"![{fig}]({fig})", ""]
        out += ["**Scenarios:** " + ", ".join(f"`{s}`" for s in c.scenarios), "", "**Gains used:**", ""]
        out += [_md_table([("run", "gains"), *((k, v) for k, v in c.gains_used.items())]), ""]
        out += [c.note, ""]
        if c.evidence_table:
            out += [_md_table(c.evidence_table), ""]
        ev = finite_evidence(c.evidence)
        out += ["<details><summary>evidence (claims.json)</summary>", "",
                _md_table([("name", "value"), *((k, f"{v:.6g}") for k, v in ev.items())]), "", "</details>", ""]
    if audit is not None:
        from hydrosim.studies.report import audit_md, effort, mechanisms, regimes

        out += [audit_md.printed_section(audit["printed_forms"]), "", "![printed_forms.png](printed_forms.png)", "",
                audit_md.stress_section(audit["stress_search"]), "", "![stress_search.png](stress_search.png)", "",
                regimes.section(audit["fig16_regimes"], _md_table), "",
                effort.section(audit["equal_effort"], _md_table), "",
                mechanisms.section(audit["mechanisms"], _md_table), ""]
    out += ["## Files", "",
            "`claims.json` (the verdicts and their numbers), `bode_points.json` (every measured frequency-response "
            "point beside its analytic value), the figures above, and `recordings/` (one Rerun recording per "
            "scenario, the runs overlaid under their labels: `hydrosim view <file>.rrd`; not committed).", "",
            f"Generated in {wall:.0f} s wall time ({runs} runs of the single-point claims, {sim_s:.0f} s "
            "simulated" + (f"; {audit['meta']['map_points']} verdict-map points, each three laws or a bisection"
                           if audit is not None else "") + f"), {mode} settings."]
    return "\n".join(out) + "\n"
