"""``hydrosim report``: the paper's claims tested through the testbed, written as a report.

:func:`generate` runs the fixed set of scenarios in ``scenarios/paper/`` (scenario file -> Scenario, with
``Scenario.replace`` overrides for frequency sweeps, control periods and gain sweeps -> :func:`run_scenario`
-> Trace -> numbers), judges each claim of the paper by rules written down below (and in report.md,
"How claims are judged"), and writes to ``out`` (atomically: a temporary directory renamed into place):

- ``report.md``: a summary table, how claims are judged, then a section per claim (figures, scenarios,
  gains, evidence, note);
- ``claims.json``: ``{"claims": {<id>: {"statement", "verdict", "evidence": {<name>: <number>},
  "scenarios", "gains": "paper" | "matched" | "both", "note"}}, "meta": {...}}``;
- ``bode_points.json``: every measured frequency-response point beside its analytic value;
- one PNG per paper figure reproduced;
- ``recordings/``: the Rerun recording of every run, overlaid per scenario (``<label>`` prefixes).

Every PD-versus-conventional comparison runs the conventional law twice: with the paper's gains and with
the matched gains of the PD design (:func:`hydrosim.studies.compare.compare_scenarios` with ``matched=True``,
label ``<law>_matched``). Everything is deterministic: the same numbers every run.
"""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hydrosim.api import run_scenario
from hydrosim.bundled import scenarios_dir
from hydrosim.core.scenario import Scenario, load
from hydrosim.errors import InputError
from hydrosim.outputs.rundir import _replace_dir
from hydrosim.outputs.trace import Trace
from hydrosim.studies.compare import MATCHED, compare_scenarios

PAPER_DIR = scenarios_dir() / "paper"
DEFAULT_OUT = Path("runs") / "report"

CLAIM_IDS = (
    "pdsmc_less_chattering",
    "pdsmc_smaller_switching_gain",
    "pdsmc_lower_break_frequency",
    "table3_frequency_cases",
    "spo_estimate_lowpass",
    "pdsmcspo_surface_attenuation",
    "pdsmcspo_error_attenuation",
    "pdsmcspo_faster_step",
    "pdsmcspo_faster_surface",
    "pdsmcspo_smaller_tracking_error",
    "larger_lambda_smaller_error",
)
VERDICTS = ("holds", "holds_only_unmatched", "does_not_hold", "not_testable")
GAINS = ("paper", "matched", "both")

# ------------------------------------------------------------------------------------- judging rules
MARGIN = 0.05
""""A smaller than B" means A < (1 - MARGIN)*B (a 5 % margin); otherwise they count as equal."""
MARGIN_DB = 20.0 * math.log10(1.0 - MARGIN)
"""The same margin on a gain in dB: -0.446 dB."""
BODE_TOL_DB = 0.5
"""A measured Bode point agrees with its analytic transfer function within this (dB)."""
AFFECT_DB = 3.0
"""A perturbation frequency "affects" a surface when the gain of s/kd to psi there is within 3 dB of its
DC gain (i.e. below the low-pass's break frequency); otherwise the surface is "not affected"."""
DC_OMEGA = 5.0
"""rad/s: the frequency whose measured gain stands for the DC gain of s/psi (Table 3's reference)."""
TABLE3_OMEGAS = (50.0, 300.0, 1000.0)
"""Table 3's cases: 50 rad/s (< 275), 300 rad/s (between 275 and 550), 1000 rad/s (> 550; the paper
gives no value for its third case)."""
CHATTER_WINDOW = (0.5, 2.0)
"""s: the window of the step runs (Figs. 6-7) in which chattering is measured; it excludes the reaching
phase and the surface's transient (e decays as exp(-16 t): 3e-4 of the step by 0.5 s)."""
SINE_WINDOW = 2.0
"""s: sine-tracking errors are judged from this time to the end (the start-up transient of D = 100
stepping in at t = 0 is over: both laws are inside their layer from 1.1 s on at lam = 30)."""
SURFACE_BAND = 0.02
"""The sliding surface has "reached zero" when |s/kd| is within 2 % of |s/kd(0)| and stays there."""
HOLD_BAND = 0.05
"""rad: a switching gain "holds the step against D" when |e| <= 0.05 rad over the last 0.5 s of the run."""


def _bode_steps(omega: float) -> tuple[float, float]:
    """(physics_dt, control_dt) of a frequency-response run: 1e-4 s only where the frequency needs it."""
    return (1e-4 if omega >= 10.0 else 1e-3), (1e-4 if omega >= 100.0 else 1e-3)


@dataclass(frozen=True)
class Plan:
    """What a report runs: frequencies, fit lengths and search depths (``quick`` uses fewer)."""

    quick: bool
    spo_omegas: tuple[float, ...]
    surface_omegas: tuple[float, ...]
    smc_omegas: tuple[float, ...]
    min_periods: int
    min_fit_s: float
    bisect_iterations: int

    @classmethod
    def make(cls, quick: bool) -> Plan:
        if quick:
            return cls(True, (3.0, 10.0, 30.0), (3.0, 30.0, 300.0), (DC_OMEGA, *TABLE3_OMEGAS), 2, 0.3, 8)
        return cls(False, (1.0, 2.0, 3.0, 5.0, 10.0, 20.0, 30.0, 50.0, 100.0),
                   (1.0, 2.0, 3.0, 5.0, 10.0, 20.0, 30.0, 50.0, 100.0, 200.0, 300.0),
                   (DC_OMEGA, 10.0, 20.0, 50.0, 100.0, 200.0, 275.0, 300.0, 400.0, 550.0, 700.0, 1000.0, 1500.0,
                    2000.0), 4, 0.5, 12)


# ------------------------------------------------------------------------------------------- numbers
def db(x) -> float:
    return float(20.0 * np.log10(np.abs(x)))


def phasor(t: np.ndarray, x: np.ndarray, omega: float) -> complex:
    """X with x(t) ~ Re(X exp(j omega t)) + const, by least squares (sin, cos, constant)."""
    basis = np.column_stack([np.cos(omega * t), np.sin(omega * t), np.ones_like(t)])
    (b, a, _), *_ = np.linalg.lstsq(basis, x, rcond=None)
    return complex(b, -a)


def window(t: np.ndarray, t0: float, t1: float | None = None) -> np.ndarray:
    return (t >= t0 - 1e-12) & (t <= (np.inf if t1 is None else t1 + 1e-12))


def rms(x) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def total_variation_per_s(t: np.ndarray, u: np.ndarray) -> float:
    """Sum of |u[k+1] - u[k]| over the samples, per second of the span (N m/s)."""
    return float(np.sum(np.abs(np.diff(u))) / (t[-1] - t[0]))


def switch_rate(t: np.ndarray, x: np.ndarray) -> float:
    """Sign changes of x per second (zeros skipped)."""
    s = np.sign(x[x != 0])
    return float(np.count_nonzero(s[1:] != s[:-1]) / (t[-1] - t[0]))


def settle_time(t: np.ndarray, x: np.ndarray, band: float) -> float:
    """The first time after which |x| <= band to the end (nan if it never gets there)."""
    outside = np.nonzero(np.abs(x) > band)[0]
    if len(outside) == 0:
        return float(t[0])
    if outside[-1] == len(x) - 1:
        return math.nan
    return float(t[outside[-1] + 1])


def fit_first_order(omegas, gains) -> tuple[float, float]:
    """(G0, break frequency) of |H| = G0/sqrt(1 + (w/wb)^2) through measured |H|: 1/|H|^2 = A + B w^2 is
    linear in w^2; solved by relative least squares."""
    w2 = np.asarray(omegas, float) ** 2
    y = 1.0 / np.asarray(gains, float) ** 2
    basis = np.column_stack([np.ones_like(w2), w2]) / y[:, None]
    (a, b), *_ = np.linalg.lstsq(basis, np.ones_like(y), rcond=None)
    return float(1.0 / math.sqrt(a)), float(math.sqrt(a / b))


def smaller(a: float, b: float) -> bool:
    """a < b by more than the margin (a < (1 - MARGIN) b)."""
    return bool(a < (1.0 - MARGIN) * b)


def classify(paper: bool, matched: bool | None) -> str:
    """The verdict of a claim judged with the paper's gains and with the matched conventional law."""
    if not paper:
        return "does_not_hold"
    if matched is None or matched:
        return "holds"
    return "holds_only_unmatched"


def _num(x: float, digits: int = 4) -> str:
    if x is None or not math.isfinite(x):
        return "-"
    return f"{x:.{digits}g}"


def _finite_evidence(ev: Mapping[str, float]) -> dict[str, float]:
    return {k: float(v) for k, v in ev.items() if v is not None and math.isfinite(float(v))}


# ---------------------------------------------------------------------------------------- the runs
def _rel(path: Path) -> str:
    """A bundled scenario as the repository names it (``scenarios/paper/...``), installed or not."""
    try:
        return "scenarios/" + path.resolve().relative_to(scenarios_dir().resolve()).as_posix()
    except ValueError:
        return str(path)


def _format_gains(gains) -> str:
    if gains is None:
        return "-"
    parts = []
    for f in dataclasses.fields(gains):
        v = getattr(gains, f.name)
        if v is None or f.name == "lam":
            continue
        if f.name == "design" and not hasattr(gains, "k1"):
            continue
        name = "K'" if f.name == "K" and hasattr(gains, "kd") else f.name
        parts.append(f"{name} = {v}" if isinstance(v, str) else f"{name} = {v:.5g}")
    lam = getattr(gains, "lam", None)
    return (f"lam = {lam:g}: " if lam is not None else "") + ", ".join(parts)


class _Runner:
    """Runs scenarios, keeps what the figures need and writes each group's overlaid recording."""

    def __init__(self, tmp: Path, plan: Plan, record: bool = True):
        self.tmp = tmp
        self.plan = plan
        self.record_runs = record
        self.rec_dir = tmp / "recordings"
        self.rec_dir.mkdir()
        self.runs = 0
        self.sim_s = 0.0
        self.bode: dict[str, dict] = {}

    def load(self, name: str, overrides: Mapping[str, Any] | None = None) -> Scenario:
        return load(PAPER_DIR / f"{name}.toml", overrides)

    def run(self, sc: Scenario):
        result = run_scenario(sc)
        self.runs += 1
        self.sim_s += sc.duration
        if result.trace.status != "complete":
            raise RuntimeError(f"{sc.name}: run {result.trace.status}: {result.trace.message}")
        return result

    def record(self, group: str, traces: Mapping[str, Trace]) -> None:
        if self.record_runs and traces:
            from hydrosim.outputs.recording import write_recording

            write_recording(self.rec_dir / f"{group}.rrd", dict(traces))

    def compare(self, name: str, joint: str, pd_law: str, overrides: Mapping[str, Any] | None = None,
                group: str | None = None) -> dict:
        """label -> RunResult for the conventional law, the PD law and the matched conventional law."""
        base = self.load(name, overrides)
        conv = MATCHED[pd_law]
        results = {label: self.run(sc) for label, sc in compare_scenarios(base, joint, [conv, pd_law],
                                                                          matched=True).items()}
        self.record(group or name, {label: r.trace for label, r in results.items()})
        return results

    def sweep(self, name: str, series: Mapping[str, Scenario], omegas: Sequence[float], signals: Sequence[str],
              settle: float, keep: Sequence[float] = (), extra: Callable | None = None) -> dict:
        """Frequency response: series -> omega -> {signal: complex gain to psi = D/J}; ``keep``: omegas
        whose traces are kept (series -> omega -> Trace, under the key ``"traces"``)."""
        out: dict = {"gain": {}, "traces": {}}
        recorded: dict[str, Trace] = {}
        for label, base in series.items():
            out["gain"][label] = {}
            joint = base.joint_names[0]
            J = float(base.plant_params.get("J", 1.0))
            for omega in omegas:
                period = 2.0 * math.pi / omega
                n = max(self.plan.min_periods, math.ceil(self.plan.min_fit_s / period))
                physics, control = _bode_steps(omega)
                duration = settle + n * period
                sc = base.replace({"duration": round(duration, 6), "physics_dt": physics,
                                   f"joints.{joint}.control_dt": control,
                                   f"joints.{joint}.disturbance.omega": float(omega)})
                tr = self.run(sc).trace
                m = window(tr.t, tr.t[-1] + control - n * period)
                t = tr.t[m]
                psi = phasor(t, tr.col(joint, "disturbance")[m] / J, omega)
                point = {s: phasor(t, tr.col(joint, s)[m], omega) / psi for s in signals}
                if extra is not None:
                    point.update(extra(tr, m, joint, omega, psi))
                out["gain"][label][omega] = point
                if omega in keep:
                    out["traces"].setdefault(label, {})[omega] = tr
                recorded[f"{label}_w{omega:g}"] = tr
        self.record(name, recorded)
        return out


# --------------------------------------------------------------------------------- analytic functions
def eq48(p, lam):
    return lam ** 3 / (p + lam) ** 3


def eq50(p, lam):
    """s/psi of SMCSPO in the sliding phase (Eq. 50)."""
    return (p ** 3 + 5 * lam * p ** 2 + 10 * lam ** 2 * p) / (p + lam) ** 4


def eq49(p, lam, kp, kd):
    """s/psi of PDSMCSPO in the sliding phase (Eq. 49; = kd * Eq. 50 when kp = kd*lam)."""
    return (kd * p ** 3 + p ** 2 * (kp + 4 * kd * lam) + p * (kp * lam + 9 * lam ** 2 * kd)) / (p + lam) ** 4


def eq52(p, lam):
    """e/psi of SMCSPO (Eq. 52)."""
    return eq50(p, lam) / (p + lam)


def eq51(p, lam, kp, kd):
    """e/psi of PDSMCSPO, Eq. 51 corrected: denominator kd*(p + lam)^5 (equals Eq. 52 when kp = kd*lam)."""
    return eq49(p, lam, kp, kd) / (kd * (p + lam))


def first_order(p, gain, pole):
    """gain/(p + pole): s/psi inside the layer, SMC (1, K/eps_c) and PDSMC (kd, K'/eps_c, Eq. 32)."""
    return gain / (p + pole)


# ============================================================================================= claims
@dataclass
class Claim:
    id: str
    statement: str
    paper: str
    verdict: str
    evidence: dict
    scenarios: list
    gains: str
    note: str
    key: str = ""
    figures: tuple = ()
    gains_used: dict = dataclasses.field(default_factory=dict)
    details: str = ""
    evidence_table: list = dataclasses.field(default_factory=list)

    def doc(self) -> dict:
        return {"statement": self.statement, "verdict": self.verdict, "evidence": _finite_evidence(self.evidence),
                "scenarios": list(self.scenarios), "gains": self.gains, "note": self.note}


def _gains_of(results: Mapping, joint: str) -> dict[str, str]:
    return {label: _format_gains(r.scenario.joint(joint).gains) for label, r in results.items()}


# ------------------------------------------------------------------ Sec. 3.1: SMC vs PDSMC (Table 2)
def _chattering(runner: _Runner, figs: dict) -> Claim:
    configs = {}
    for layer in (False, True):
        name = "table2_step_layer" if layer else "table2_step"
        for ts in (1e-3, 1e-4):
            over = {"physics_dt": 1e-4, "joints.link.control_dt": 1e-4} if ts < 1e-3 else None
            res = runner.compare(name, "link", "pdsmc", over, group=f"{name}_Ts{ts:.0e}")
            row = {}
            for label, r in res.items():
                tr = r.trace
                m = window(tr.t, *CHATTER_WINDOW)
                t = tr.t[m]
                row[label] = {"tv": total_variation_per_s(t, tr.col("link", "u")[m]),
                              "switch": switch_rate(t, tr.col("link", "a_sw")[m]),
                              "e_mean": float(np.mean(tr.col("link", "error")[m])),
                              "s_p2p": float(np.ptp(tr.col("link", "s_over_kd")[m])),
                              "u_peak": float(np.max(np.abs(tr.col("link", "u"))))}
            configs[(layer, ts)] = (name, res, row)
    figs["chattering"] = {k: v[1] for k, v in configs.items()}
    figs["chattering_tv"] = {k: {label: x["tv"] for label, x in v[2].items()} for k, v in configs.items()}

    def less(row, conv):
        return row[conv]["switch"] > 0 and smaller(row["pdsmc"]["tv"], row[conv]["tv"])

    paper = any(less(row, "smc") for _, _, row in configs.values())
    matched = any(less(row, "smc_matched") for _, _, row in configs.values())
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
            table.append((f"{'eps_c = 1' if layer else 'sign (eps_c = 0)'}, Ts = {ts:g} s", label, _num(x["tv"]),
                          _num(x["switch"]), _num(x["s_p2p"]), _num(x["e_mean"]), _num(x["u_peak"])))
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
            f"c = {g_smc.c:g}); TV(u) {_num(sign['smc']['tv'])} vs {_num(sign['pdsmc']['tv'])} N m/s at Ts = 1e-3 s, "
            f"{_num(sign4['smc']['tv'])} vs {_num(sign4['pdsmc']['tv'])} at 1e-4 s. With the boundary layer "
            f"eps_c = {g_lay.eps_c:g} for both (unmatched: the PD layer is eps_c/kd = {g_lay.eps_c / g_lay.kd:g} "
            f"in SMC terms) the switching rates in the window are {_num(lay['smc']['switch'])} and "
            f"{_num(lay['pdsmc']['switch'])} /s and TV(u) {_num(lay['smc']['tv'], 3)} vs {_num(lay['pdsmc']['tv'], 3)} "
            f"N m/s{' (no switching: the tail of the transient)' if quiet else ''}; the PD law's wider layer "
            f"multiplies the steady error against D = 500 by {_num(lay['pdsmc']['e_mean'] / lay['smc']['e_mean'], 3)} "
            f"({_num(lay['pdsmc']['e_mean'], 3)} vs {_num(lay['smc']['e_mean'], 3)} rad). Less chattering needs a "
            f"switching SMC and a PD TV(u) smaller by more than {MARGIN:.0%}.")
    key = (f"TV(u), sign: {_num(sign['smc']['tv'], 3)} vs {_num(sign['pdsmc']['tv'], 3)} N m/s; eps_c = 1: "
           f"{_num(lay['smc']['tv'], 2)} vs {_num(lay['pdsmc']['tv'], 2)} N m/s"
           f"{' (no switching)' if quiet else ''}, mean e {_num(lay['smc']['e_mean'], 2)} vs "
           f"{_num(lay['pdsmc']['e_mean'], 2)} rad")
    return Claim("pdsmc_less_chattering", "PDSMC chatters less than SMC (Sec. 2.3.1a, Figs. 6-7)",
                 "less chattering in output and surface", classify(paper, matched), ev,
                 [_rel(PAPER_DIR / "table2_step.toml"), _rel(PAPER_DIR / "table2_step_layer.toml")], "both", note,
                 key, ("fig06_07_chattering.png",),
                 {**{f"sign, {k}": v for k, v in _gains_of(configs[(False, 1e-3)][1], "link").items()},
                  **{f"eps_c = 1, {k}": v for k, v in _gains_of(configs[(True, 1e-3)][1], "link").items()}},
                 evidence_table=[("setting", "run", "TV(u) N m/s", "a_sw switches /s", "p-p s/kd rad/s",
                                  "mean e rad", "peak u N m"), *table])


def _switching_gain(runner: _Runner, figs: dict) -> Claim:
    base = runner.load("table2_step")
    d = float(base.data()["joints"]["link"]["disturbance"]["value"])
    kd = float(base.data()["joints"]["link"]["gains_for"]["pdsmc"]["kd"])
    lo0, hi0 = 0.0, 2.0 * float(base.joint("link").gains.K)
    traces: dict[str, Trace] = {}
    samples: dict[str, list] = {"smc": [], "pdsmc": []}

    def holds(law: str, k: float) -> tuple[bool, Any]:
        sc = base.replace({"joints.link.gains.K": float(k)}, controllers={"link": law})
        r = runner.run(sc)
        tr = r.trace
        last = window(tr.t, tr.t[-1] - 0.5)
        worst = float(np.max(np.abs(tr.col("link", "error")[last])))
        samples[law].append((k, worst))
        traces[f"{law}_K{k:.6g}"] = tr
        return worst <= HOLD_BAND, r

    kmin, at = {}, {}
    for law in ("smc", "pdsmc"):
        ok, r = holds(law, hi0)
        if not ok:
            kmin[law] = math.nan
            continue
        lo, hi, best = lo0, hi0, r
        for _ in range(runner.plan.bisect_iterations):
            mid = 0.5 * (lo + hi)
            ok, r = holds(law, mid)
            if ok:
                hi, best = mid, r
            else:
                lo = mid
        kmin[law] = hi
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
    finite = all(math.isfinite(v) for v in kmin.values())
    paper = finite and smaller(kmin["pdsmc"], kmin["smc"])
    matched = finite and smaller(kmin["pdsmc"] / kd, kmin["smc"])
    verdict = classify(paper, matched) if finite else "not_testable"
    res = (f"{_num(kmin['smc'])} rad/s^2 for SMC's K and {_num(kmin['pdsmc'])} for PDSMC's K' "
           f"(ratio {_num(kmin['pdsmc'] / kmin['smc'], 3)})")
    note = (f"Measured by bisection ({runner.plan.bisect_iterations} steps on [0, {hi0:g}] rad/s^2) on Table 2's step "
            f"against D = {d:g} with sign switching, Ts = 1e-3 s: the smallest switching gain that holds the step "
            f"(|e| <= {HOLD_BAND:g} rad over the last 0.5 s) is {res}; Eq. 30's bounds are |psi| = {d:g} and "
            f"kd*|psi| = {kd * d:g}. The printed K' is smaller because it is defined on the kd-scaled surface: the "
            f"switching acceleration the PD law commands is K'/kd = {_num(kmin['pdsmc'] / kd)} rad/s^2, the same as "
            f"SMC's K, and so is the torque (peak {_num(ev.get('u_peak_at_Kprime_min_pdsmc_Nm'))} vs "
            f"{_num(ev.get('u_peak_at_K_min_smc_Nm'))} N m). The matched SMC of the threshold PD design "
            f"(K = K'/kd = {_num(ev.get('matched_smc_K_rad_s2'))}) gives the PD law's torques (largest difference "
            f"{_num(matched_check, 3)} N m): what differs is the effective switching gain's name, not its size.")
    key = (f"K_min {_num(kmin['smc'])} vs K'_min {_num(kmin['pdsmc'])} rad/s^2; K'_min/kd = "
           f"{_num(kmin['pdsmc'] / kd)}")
    return Claim("pdsmc_smaller_switching_gain",
                 "PDSMC needs a smaller switching gain K' than SMC's K for the same disturbance (Eq. 30, Table 2)",
                 "K' = 275 < K = 550 suffices", verdict, ev, [_rel(PAPER_DIR / "table2_step.toml")], "both", note, key,
                 ("table2_switching_gain.png",),
                 {"smc (swept K)": "K swept, c = 16, eps_c = 0, J = 1, B = 0",
                  "pdsmc (swept K')": "K' swept, kp = 8, kd = 0.5, eps_c = 0, J = 1, B = 0",
                  "smc_matched": "K = K'_min/kd, c = 16, eps_c = 0"})


def _surface_bode(runner: _Runner, figs: dict) -> tuple[Claim, Claim]:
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
    paper = smaller(wb["pdsmc"], wb["smc"])
    matched = smaller(wb["pdsmc"], wb["smc_matched"])
    ev = {"break_frequency_smc_rad_s": wb["smc"], "break_frequency_pdsmc_rad_s": wb["pdsmc"],
          "break_frequency_smc_matched_rad_s": wb["smc_matched"],
          "analytic_K_over_eps_c_smc": analytic["smc"][1], "analytic_Kprime_over_eps_c_pdsmc": analytic["pdsmc"][1],
          "analytic_K_over_eps_c_smc_matched": analytic["smc_matched"][1],
          **{f"sampled_loop_pole_{k}_rad_s": -math.log(1.0 - analytic[k][1] * _bode_steps(1e3)[1]) / _bode_steps(1e3)[1]
             for k in analytic},
          "dc_gain_s_over_kd_smc_db": db(sw["gain"]["smc"][DC_OMEGA]["s_over_kd"]),
          "dc_gain_s_over_kd_pdsmc_db": db(sw["gain"]["pdsmc"][DC_OMEGA]["s_over_kd"]),
          "dc_gain_raw_s_pdsmc_db": db(sw["gain"]["pdsmc"][DC_OMEGA]["s"]),
          **{f"max_deviation_from_analytic_{k}_db": v for k, v in devs.items()}}
    note = (f"Measured gain of s/psi (psi = D, unit plant) at {len(omegas)} frequencies inside the boundary layer "
            f"eps_c = 1, with a first-order low-pass fitted through the points: break frequency "
            f"{_num(wb['smc'])} rad/s (SMC, K/eps_c = {analytic['smc'][1]:g}), {_num(wb['pdsmc'])} (PDSMC, "
            f"K'/eps_c = {analytic['pdsmc'][1]:g}) and {_num(wb['smc_matched'])} for the matched SMC (K = 550, "
            f"eps_c = eps_c/kd = 2). Every point is within {_num(max(devs.values()), 2)} dB of its analytic transfer "
            f"function (tolerance {BODE_TOL_DB} dB{'' if agree else ': NOT met'}); the fitted breaks sit a few "
            f"per cent above K/eps_c because the loop is sampled: at Ts = 1e-4 s its pole is -ln(1 - Ts K/eps_c)/Ts = "
            f"{_num(ev['sampled_loop_pole_smc_rad_s'])} and {_num(ev['sampled_loop_pole_pdsmc_rad_s'])} rad/s. "
            f"What differs with the paper's gains "
            f"is the boundary layer width: the same eps_c = 1 on the PD surface is a layer twice as wide in SMC terms "
            f"(eps_c/kd = 2), i.e. a softer loop K/eps_c = 275 instead of 550. On the common scale s/kd the PD "
            f"law's lower break comes with a "
            f"{ev['dc_gain_s_over_kd_pdsmc_db'] - ev['dc_gain_s_over_kd_smc_db']:.2f} dB larger low-frequency gain "
            f"({_num(ev['dc_gain_s_over_kd_pdsmc_db'])} vs {_num(ev['dc_gain_s_over_kd_smc_db'])} dB): it is more "
            f"sensitive to the perturbation at every frequency, not less.")
    c1 = Claim("pdsmc_lower_break_frequency",
               "PDSMC's s/psi is a low-pass with break frequency K'/eps_c below SMC's K/eps_c (Eq. 32, Fig. 8)",
               "break 275 rad/s (PDSMC) vs 550 (SMC)", classify(paper and agree, matched and agree), ev,
               [_rel(PAPER_DIR / "fig08_surface_bode.toml")], "both", note,
               f"break {_num(wb['pdsmc'], 3)} vs {_num(wb['smc'], 3)} rad/s; matched SMC {_num(wb['smc_matched'], 3)}",
               ("fig08_break_frequency.png",), {k: _format_gains(v) for k, v in gains.items()})

    # ---- Table 3: relative gain to DC at the three frequencies
    pattern = {50.0: (True, True), 300.0: (True, False), 1000.0: (False, False)}
    rel = {label: {w: db(sw["gain"][label][w]["s_over_kd"]) - db(sw["gain"][label][DC_OMEGA]["s_over_kd"])
                   for w in TABLE3_OMEGAS} for label in sw["gain"]}
    affected = {label: {w: rel[label][w] > -AFFECT_DB for w in TABLE3_OMEGAS} for label in rel}
    paper3 = all((affected["smc"][w], affected["pdsmc"][w]) == pattern[w] for w in TABLE3_OMEGAS)
    matched3 = all((affected["smc_matched"][w], affected["pdsmc"][w]) == pattern[w] for w in TABLE3_OMEGAS)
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
             f"{_num(rel['smc'][w], 3)} dB ({word(affected['smc'][w])})",
             f"{_num(rel['pdsmc'][w], 3)} dB ({word(affected['pdsmc'][w])})",
             f"{_num(rel['smc_matched'][w], 3)} dB ({word(affected['smc_matched'][w])})",
             f"{_num(db(sw['gain']['smc'][w]['s_over_kd']), 4)} / {_num(db(sw['gain']['pdsmc'][w]['s_over_kd']), 4)}")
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
               classify(paper3, matched3), ev3, [_rel(PAPER_DIR / "fig08_surface_bode.toml")],
               "both", note3,
               "rel. to DC at 50/300/1000 rad/s: SMC " + "/".join(_num(rel["smc"][w], 2) for w in TABLE3_OMEGAS)
               + " dB, PDSMC " + "/".join(_num(rel["pdsmc"][w], 2) for w in TABLE3_OMEGAS) + " dB, matched SMC "
               + "/".join(_num(rel["smc_matched"][w], 2) for w in TABLE3_OMEGAS) + " dB",
               ("fig09_11_table3.png",), {k: _format_gains(v) for k, v in gains.items()},
               evidence_table=[("case", "paper (SMC / PDSMC)", "SMC, gain rel. DC", "PDSMC", "SMC matched",
                                "abs. s/kd gain SMC / PDSMC, dB"), *rows])
    return c1, c2


# ----------------------------------------------------------------------------------- Sec. 2.3.3: SPO
def _spo(runner: _Runner, figs: dict) -> Claim:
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
    verdict = "holds" if worst <= BODE_TOL_DB else "does_not_hold"
    shown = [w for w in omegas if w in (3.0, 10.0, 30.0)] or list(omegas)
    meas = "/".join(_num(db(measured["unit_lam30"][w]["psi_hat"]), 3) for w in shown)
    theo = "/".join(_num(db(eq48(1j * w, lam)), 3) for w in shown)
    wmax = max(gap_rows, key=lambda w: abs(gap_rows[w]["measured_db"] - gap_rows[w]["analytic_db"]))
    note = (f"psi_hat over psi = D/J measured through MuJoCo by fitting sin/cos over whole periods: on the unit plant "
            f"(lam = 30 and lam = 50, Fig. 3's two curves) and on Table 1's plant with the plant-aware observer, "
            f"every point is within {_num(worst, 2)} dB of Eq. 48 (tolerance {BODE_TOL_DB} dB); lam = 30 at "
            f"{'/'.join(f'{w:g}' for w in shown)} rad/s: {meas} dB measured vs {theo} dB. Where the theory does not "
            f"apply: the paper's Eq. 47 observer on Table 1's plant (J = 303, B = 15,355) ignores B/J = {b:.1f} 1/s; "
            f"psi_hat/(D/J) then has a slow pole at -{_num(ev['table1_paper_design_slow_pole_rad_s'], 3)} rad/s and "
            f"reads {_num(gap_rows[wmax]['measured_db'], 3)} dB at {wmax:g} rad/s against Eq. 48's "
            f"{_num(gap_rows[wmax]['analytic_db'], 3)} dB (gap "
            f"{_num(gap_rows[wmax]['measured_db'] - gap_rows[wmax]['analytic_db'], 3)} dB). "
            f"The cause is confirmed two ways: the measured points follow that plant's own transfer function within "
            f"{_num(devmodel['table1_paper_design'], 2)} dB, and psi_hat over the whole perturbation the observer "
            f"sees, D/J + (B/J)(x2_hat - x2), is Eq. 48 within {_num(total_dev, 2)} dB: the observer's own velocity "
            f"error, fed back through B, is part of its psi. The plant-aware design puts the poles back at -lam.")
    key = (f"lam = 30: {meas} dB vs Eq. 48 {theo} dB; Table 1 plant, paper design: "
           f"{_num(gap_rows[wmax]['measured_db'], 3)} dB at {wmax:g} rad/s (Eq. 48: "
           f"{_num(gap_rows[wmax]['analytic_db'], 3)})")
    return Claim("spo_estimate_lowpass", "psi_hat/psi = lam^3/(p+lam)^3 (Eq. 48, Fig. 3)",
                 "estimate is a 3rd-order low-pass at lam", verdict, ev,
                 [_rel(PAPER_DIR / "fig03_spo_bode.toml"), _rel(PAPER_DIR / "fig03_spo_bode_table1.toml")], "paper",
                 note, key, ("fig03_spo_bode.png",), {k: _format_gains(v) for k, v in gains.items()})


# ------------------------------------------------------------------- Sec. 2.3.4: SMCSPO vs PDSMCSPO
def _spo_laws_bode(runner: _Runner, figs: dict, sine: dict) -> tuple[Claim, Claim]:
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
    paper = all(d < MARGIN_DB for d in skd_p) and smaller(rs_["pdsmcspo"], rs_["smcspo"])
    matched = all(d < MARGIN_DB for d in skd_m) and smaller(rs_["pdsmcspo"], rs_["smcspo_matched"])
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
            f"t >= {SINE_WINDOW:g} s) the RMS of s/kd is {_num(rs_['smcspo'])} (SMCSPO) vs {_num(rs_['pdsmcspo'])} "
            f"(PDSMCSPO) rad/s, the raw s {_num(sine['rms_s']['smcspo'])} vs {_num(sine['rms_s']['pdsmcspo'])}: the "
            f"paper's 'more attenuation' is the kd scaling of the surface, not a smaller response. 'More' needs the "
            f"PD law's s/kd gain lower by more than {-MARGIN_DB:.3f} dB at every frequency and its RMS s/kd in the "
            f"Fig. 15 run smaller by {MARGIN:.0%}.")
    c1 = Claim("pdsmcspo_surface_attenuation",
               "PDSMCSPO attenuates perturbation on the sliding surface more than SMCSPO (Eqs. 49-50, Figs. 4, 15)",
               "PD surface attenuates psi more", classify(paper, matched), ev,
               [_rel(PAPER_DIR / "fig04_05_spo_bode.toml"), _rel(PAPER_DIR / "fig14_sine.toml")], "both", note,
               f"raw s {_num(min(raw), 3)} dB (= kd); s/kd at most {max(abs(x) for x in skd_p):.3f} dB apart; "
               f"Fig. 15 RMS s/kd {_num(rs_['smcspo'], 3)} vs {_num(rs_['pdsmcspo'], 3)} rad/s",
               ("fig04_surface_bode.png", "fig15_sine_surface.png"), {k: _format_gains(v) for k, v in gains.items()})
    # ---- error
    e_p, e_m = diff("error", "smcspo"), diff("error", "smcspo_matched")
    re_w = sine["rms_error"]
    paper_e = all(d < MARGIN_DB for d in e_p)
    matched_e = all(d < MARGIN_DB for d in e_m)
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
              f"frequency. In the Fig. 14 run the windowed RMS error is {_num(re_w['smcspo'])} vs "
              f"{_num(re_w['pdsmcspo'])} rad (see pdsmcspo_smaller_tracking_error).")
    c2 = Claim("pdsmcspo_error_attenuation",
               "PDSMCSPO attenuates perturbation on the output error more than SMCSPO (Eqs. 51-52, Fig. 5)",
               "PD error attenuates psi more", classify(paper_e, matched_e), ev_e,
               [_rel(PAPER_DIR / "fig04_05_spo_bode.toml")], "both", note_e,
               f"e/psi, PD minus SMC: at most {ev_e['e_pd_minus_smc_max_abs_db']:.3f} dB apart; "
               "Eq. 51 (corrected) = Eq. 52",
               ("fig05_error_bode.png",), {k: _format_gains(v) for k, v in gains.items()})
    return c1, c2


def _step(runner: _Runner, figs: dict) -> tuple[Claim, Claim]:
    res = runner.compare("table4_step", "link", "pdsmcspo")
    figs["step"] = res
    m = {label: r.metrics["joints"]["link"] for label, r in res.items()}
    ts = {label: m[label]["settling_time_s"] for label in m}
    finite = all(v is not None for v in ts.values())
    paper = finite and smaller(ts["pdsmcspo"], ts["smcspo"])
    matched = finite and smaller(ts["pdsmcspo"], ts["smcspo_matched"])
    ev = {}
    for label in m:
        ev[f"settling_time_2pct_{label}_s"] = ts[label] if ts[label] is not None else math.nan
        ev[f"rise_time_{label}_s"] = m[label]["rise_time_s"] if m[label]["rise_time_s"] is not None else math.nan
        ev[f"overshoot_{label}_pct"] = m[label]["overshoot_pct"] if m[label]["overshoot_pct"] is not None else math.nan
        ev[f"u_peak_{label}_Nm"] = m[label]["u_peak"]
        ev[f"ctrl_in_layer_fraction_{label}"] = m[label].get("ctrl_in_layer_fraction", math.nan)
    du = float(np.max(np.abs(res["pdsmcspo"].trace.col("link", "u") - res["smcspo_matched"].trace.col("link", "u"))))
    ev["max_abs_u_difference_pd_vs_matched_Nm"] = du
    g = {label: r.scenario.joint("link").gains for label, r in res.items()}
    note = (f"2 % settling time of the unit step (metrics.json settling_time_s): {_num(ts['pdsmcspo'])} s (PDSMCSPO) "
            f"vs {_num(ts['smcspo'])} s (SMCSPO, Table 4). Table 4's columns are not matched: outside the boundary "
            f"layer the PD law switches with K'/kd = {g['pdsmcspo'].K / g['pdsmcspo'].kd:g} rad/s^2 against SMCSPO's "
            f"K = {g['smcspo'].K:g}, and its layer is eps_c/kd = {g['pdsmcspo'].eps_c / g['pdsmcspo'].kd:g} wide "
            f"in SMC terms: the peak torque is {_num(m['pdsmcspo']['u_peak'])} vs {_num(m['smcspo']['u_peak'])} N m. "
            f"The "
            f"matched SMCSPO (K = {g['smcspo_matched'].K:g}, eps_c = {g['smcspo_matched'].eps_c:g}) settles in "
            f"{_num(ts['smcspo_matched'])} s (largest torque difference to the PD law {du:.3g} N m): the faster "
            f"step is "
            f"bought with {g['pdsmcspo'].K / g['pdsmcspo'].kd / g['smcspo'].K:g} times the switching gain, not by "
            f"the PD surface.")
    c1 = Claim("pdsmcspo_faster_step", "PDSMCSPO converges to a step faster than SMCSPO (Fig. 12)",
               "PD output converges faster", classify(paper, matched), ev, [_rel(PAPER_DIR / "table4_step.toml")],
               "both", note,
               f"settling {_num(ts['pdsmcspo'], 3)} s vs {_num(ts['smcspo'], 3)} s; "
               f"matched {_num(ts['smcspo_matched'], 3)} s; "
               f"peak u {_num(m['pdsmcspo']['u_peak'], 3)} vs {_num(m['smcspo']['u_peak'], 3)} N m",
               ("fig12_step.png",), {k: _format_gains(v) for k, v in g.items()})
    # ---- surface
    s0, s0kd, treach = {}, {}, {}
    for label, r in res.items():
        tr = r.trace
        skd = tr.col("link", "s_over_kd")
        s0[label] = float(tr.col("link", "s")[0])
        s0kd[label] = float(skd[0])
        treach[label] = settle_time(tr.t, skd, SURFACE_BAND * abs(skd[0]))
    finite = all(math.isfinite(v) for v in treach.values())
    paper_s = finite and smaller(treach["pdsmcspo"], treach["smcspo"])
    matched_s = finite and smaller(treach["pdsmcspo"], treach["smcspo_matched"])
    half_raw = s0["pdsmcspo"] / s0["smcspo"]
    half_kd = s0kd["pdsmcspo"] / s0kd["smcspo"]
    ev_s = {**{f"s0_raw_{k}": v for k, v in s0.items()}, **{f"s0_over_kd_{k}": v for k, v in s0kd.items()},
            "start_ratio_raw_pd_to_smc": half_raw, "start_ratio_s_over_kd_pd_to_smc": half_kd,
            **{f"t_reach_2pct_{k}_s": v for k, v in treach.items()}}
    note_s = (f"Reaching time: the first time after which |s/kd| stays within {SURFACE_BAND:.0%} of |s/kd(0)|: "
              f"{_num(treach['pdsmcspo'])} s (PDSMCSPO) vs {_num(treach['smcspo'])} s (SMCSPO), "
              f"{_num(treach['smcspo_matched'])} s for the matched SMCSPO. The verdict is on this reaching time "
              f"(on s/kd). The raw surface starts at kp*e(0) = {_num(s0['pdsmcspo'])} against c*e(0) = "
              f"{_num(s0['smcspo'])} (ratio {_num(half_raw, 3)}: the paper's 'almost half', Eqs. 55-59 with r' = 0), "
              f"but on s/kd both start at {_num(s0kd['pdsmcspo'])} and {_num(s0kd['smcspo'])} (ratio "
              f"{_num(half_kd, 3)}): the half is the kd scaling, and it is not why the PD surface converges sooner "
              f"(Eq. 59's argument); the effective switching gain K'/kd = {g['pdsmcspo'].K / g['pdsmcspo'].kd:g} vs "
              f"{g['smcspo'].K:g} is, as the matched run shows.")
    c2 = Claim("pdsmcspo_faster_surface",
               "PDSMCSPO's sliding surface reaches zero faster and starts near half of SMCSPO's (Fig. 13, Eqs. 53-59)",
               "PD surface reaches 0 sooner, starts at half", classify(paper_s, matched_s), ev_s,
               [_rel(PAPER_DIR / "table4_step.toml")], "both", note_s,
               f"reach {_num(treach['pdsmcspo'], 3)} vs {_num(treach['smcspo'], 3)} s "
               f"(matched {_num(treach['smcspo_matched'], 3)}); s(0) {_num(s0['pdsmcspo'])} vs {_num(s0['smcspo'])}, "
               f"s/kd(0) {_num(s0kd['pdsmcspo'])} vs {_num(s0kd['smcspo'])}",
               ("fig13_surface.png",), {k: _format_gains(v) for k, v in g.items()})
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


def _tracking(runner: _Runner, figs: dict) -> tuple[Claim, Claim, dict]:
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
    paper = all(smaller(c["rms_error"]["pdsmcspo"], c["rms_error"]["smcspo"]) for c in cases.values())
    matched = all(smaller(c["rms_error"]["pdsmcspo"], c["rms_error"]["smcspo_matched"]) for c in cases.values())
    ev = {}
    for case, c in {**cases, "unit_lam20": un[20], "hydraulic_lam30": hn[30]}.items():
        for label in ("smcspo", "pdsmcspo", "smcspo_matched"):
            ev[f"{case}_rms_error_window_{label}_rad"] = c["rms_error"][label]
            ev[f"{case}_rms_error_whole_{label}_rad"] = c["rms_error_whole"][label]
        ev[f"{case}_smcspo_in_layer_fraction_window"] = c["in_layer"]["smcspo"]
    u30, u20, h20 = un[30], un[20], hn[20]
    note = (f"RMS of e from t = {SINE_WINDOW:g} s to the end (the start-up transient excluded) and over the whole run. "
            f"Fig. 14 (unit plant, lam = 30): {_num(u30['rms_error']['smcspo'])} (SMCSPO) vs "
            f"{_num(u30['rms_error']['pdsmcspo'])} rad (PDSMCSPO) in the window, both inside their layer "
            f"({u30['in_layer']['smcspo']:.0%} / {u30['in_layer']['pdsmcspo']:.0%} of the samples); over the "
            f"whole run {_num(u30['rms_error_whole']['smcspo'])} vs {_num(u30['rms_error_whole']['pdsmcspo'])} rad, "
            f"the difference being the start-up transient (D = 100 steps in at t = 0 outside the layer, where the PD "
            f"law switches with K'/kd = 60 against 30), which the matched SMCSPO reproduces "
            f"({_num(u30['rms_error_whole']['smcspo_matched'])} rad). Fig. 16 analogue (hydraulic elbow, lam = 20): "
            f"{_num(h20['rms_error']['smcspo'] * 1e3)} vs {_num(h20['rms_error']['pdsmcspo'] * 1e3)} mrad (whole run "
            f"{_num(h20['rms_error_whole']['smcspo'] * 1e3)} vs {_num(h20['rms_error_whole']['pdsmcspo'] * 1e3)}): "
            f"inside their layer {h20['in_layer']['smcspo']:.0%} / {h20['in_layer']['pdsmcspo']:.0%} of the "
            f"window, where Table 4's laws are the same. On the unit plant at lam = 20, "
            f"SMCSPO leaves its narrower layer (inside {u20['in_layer']['smcspo']:.0%} of the window) and the PD "
            f"law's error is smaller ({_num(u20['rms_error']['pdsmcspo'])} vs {_num(u20['rms_error']['smcspo'])} rad), "
            f"but so is the matched SMCSPO's ({_num(u20['rms_error']['smcspo_matched'])}): the wider layer, not the "
            f"PD surface. Judged on the windowed RMS in both figures' scenarios.")
    g_unit = {f"unit lam = 30, {k}": v for k, v in _gains_of(unit[30], "link").items()}
    g_hyd = {f"elbow lam = 20, {k}": v for k, v in _gains_of(hyd[20], "elbow").items()}
    c1 = Claim("pdsmcspo_smaller_tracking_error",
               "PDSMCSPO tracks a sine under perturbation with a smaller error (Figs. 14, 16)",
               "PD tracking error smaller", classify(paper, matched), ev,
               [_rel(PAPER_DIR / "fig14_sine.toml"), _rel(PAPER_DIR / "fig16_hydraulic_sine_lam20.toml"),
                _rel(PAPER_DIR / "fig14_sine_lam20.toml")], "both", note,
               f"window RMS e: unit {_num(u30['rms_error']['smcspo'], 3)} vs "
               f"{_num(u30['rms_error']['pdsmcspo'], 3)} rad; elbow {_num(h20['rms_error']['smcspo'] * 1e3, 3)} vs "
               f"{_num(h20['rms_error']['pdsmcspo'] * 1e3, 3)} mrad; whole run unit "
               f"{_num(u30['rms_error_whole']['smcspo'], 3)} vs {_num(u30['rms_error_whole']['pdsmcspo'], 3)}",
               ("fig14_sine_error.png", "fig16_17_hydraulic_error.png"), {**g_unit, **g_hyd})
    # ---- larger lambda
    labels = ("smcspo", "pdsmcspo")
    paper_l = all(smaller(n[30]["rms_error"][law], n[20]["rms_error"][law]) for n in (hn, un) for law in labels)
    matched_l = all(smaller(n[30]["rms_error"]["smcspo_matched"], n[20]["rms_error"]["smcspo_matched"])
                    for n in (hn, un))
    ev_l = {}
    for scope, n in (("hydraulic", hn), ("unit", un)):
        for lam in (20, 30):
            for label in ("smcspo", "pdsmcspo", "smcspo_matched"):
                ev_l[f"{scope}_lam{lam}_rms_error_window_{label}_rad"] = n[lam]["rms_error"][label]
                ev_l[f"{scope}_lam{lam}_rms_error_whole_{label}_rad"] = n[lam]["rms_error_whole"][label]
    note_l = (f"Windowed RMS error (t >= {SINE_WINDOW:g} s), lam = 20 -> 30. Hydraulic elbow (Figs. 16-17 analogue): "
              f"SMCSPO {_num(hn[20]['rms_error']['smcspo'] * 1e3, 3)} -> "
              f"{_num(hn[30]['rms_error']['smcspo'] * 1e3, 3)} mrad, PDSMCSPO "
              f"{_num(hn[20]['rms_error']['pdsmcspo'] * 1e3, 3)} -> {_num(hn[30]['rms_error']['pdsmcspo'] * 1e3, 3)} "
              f"mrad (whole run {_num(hn[20]['rms_error_whole']['pdsmcspo'] * 1e3, 3)} -> "
              f"{_num(hn[30]['rms_error_whole']['pdsmcspo'] * 1e3, 3)}). Unit plant sine: SMCSPO "
              f"{_num(un[20]['rms_error']['smcspo'], 3)} -> {_num(un[30]['rms_error']['smcspo'], 3)} rad, PDSMCSPO "
              f"{_num(un[20]['rms_error']['pdsmcspo'], 3)} -> {_num(un[30]['rms_error']['pdsmcspo'], 3)} rad. "
              f"'Reduces' = smaller by more than {MARGIN:.0%} for both laws in both scenarios (the matched SMCSPO "
              f"judged the same way).")
    c2 = Claim("larger_lambda_smaller_error",
               "raising lam from 20 to 30 reduces the tracking error of both (Figs. 16-17)",
               "lam 20 -> 30 lowers both errors", classify(paper_l, matched_l), ev_l,
               [_rel(PAPER_DIR / "fig16_hydraulic_sine_lam20.toml"),
                _rel(PAPER_DIR / "fig17_hydraulic_sine_lam30.toml"),
                _rel(PAPER_DIR / "fig14_sine_lam20.toml"), _rel(PAPER_DIR / "fig14_sine.toml")], "both", note_l,
               f"elbow PDSMCSPO {_num(hn[20]['rms_error']['pdsmcspo'] * 1e3, 3)} -> "
               f"{_num(hn[30]['rms_error']['pdsmcspo'] * 1e3, 3)} mrad, SMCSPO "
               f"{_num(hn[20]['rms_error']['smcspo'] * 1e3, 3)} -> {_num(hn[30]['rms_error']['smcspo'] * 1e3, 3)}; "
               f"unit SMCSPO {_num(un[20]['rms_error']['smcspo'], 2)} -> {_num(un[30]['rms_error']['smcspo'], 2)} rad",
               ("fig16_17_hydraulic_error.png",),
               {**{f"elbow lam = {lam}, {k}": v for lam in (20, 30) for k, v in _gains_of(hyd[lam], "elbow").items()},
                **{f"unit lam = {lam}, {k}": v for lam in (20, 30) for k, v in _gains_of(unit[lam], "link").items()}})
    return c1, c2, un[30]


# ============================================================================================ figures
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


def _figures(out: Path, figs: dict, plan: Plan) -> None:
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


# ============================================================================================ report.md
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
  PDSMC "chatters less" in a setting when SMC switches there and PDSMC's TV(u) is smaller by the margin; the
  paper gives neither eps_c nor the period, so the claim holds if it holds in one of the four settings.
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
  -> trace); the verdicts are computed from them by `hydrosim/studies/report.py`; runs are deterministic."""


def _md_table(rows: Sequence[Sequence[str]]) -> str:
    head, *body = rows
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in body]
    return "\n".join(lines)


def _markdown(claims: Mapping[str, Claim], plan: Plan, wall: float, runs: int, sim_s: float) -> str:
    mode = "quick" if plan.quick else "full"
    cmd = "hydrosim report --quick" if plan.quick else "hydrosim report --out docs/report"
    out = [f"# The paper's claims, tested in hydrosim ({mode} report)", "",
           "*PDSMCSPO* (sliding mode control with a PD sliding surface and a sliding perturbation observer) against "
           "SMCSPO, SMC and PDSMC: each claim of the paper run through the testbed and judged by the rules below. "
           f"Regenerate with `{cmd}` (or `python -c \"from hydrosim.studies.report import generate; "
           f"generate('docs/report')\"`); scenarios in `scenarios/paper/`, the corrected laws of "
           "`paper_corrections.md` in `controllers/`.", "", "## Summary", ""]
    rows = [("claim", "the paper says", "verdict", "key numbers")]
    for cid, c in claims.items():
        rows.append((f"[`{cid}`](#{cid})", c.paper, f"**{c.verdict}**", c.key))
    out += [_md_table(rows), "",
            "Verdicts: `holds`; `holds_only_unmatched` (holds with the paper's gains, not against the matched "
            "conventional law); `does_not_hold`; `not_testable`.", "",
            "## How claims are judged", "", _rules(plan), "", "## Unit conventions", "", UNITS]
    for cid, c in claims.items():
        out += [f"## {cid}", "", f"<a id=\"{cid}\"></a>", "", f"**Claim:** {c.statement}", "",
                f"**Verdict: `{c.verdict}`** (gains: {c.gains})", ""]
        for fig in c.figures:
            out += [f"![{fig}]({fig})", ""]
        out += ["**Scenarios:** " + ", ".join(f"`{s}`" for s in c.scenarios), "", "**Gains used:**", ""]
        out += [_md_table([("run", "gains"), *((k, v) for k, v in c.gains_used.items())]), ""]
        out += [c.note, ""]
        if c.evidence_table:
            out += [_md_table(c.evidence_table), ""]
        ev = _finite_evidence(c.evidence)
        out += ["<details><summary>evidence (claims.json)</summary>", "",
                _md_table([("name", "value"), *((k, f"{v:.6g}") for k, v in ev.items())]), "", "</details>", ""]
    out += ["## Files", "",
            "`claims.json` (the verdicts and their numbers), `bode_points.json` (every measured frequency-response "
            "point beside its analytic value), the figures above, and `recordings/` (one Rerun recording per "
            "scenario, the runs overlaid under their labels: `hydrosim view <file>.rrd`; not committed).", "",
            f"Generated in {wall:.0f} s wall time ({runs} runs, {sim_s:.0f} s simulated), {mode} settings."]
    return "\n".join(out) + "\n"


# ============================================================================================ generate
def generate(out: str | Path = DEFAULT_OUT, quick: bool = False, *, record: bool = True) -> dict:
    """Run every claim's scenarios, judge them, and write the report to ``out``; return the claims.json doc.

    ``quick``: fewer frequencies, shorter fits and searches (every claim still produced). ``record``: write
    the Rerun recordings (``recordings/``). ``out`` is replaced whole or left as it was. A path that is a file
    raises :class:`~hydrosim.errors.InputError`.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError("--out", str(out), "expected a directory path, but a file is there")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise InputError("--out", str(out), "expected a directory path, but a parent is a file") from None
    t0 = time.perf_counter()
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
    tmp.chmod(0o755)
    try:
        plan = Plan.make(bool(quick))
        runner = _Runner(tmp, plan, record)
        figs: dict = {}
        made: dict[str, Claim] = {}
        for c in (_chattering(runner, figs), _switching_gain(runner, figs), *_surface_bode(runner, figs),
                  _spo(runner, figs)):
            made[c.id] = c
        track, lam, sine = _tracking(runner, figs)
        step, surface = _step(runner, figs)
        surf_att, err_att = _spo_laws_bode(runner, figs, sine)
        for c in (surf_att, err_att, step, surface, track, lam):
            made[c.id] = c
        claims = {cid: made[cid] for cid in CLAIM_IDS}
        _figures(tmp, figs, plan)
        doc = {"claims": {cid: c.doc() for cid, c in claims.items()},
               "meta": {"quick": plan.quick, "margin": MARGIN, "bode_tolerance_db": BODE_TOL_DB,
                        "affect_db": AFFECT_DB, "chatter_window_s": list(CHATTER_WINDOW),
                        "sine_window_from_s": SINE_WINDOW, "runs": runner.runs}}
        (tmp / "claims.json").write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n", encoding="utf-8")
        bode = {fig: {label: {**s, "points": [{k: (float(v) if isinstance(v, float | int) else v) for k, v in p.items()}
                                              for p in s["points"]]}
                      for label, s in series.items()} for fig, series in runner.bode.items()}
        (tmp / "bode_points.json").write_text(json.dumps(bode, indent=2, allow_nan=False) + "\n", encoding="utf-8")
        wall = time.perf_counter() - t0
        (tmp / "report.md").write_text(_markdown(claims, plan, wall, runner.runs, runner.sim_s), encoding="utf-8")
        _replace_dir(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return doc


def main_report(args: Any = None, **kwargs) -> int:
    """The ``hydrosim report [--out DIR] [--quick]`` command: ``args`` an argparse namespace (``out``,
    ``quick``) or keyword arguments. Prints the summary, returns the exit status (0). InputError (out is a
    file) propagates, for the command line's exit status 2."""
    values = dict(vars(args)) if args is not None else {}
    values.update(kwargs)
    out = values.get("out") or DEFAULT_OUT
    t0 = time.perf_counter()
    doc = generate(out, quick=bool(values.get("quick", False)))
    width = max(len(c) for c in doc["claims"])
    for cid, c in doc["claims"].items():
        print(f"{cid.ljust(width)}  {c['verdict']}")
    print(f"report: {Path(out) / 'report.md'} ({time.perf_counter() - t0:.0f} s)")
    return 0


__all__ = ["CLAIM_IDS", "VERDICTS", "generate", "main_report"]
