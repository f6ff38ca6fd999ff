"""The mechanisms behind the verdicts, computed: the sampled boundary layer's stability bound and its dependence on a
computational delay (checked against runs), the printed equations' effects as a rate or a pole, and Table 3 at one
control period per row.

**The sampled layer.** Inside its boundary layer SMC on a unit mass (J = 1, B = 0, constant reference) is the
linear law u = -g s - c x' with s = x' + c x and g = K/eps_c (PDSMC the same with g = K'/eps_c, c = kp/kd: the PD
layer eps_c/kd and gain K'/kd). Sampled at Ts with the torque held, the loop is a linear map of (x, x') and the
commands still waiting out a delay of d samples (:func:`loop_matrix`); the layer is stable while its spectral
radius is below 1, and above the critical g (:func:`critical_gain`) the torque chatters whatever the sign-change
count says. Closed forms for d = 0: with an exact zero-order hold Ts (g + c) = 2 (:func:`zoh_bound`); with
MuJoCo's semi-implicit Euler step (x' first, then x with the new x'; ``implicitfast`` is the same on a plant with no
velocity-dependent force), Ts g = 2 (2 - c Ts)/(2 + c Ts) (:func:`semi_implicit_bound`). A delay lowers the
critical g (roughly halves it at d = 1), so the layer widths where SMC chatters and PDSMC does not (the band
K'/g* < eps_c < K/g* at each Ts) move with the delay; :func:`delay_group` runs the chattering measure at 0.9 and
1.1 times each law's critical eps_c for d = 0..3 and :func:`judge_delay` checks the prediction.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from hydrosim.studies.report.claims import CHATTER_WINDOW
from hydrosim.studies.report.maps import Group, both_laws

CHATTER_TV = 100.0
"""N m/s: the torque's total variation per second after the transient above which a run chatters (a stable layer
settles to ~0; an unstable one has a limit cycle of amplitude ~K, TV ~ 1e5-1e6 N m/s)."""
TABLE2 = {"K": 550.0, "Kprime": 275.0, "c": 16.0, "kd": 0.5}
DELAYS = (0, 1, 2, 3)
FACTORS = (0.9, 1.1)
"""The delay check's layers: these factors times each law's critical eps_c."""
BAND_TS = (1e-3, 5e-4, 1e-4)


def zoh_bound(ts: float, c: float) -> float:
    """The critical g = K/eps_c of the sampled layer with an exact zero-order hold, no delay: Ts (g + c) = 2."""
    return 2.0 / ts - c


def semi_implicit_bound(ts: float, c: float) -> float:
    """The critical g with MuJoCo's semi-implicit Euler (one step per control period), no delay:
    Ts g = 2 (2 - c Ts)/(2 + c Ts)."""
    return 2.0 * (2.0 - c * ts) / ((2.0 + c * ts) * ts)


def loop_matrix(g: float, c: float, ts: float, delay: int = 0, integrator: str = "semi_implicit") -> np.ndarray:
    """The sampled layer loop's map of z = (x, x', u_{k-1}, ..., u_{k-d}) over one period: u_k = -g c x - (g + c) x',
    the torque applied at k is u_{k-d}; ``integrator``: "semi_implicit" (x'+ = x' + Ts a, x+ = x + Ts x'+) or "zoh"
    (x+ = x + Ts x' + Ts^2 a/2)."""
    n = 2 + delay
    eye = np.eye(n)
    u = np.zeros(n)
    u[0], u[1] = -g * c, -(g + c)
    a = u if delay == 0 else eye[1 + delay]
    m = np.zeros((n, n))
    m[1] = eye[1] + ts * a
    m[0] = eye[0] + (ts * m[1] if integrator == "semi_implicit" else ts * eye[1] + 0.5 * ts * ts * a)
    if delay:
        m[2] = u
        for i in range(3, n):
            m[i] = eye[i - 1]
    return m


def spectral_radius(m: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(m))))


def critical_gain(c: float, ts: float, delay: int = 0, integrator: str = "semi_implicit") -> float:
    """The smallest g = K/eps_c at which the sampled layer loop's spectral radius exceeds 1 (scan, then bisection
    to 1e-9 relative)."""
    def unstable(g):
        return spectral_radius(loop_matrix(g, c, ts, delay, integrator)) > 1.0 + 1e-12

    top = 4.0 / ts
    grid = np.linspace(top / 4000.0, top, 4000)
    hi = next((float(g) for g in grid if unstable(g)), math.nan)
    if not math.isfinite(hi):
        return math.nan
    lo = hi - (grid[1] - grid[0])
    while hi - lo > 1e-9 * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if unstable(mid) else (mid, hi)
    return hi


def critical_layers(ts: float, delay: int) -> dict[str, float]:
    """Each law's critical eps_c on Table 2 (SMC: K/g*, PDSMC: K'/g*, the same c = kp/kd = 16)."""
    g = critical_gain(TABLE2["c"], ts, delay)
    return {"g": g, "smc": TABLE2["K"] / g, "pdsmc": TABLE2["Kprime"] / g}


def delay_group(quick: bool) -> Group:
    """The chattering measure on Table 2's step (D = 500, Ts = 1 ms) at 0.9 and 1.1 times each law's predicted
    critical eps_c, for every computational delay in :data:`DELAYS`."""
    delays = DELAYS if not quick else (0, 1)
    pts = []
    for d in delays:
        crit = critical_layers(1e-3, d)
        for law in ("smc", "pdsmc") if not quick else ("smc",):
            for f in FACTORS:
                pts.append(f"{d}|{law}|{f:g}|{round(float(f * crit[law]), 6)!r}")
    return Group("delay_check", "table2_step", "link", "pdsmc", "chatter", {"case": tuple(pts)},
                 lambda p: {**both_laws("link", "pdsmc", "eps_c", float(p["case"].split("|")[3])),
                            "joints.link.control_dt": 1e-3, "physics_dt": 1e-3,
                            "joints.link.computation_delay": int(p["case"].split("|")[0])})


def judge_delay(results: Sequence[tuple[dict, dict]]) -> list[dict]:
    """Per run: the delay, the law whose critical eps_c it brackets, the factor, both laws' TV(u) after the
    transient, whether each chatters (TV > CHATTER_TV) and whether that is what the bound predicts."""
    rows = []
    for p, r in results:
        d, law, f, eps = p["case"].split("|")
        d, f, eps = int(d), float(f), float(eps)
        crit = critical_layers(1e-3, d)
        m = r.get("metrics")
        row = {"delay": d, "law": law, "factor": f, "eps_c": eps, "critical_smc": crit["smc"],
               "critical_pdsmc": crit["pdsmc"], "error": r.get("error")}
        if m is not None:
            for lab in ("smc", "pdsmc"):
                tv = m[f"{lab}.after.tv"]
                row[f"{lab}_tv"] = tv
                row[f"{lab}_chatters"] = bool(tv > CHATTER_TV)
                row[f"{lab}_predicted"] = bool(eps < crit[lab])
            row["agrees"] = all(row[f"{lab}_chatters"] == row[f"{lab}_predicted"] for lab in ("smc", "pdsmc"))
        rows.append(row)
    return rows


def band_rows() -> list[dict]:
    """The band of eps_c where SMC's layer chatters and PDSMC's does not (K'/g* < eps_c < K/g*), per Ts and d."""
    out = []
    for ts in BAND_TS:
        for d in DELAYS:
            crit = critical_layers(ts, d)
            out.append({"Ts": ts, "delay": d, "g_critical": crit["g"], "eps_c_from": crit["pdsmc"],
                        "eps_c_to": crit["smc"], "zoh_g": zoh_bound(ts, TABLE2["c"]) if d == 0 else None,
                        "semi_implicit_g": semi_implicit_bound(ts, TABLE2["c"]) if d == 0 else None})
    return out


def map_agreement(cells: Sequence[Mapping]) -> dict:
    """The chattering map (no delay; criterion tv, window after, inside the domain) against the band. Inside the
    band (K'/g* < eps_c < K/g* at the cell's Ts) only SMC's layer is unstable: predicted ``holds_only_unmatched``
    (the matched SMC is PDSMC); above it both layers are stable: predicted ``does_not_hold`` (below the floor
    neither chatters, or the same torques). Below it (and at eps_c = 0, sign switching) both chatter, and the verdict
    is that of two limit cycles, which the bound does not predict: those cells are counted apart."""
    n = agree = 0
    wrong, below = [], {}
    for c in cells:
        p = c["point"]
        if p.get("criterion") != "tv" or p.get("window") != "after" or c["verdict"] in ("outside_domain", "failed"):
            continue
        crit = critical_layers(float(p["Ts"]), 0)
        if p["eps_c"] <= crit["pdsmc"]:
            below[c["verdict"]] = below.get(c["verdict"], 0) + 1
            continue
        predicted = "holds_only_unmatched" if p["eps_c"] < crit["smc"] else "does_not_hold"
        n += 1
        if predicted == c["verdict"]:
            agree += 1
        else:
            wrong.append({"point": p, "verdict": c["verdict"], "predicted": predicted})
    return {"cells": n, "agree": agree, "disagree": wrong, "below_band": below}


def printed_mechanisms(printed_rows: Sequence[Mapping]) -> dict:
    """The printed forms' effects as a rate or a pole: Eq. 11's error drift (rad/s, fitted over the window), and
    Eq. 47's observer poles (unit plant, and the Table 1 plant with the paper's design)."""
    from controllers.design import SMCSPOGains, observer_polynomial

    out: dict = {"drift": {}, "poles": {}}
    for r in printed_rows:
        m = r.get("metrics") or {}
        case = r["point"]["case"]
        if "smcspo.drift" in m:
            out["drift"][case] = {lab: m.get(f"{lab}.drift") for lab in ("smcspo", "pdsmcspo")}
            out["drift"][case]["rms_after"] = m.get("smcspo.after.rms_e")
    for name, J, B in (("unit", 1.0, 0.0), ("table1", 303.0, 15355.0)):
        for printed in ((), ("eq47",)):
            g = SMCSPOGains.from_mapping({"lam": 30.0, "eps0": 1.0, "eps_c": 1.0, "J": J, "B": B,
                                          "printed": list(printed)})
            roots = np.roots(observer_polynomial(g.k1, g.k2, g.alpha3, g.eps0, B / J))
            slow = roots[np.argmax(roots.real)]
            out["poles"][f"{name}_{'eq47_printed' if printed else 'corrected'}"] = {
                "roots": [[float(z.real), float(z.imag)] for z in roots], "slowest_real": float(slow.real),
                "slowest_imag": float(abs(slow.imag)), "time_constant_s": float(-1.0 / slow.real)}
    return out


def table3_per_period(cells: Sequence[Mapping]) -> list[dict]:
    """Table 3 judged at one control period per row (the map's surface-Bode cells at eps_c = 1)."""
    rows = []
    for c in cells:
        p = c["point"]
        if p.get("rule") != "3dB_relative" or p.get("eps_c") != 1.0:
            continue
        rows.append({"Ts": p["Ts"], "verdict": c["verdict"], "margin": c["margin"], **c["numbers"]})
    return sorted(rows, key=lambda r: -r["Ts"])


def _g(x, d=3) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{d}g}"


def section(mech: Mapping, table) -> str:
    from hydrosim.studies.report.bode import bode_steps

    c = TABLE2["c"]
    b0 = next(r for r in mech["band"] if r["Ts"] == 1e-3 and r["delay"] == 0)
    band = [("Ts (s)", "delay (samples)", "critical g = K/eps_c (1/s^2 per rad/s)", "PDSMC chatters below eps_c",
             "SMC chatters below eps_c", "band where only SMC chatters")]
    for r in mech["band"]:
        band.append((f"{r['Ts']:g}", str(r["delay"]), _g(r["g_critical"], 6), _g(r["eps_c_from"], 4),
                     _g(r["eps_c_to"], 4), f"{_g(r['eps_c_from'], 3)} < eps_c < {_g(r['eps_c_to'], 3)}"))
    chk = [("delay", "eps_c (factor of whose critical)", "SMC TV(u) (N m/s): chatters / predicted",
            "PDSMC TV(u): chatters / predicted", "agrees")]
    for r in mech["delay_check"]:
        if r.get("error"):
            chk.append((str(r["delay"]), f"{r['eps_c']:.4g}", f"failed: {r['error']}"[:80], "", ""))
            continue
        crit = r["critical_" + r["law"]]
        chk.append((str(r["delay"]), f"{r['eps_c']:.4g} ({r['factor']:g} x {r['law']}'s {crit:.4g})",
                    f"{_g(r['smc_tv'])}: {r['smc_chatters']} / {r['smc_predicted']}",
                    f"{_g(r['pdsmc_tv'])}: {r['pdsmc_chatters']} / {r['pdsmc_predicted']}", str(r["agrees"])))
    n_ok = sum(1 for r in mech["delay_check"] if r.get("agrees"))
    ag = mech["map_agreement"]
    dr = mech["printed"]["drift"]
    poles = mech["printed"]["poles"]
    drift_lines = [f"`{case}`: e drifts at {_g(v['smcspo'], 3)} rad/s (SMCSPO), {_g(v['pdsmcspo'], 3)} rad/s (PDSMCSPO)"
                   f" over t >= 2 s (RMS there {_g(v['rms_after'], 3)} rad)" for case, v in dr.items()
                   if "eq11" in case]
    pole_lines = [f"`{k}`: slowest observer pole {_g(v['slowest_real'], 3)} +- {_g(v['slowest_imag'], 3)}j 1/s "
                  f"(time constant {_g(v['time_constant_s'], 3)} s)" for k, v in poles.items()]
    t3 = [("control period Ts (s)", "SMC rel. DC at 50 / 300 / 1000 rad/s (dB)", "PDSMC", "SMC matched",
           "Table 3's pattern (3 dB rule)", "margin (dB)")]
    for r in mech["table3"]:
        t3.append((f"{r['Ts']:g}", " / ".join(_g(r.get(f"smc_{w}_rel_db"), 3) for w in ("50", "300", "1000")),
                   " / ".join(_g(r.get(f"pdsmc_{w}_rel_db"), 3) for w in ("50", "300", "1000")),
                   " / ".join(_g(r.get(f"smc_matched_{w}_rel_db"), 3) for w in ("50", "300", "1000")),
                   f"`{r['verdict']}`", _g(r["margin"], 3)))
    steps = ", ".join(f"{bode_steps(w)[1]:g} s at {w:g} rad/s" for w in (50.0, 300.0, 1000.0))
    return "\n".join([
        "## Mechanisms", "",
        "### The sampled boundary layer", "",
        "Inside its layer SMC on Table 2's unit mass is the linear law u = -g s - c x' with g = K/eps_c, s = x' + c x "
        "(PDSMC: g = K'/eps_c, c = kp/kd). Sampled at Ts with the torque held, the layer is stable only below a "
        "critical g; above it the torque chatters at the sampling rate although the switching term never changes "
        f"sign. Closed forms without delay: exact zero-order hold **Ts (g + c) = 2** (g* = {_g(b0['zoh_g'], 6)} at "
        f"Ts = 1 ms, c = {c:g}); MuJoCo's semi-implicit step **Ts g = 2 (2 - c Ts)/(2 + c Ts)** "
        f"(g* = {_g(b0['semi_implicit_g'], 6)}; the runs use it: ``implicitfast`` on a plant without damping is "
        f"semi-implicit Euler). The critical g of the loop matrix (`hydrosim.studies.report.mechanisms`, spectral "
        f"radius 1) is {_g(b0['g_critical'], 6)}: SMC (K = {TABLE2['K']:g}) chatters for eps_c < "
        f"{_g(b0['eps_c_to'], 4)}, PDSMC (K' = {TABLE2['Kprime']:g}) for eps_c < {_g(b0['eps_c_from'], 4)}. "
        "'PDSMC chatters less' therefore holds only in a **band** of the (eps_c, Ts) plane, "
        "K'/g*(Ts, d) < eps_c < K/g*(Ts, d), and a computational delay d moves the band:", "",
        table(band), "",
        f"Checked against runs (Table 2's step as bundled, Ts = 1 ms, `computation_delay` = "
        f"{', '.join(str(d) for d in DELAYS)}, eps_c at {' and '.join(f'{f:g}' for f in FACTORS)} times each law's "
        f"critical value; chatters = TV(u) after {CHATTER_WINDOW[0]:g} s above {CHATTER_TV:g} N m/s): "
        f"{n_ok} of {len(mech['delay_check'])} runs as predicted.", "", table(chk), "",
        f"The chattering map (no delay; criterion tv, window after, inside the domain) against the band: in and above "
        f"the band {ag['agree']} of {ag['cells']} cells have the predicted verdict (in the band `holds_only_unmatched`,"
        " above it `does_not_hold`)"
        + ("" if not ag["disagree"] else "; the others: " + "; ".join(
            f"{d['point']} is {d['verdict']}, predicted {d['predicted']}" for d in ag["disagree"][:6]))
        + ". Below the band both layers are unstable and both laws chatter; there the verdict compares two limit "
        "cycles (" + (", ".join(f"{v} {n}" for v, n in sorted(ag.get("below_band", {}).items())) or "no cells")
        + "): PDSMC's may be the smaller, which the bound does not decide.", "",
        "### The printed equations as a rate or a pole", "",
        "An RMS error of a run whose error drifts grows with the run's length, so a ratio of RMS errors is not a "
        "property of the law. Eq. 11 as printed (no + psi_hat) leaves a constant bias in x2_hat, and the error "
        "drifts at a constant rate: " + "; ".join(drift_lines or ["(not run)"]) + ". Eq. 47 as printed "
        "(k2/eps0 = lam) moves the observer's poles: " + "; ".join(pole_lines) + ".", "",
        "### Table 3 at one control period per row", "",
        f"The single-point Table 3 verdict uses the frequency sweep's control periods ({steps}), which mixes periods "
        "within one row of the table. Judged at one period for all three cases (the map's surface-Bode cells, "
        "eps_c = 1):", "", table(t3)])
