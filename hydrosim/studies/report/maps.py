"""Verdict maps: every claim's verdict over a grid of what the paper leaves unstated.

The paper states one point of parameters for none of its claims: not the boundary layer of Table 2, the
control period, the disturbance's amplitude and frequencies, the window a tracking error is taken over, nor
(for the experiment) the observer design actually used. A verdict at one point is therefore only an
example. Here each claim is judged at every point of a grid of those parameters, with the same judging
rules as the headline (:mod:`~hydrosim.studies.report.claims`: the 5 % margin, the matched conventional
law), and claims.json gets, per claim, its grid, the share of the grid where each verdict holds, its
margin to flipping at the headline point and a headline text naming the region.

The grid points are cases run in parallel through the sweep package's executor
(:func:`hydrosim.studies.sweep.process_pool`, forkserver workers with the kernels compiled); each case is a
call of :func:`run_point` (a top-level function of plain data: scenario name, joint, PD law, key-path
overrides, the measure) that runs the conventional law, the PD law and the matched conventional law
(:func:`hydrosim.studies.compare.compare_scenarios`) and returns numbers. Judging is done here, in the
parent process, from those numbers.

Windows (the same rule for every windowed measure): ``whole`` is the whole run, ``after`` is the second
half of the run, t >= duration/2 (after the transient). Step and surface claims are measured on the
whole run by their definition (settling and reaching times). Chattering is measured without a
sign-change gate, by three criteria that can each fail: the total variation of u per second (``tv``), the
RMS of u above 50 Hz (``hf``) and the peak-to-peak of that high-passed u (``ripple``); a value below
:data:`CHATTER_FLOOR` of the peak torque counts as the floor (no chattering to be less of).
"""

from __future__ import annotations

import itertools
import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hydrosim.studies.report.bode import eq48, fit_first_order, phasor
from hydrosim.studies.report.claims import HOLD_BAND, MARGIN, MARGIN_DB, SURFACE_BAND, classify, smaller
from hydrosim.studies.report.signals import settle_time, total_variation_per_s, window

HF_CUTOFF_HZ = 50.0
"""Hz: chattering power is the part of u above this frequency (the step's own transient is below 5 Hz)."""
CHATTER_FLOOR = 1e-3
"""A chattering measure below 1e-3 of the run's peak |u| (N m; N m/s for the total variation) counts as that
floor: two runs that both sit below it do not chatter, and neither chatters 'less'."""
WINDOWS = ("whole", "after")
"""Evaluation windows: the whole run, and its second half (t >= duration/2, after the transient)."""
BODE_TOL_DB = 0.5
DC_OMEGA = 5.0
TABLE3 = (50.0, 300.0, 1000.0)


# ---------------------------------------------------------------------------------------------- worker side
def _runs(payload: Mapping[str, Any]) -> dict:
    """label -> trace of the conventional, PD and matched conventional law (or the one law ``only``)."""
    from hydrosim.api import run_scenario
    from hydrosim.core.scenario import load
    from hydrosim.studies.compare import MATCHED, compare_scenarios
    from hydrosim.studies.report.runs import PAPER_DIR

    base = load(PAPER_DIR / f"{payload['scenario']}.toml", dict(payload.get("overrides", {})))
    joint, pd = payload["joint"], payload["pd"]
    if payload.get("only"):
        scs = {payload["only"]: base.replace({}, controllers={joint: payload["only"]})}
    else:
        scs = compare_scenarios(base, joint, [MATCHED[pd], pd], matched=True)
    out = {}
    for label, sc in scs.items():
        r = run_scenario(sc, record=False)
        if r.trace.status != "complete":
            raise RuntimeError(f"{sc.name} ({label}): {r.trace.status}: {r.trace.message}")
        out[label] = r.trace
    return out


def _hf(t: np.ndarray, u: np.ndarray, cutoff_hz: float) -> tuple[float, float]:
    """(RMS, peak-to-peak) of u above ``cutoff_hz`` (FFT mask of the mean-removed u)."""
    x = u - np.mean(u)
    n = len(x)
    if n < 4:
        return 0.0, 0.0
    dt = float(np.median(np.diff(t)))
    spec = np.fft.rfft(x)
    f = np.fft.rfftfreq(n, dt)
    spec[f <= cutoff_hz] = 0.0
    high = np.fft.irfft(spec, n)
    return float(np.sqrt(np.mean(high ** 2))), float(np.ptp(high))


def _windows(t: np.ndarray) -> dict[str, np.ndarray]:
    return {"whole": np.ones_like(t, dtype=bool), "after": window(t, 0.5 * (t[0] + t[-1]))}


def _m_chatter(payload) -> dict:
    out = {}
    for label, tr in _runs(payload).items():
        j = payload["joint"]
        u, e = tr.col(j, "u"), tr.col(j, "error")
        for w, m in _windows(tr.t).items():
            hf, pp = _hf(tr.t[m], u[m], HF_CUTOFF_HZ)
            out[f"{label}.{w}.tv"] = total_variation_per_s(tr.t[m], u[m])
            out[f"{label}.{w}.hf"] = hf
            out[f"{label}.{w}.ripple"] = pp
            out[f"{label}.{w}.mean_abs_e"] = float(np.mean(np.abs(e[m])))
        out[f"{label}.u_peak"] = float(np.max(np.abs(u)))
    return out


def _m_gain(payload) -> dict:
    """Bisection of the smallest switching gain that holds the step (|e| <= HOLD_BAND over the last 0.5 s)."""
    from hydrosim.api import run_scenario
    from hydrosim.core.scenario import load
    from hydrosim.studies.report.runs import PAPER_DIR

    base = load(PAPER_DIR / f"{payload['scenario']}.toml", dict(payload.get("overrides", {})))
    j = payload["joint"]
    hi0 = float(payload["opts"]["k_hi"])

    def holds(law, k):
        tr = run_scenario(base.replace({f"joints.{j}.gains.K": float(k)}, controllers={j: law}), record=False).trace
        last = window(tr.t, tr.t[-1] - 0.5)
        return tr.status == "complete" and float(np.max(np.abs(tr.col(j, "error")[last]))) <= HOLD_BAND

    out = {}
    for law in (payload["opts"]["conv"], payload["pd"]):
        if not holds(law, hi0):
            out[f"{law}.K_min"] = math.nan
            continue
        lo, hi = 0.0, hi0
        for _ in range(int(payload["opts"]["iterations"])):
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if holds(law, mid) else (mid, hi)
        out[f"{law}.K_min"] = hi
    return out


def _bode_point(sc, joint: str, omega: float, ts: float, settle: float, signals: Sequence[str],
                min_periods: int, min_fit: float) -> dict[str, complex]:
    from hydrosim.api import run_scenario

    period = 2.0 * math.pi / omega
    n = max(min_periods, math.ceil(min_fit / period))
    physics = min(1e-4, ts)
    sc = sc.replace({"duration": round(settle + n * period, 6), "physics_dt": physics,
                     f"joints.{joint}.control_dt": ts, f"joints.{joint}.disturbance.omega": float(omega)})
    tr = run_scenario(sc, record=False).trace
    if tr.status != "complete":
        raise RuntimeError(f"{sc.name}: {tr.status}: {tr.message}")
    m = window(tr.t, tr.t[-1] + ts - n * period)
    J = float(sc.plant_params.get("J", 1.0))
    psi = phasor(tr.t[m], tr.col(joint, "disturbance")[m] / J, omega)
    return {s: phasor(tr.t[m], tr.col(joint, s)[m], omega) / psi for s in signals}


def _m_bode(payload) -> dict:
    from hydrosim.core.scenario import load
    from hydrosim.studies.compare import MATCHED, compare_scenarios
    from hydrosim.studies.report.runs import PAPER_DIR

    o = payload["opts"]
    base = load(PAPER_DIR / f"{payload['scenario']}.toml", dict(payload.get("overrides", {})))
    j, pd = payload["joint"], payload["pd"]
    scs = ({payload["only"]: base} if payload.get("only") else
           compare_scenarios(base, j, [MATCHED[pd], pd], matched=True))
    out = {}
    for label, sc in scs.items():
        for omega in o["omegas"]:
            g = _bode_point(sc, j, float(omega), float(o["ts"]), float(o["settle"]), o["signals"],
                            int(o["min_periods"]), float(o["min_fit"]))
            for s, v in g.items():
                out[_key(label, s, omega)] = 20.0 * math.log10(max(abs(v), 1e-300))
    return out


def _key(label: str, signal: str, omega: float) -> str:
    """The metric name of a measured gain (dB): ``label|signal|omega``."""
    return f"{label}|{signal}|{float(omega)!r}"


def _m_step(payload) -> dict:
    out = {}
    for label, tr in _runs(payload).items():
        j = payload["joint"]
        e = tr.col(j, "error")
        s = tr.col(j, "s_over_kd")
        out[f"{label}.settle"] = settle_time(tr.t, e, 0.02 * abs(float(e[0])) if e[0] != 0 else 0.02)
        out[f"{label}.reach"] = settle_time(tr.t, s, SURFACE_BAND * abs(float(s[0])) if s[0] != 0 else SURFACE_BAND)
        out[f"{label}.u_peak"] = float(np.max(np.abs(tr.col(j, "u"))))
    return out


def _m_track(payload) -> dict:
    out = {}
    for label, tr in _runs(payload).items():
        e = tr.col(payload["joint"], "error")
        for w, m in _windows(tr.t).items():
            out[f"{label}.{w}.rms_e"] = float(np.sqrt(np.mean(e[m] ** 2)))
    return out


def _m_outcome(payload) -> dict:
    """Each law's run, whatever its end: status, RMS and peak error (whole, after), the disturbance estimate's
    bias (mean of D_hat - D after the transient, where D is the scenario's own disturbance); the overlaid
    Rerun recording written to ``payload["record"]`` if given."""
    from hydrosim.api import run_scenario
    from hydrosim.core.scenario import load
    from hydrosim.studies.compare import MATCHED, compare_scenarios
    from hydrosim.studies.report.runs import PAPER_DIR

    base = load(PAPER_DIR / f"{payload['scenario']}.toml", dict(payload.get("overrides", {})))
    joint, pd = payload["joint"], payload["pd"]
    labels = payload.get("labels")
    scs = compare_scenarios(base, joint, [MATCHED[pd], pd], matched=True)
    out, traces = {}, {}
    for label, sc in scs.items():
        if labels and label not in labels:
            continue
        tr = run_scenario(sc, record=False).trace
        traces[label] = tr
        out[f"{label}.complete"] = 1.0 if tr.status == "complete" else 0.0
        out[f"{label}.t_end"] = float(tr.t[-1]) if len(tr.t) else 0.0
        e = tr.col(joint, "error")
        for w, m in _windows(tr.t).items():
            out[f"{label}.{w}.rms_e"] = float(np.sqrt(np.mean(e[m] ** 2))) if np.any(m) else math.nan
            out[f"{label}.{w}.max_e"] = float(np.max(np.abs(e[m]))) if np.any(m) else math.nan
        m = _windows(tr.t)["after"]
        if "ctrl_in_layer" in tr.signals(joint):
            out[f"{label}.in_layer_fraction"] = float(np.mean(tr.col(joint, "ctrl_in_layer")))
        d = tr.col(joint, "disturbance")
        if np.any(d != 0.0) and "D_hat" in tr.signals(joint):
            out[f"{label}.D_hat_bias"] = float(np.mean(tr.col(joint, "D_hat")[m] - d[m]))
            out[f"{label}.D_mean"] = float(np.mean(d[m]))
    if payload.get("record"):
        try:
            from hydrosim.outputs.recording import write_recording

            write_recording(payload["record"], traces)
        except Exception as exc:  # noqa: BLE001 - a recording that cannot be written does not lose the numbers
            out["recording_error"] = f"{type(exc).__name__}: {exc}"
    return out


MEASURES: dict[str, Callable[[Mapping[str, Any]], dict]] = {
    "chatter": _m_chatter, "gain": _m_gain, "bode": _m_bode, "step": _m_step, "track": _m_track,
    "outcome": _m_outcome}


def run_point(payload: Mapping[str, Any]) -> dict:
    """One grid point in a worker: ``{"metrics": {...}}`` or ``{"error": text}`` (never raises)."""
    try:
        return {"metrics": MEASURES[payload["kind"]](payload)}
    except Exception as exc:  # noqa: BLE001 - a failing point is data (its verdict is 'failed')
        return {"error": f"{type(exc).__name__}: {exc}"}


# ---------------------------------------------------------------------------------------------- the grids
@dataclass
class Group:
    """A grid of cases of one scenario, and the claims judged from it."""

    name: str
    scenario: str
    joint: str
    pd: str
    kind: str
    axes: dict  # axis -> values (the run axes)
    overrides: Callable[[dict], dict]  # point -> key-path overrides
    opts: Callable[[dict], dict] = field(default=lambda p: {})
    only: str | None = None
    scenario_of: Callable[[dict], str] | None = None
    joint_of: Callable[[dict], str] | None = None

    def points(self) -> list[dict]:
        keys = list(self.axes)
        return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*self.axes.values())]

    def payload(self, point: dict) -> dict:
        return {"scenario": self.scenario_of(point) if self.scenario_of else self.scenario,
                "joint": self.joint_of(point) if self.joint_of else self.joint, "pd": self.pd, "kind": self.kind,
                "overrides": self.overrides(point), "opts": self.opts(point), "only": self.only}


def _both(joint: str, pd: str, key: str, value) -> dict:
    """A gain set for both laws (the scenario's controller and the PD law's gains_for table)."""
    return {f"joints.{joint}.gains.{key}": value, f"joints.{joint}.gains_for.{pd}.{key}": value}


def _ts(joint: str, ts: float) -> dict:
    return {f"joints.{joint}.control_dt": ts, "physics_dt": min(1e-3, ts)}


def groups(quick: bool) -> list[Group]:
    """The grids of a report (``quick``: a few points of each)."""
    q = quick
    chatter = Group(
        "chatter", "table2_step", "link", "pdsmc", "chatter",
        {"eps_c": (0.0, 0.2, 1.0) if q else (0.0, 0.01, 0.02, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 1.0, 2.0),
         "Ts": (1e-3,) if q else (1e-3, 5e-4, 1e-4), "D": (500.0,) if q else (250.0, 500.0, 1000.0)},
        lambda p: {**_both("link", "pdsmc", "eps_c", p["eps_c"]), **_ts("link", p["Ts"]),
                   "joints.link.disturbance.value": p["D"]})
    gain = Group(
        "gain", "table2_step", "link", "pdsmc", "gain",
        {"D": (500.0,) if q else (250.0, 500.0, 1000.0), "Ts": (1e-3,) if q else (1e-3, 1e-4)},
        lambda p: {**_ts("link", p["Ts"]), "joints.link.disturbance.value": p["D"]},
        lambda p: {"k_hi": 2.2 * p["D"], "iterations": 6 if q else 9, "conv": "smc"})
    surface = Group(
        "surface_bode", "fig08_surface_bode", "link", "pdsmc", "bode",
        {"eps_c": (1.0,) if q else (0.5, 1.0, 2.0), "Ts": (1e-4,) if q else (1e-4, 1e-3)},
        lambda p: _both("link", "pdsmc", "eps_c", p["eps_c"]),
        lambda p: {"omegas": (DC_OMEGA, *TABLE3) if q else (DC_OMEGA, 50.0, 150.0, 300.0, 600.0, 1000.0),
                   "ts": p["Ts"], "settle": 0.2, "signals": ("s_over_kd",), "min_periods": 2 if q else 4,
                   "min_fit": 0.3 if q else 0.5})
    spo = Group(
        "spo", "fig03_spo_bode", "link", "pdsmcspo", "bode",
        {"plant": ("unit",) if q else ("unit", "table1_paper", "table1_plant_aware"),
         "lam": (30.0,) if q else (20.0, 30.0, 50.0), "Ts": (1e-3,) if q else (1e-3, 1e-4)},
        lambda p: {"joints.link.gains.lam": p["lam"], "joints.link.control_dt": p["Ts"],
                   **({"joints.link.gains.design": "plant-aware"} if p["plant"] == "table1_plant_aware" else {})},
        lambda p: {"omegas": (p["lam"] / 3.0, p["lam"], 3.0 * p["lam"]), "ts": p["Ts"],
                   "settle": 3.0 if p["plant"] == "table1_paper" else max(0.5, 12.0 / p["lam"]),
                   "signals": ("psi_hat",), "min_periods": 2 if q else 4, "min_fit": 0.3 if q else 0.5},
        only="smcspo", scenario_of=lambda p: "fig03_spo_bode" if p["plant"] == "unit" else "fig03_spo_bode_table1")
    spo_laws = Group(
        "spo_laws", "fig04_05_spo_bode", "link", "pdsmcspo", "bode",
        {"lam": (30.0,) if q else (20.0, 30.0), "D": (5.0,) if q else (5.0, 50.0, 200.0),
         "Ts": (1e-3,) if q else (1e-3, 1e-4)},
        lambda p: {**_both("link", "pdsmcspo", "lam", p["lam"]), "joints.link.disturbance.amplitude": p["D"]},
        lambda p: {"omegas": (3.0, 30.0), "ts": p["Ts"], "settle": 1.0, "signals": ("s_over_kd", "error"),
                   "min_periods": 2 if q else 4, "min_fit": 0.3 if q else 0.5})
    step = Group(
        "step", "table4_step", "link", "pdsmcspo", "step",
        {"lam": (30.0,) if q else (20.0, 30.0, 50.0), "eps_c": (1.0,) if q else (0.5, 1.0, 2.0),
         "Ts": (1e-3,) if q else (1e-3, 1e-4)},
        lambda p: {**_both("link", "pdsmcspo", "lam", p["lam"]), **_both("link", "pdsmcspo", "eps_c", p["eps_c"]),
                   **_ts("link", p["Ts"])})
    track = Group(
        "track", "fig14_sine", "link", "pdsmcspo", "track",
        {"plant": ("unit",) if q else ("unit", "unit_J1.3", "elbow_plant_aware", "elbow_paper"),
         "lam": (20.0, 30.0), "A": (10.0,) if q else (10.0, 30.0, 60.0),
         "w": ("2,5",) if q else ("2,5", "5,20", "10,40")},
        _track_overrides(q), scenario_of=_track_scenario,
        joint_of=lambda p: "elbow" if "elbow" in p["plant"] else "link")
    return [chatter, gain, surface, spo, spo_laws, step, track]


PRINTED_CASES = {
    # name -> (scenario, joint, printed forms, extra overrides)
    "unit_corrected": ("fig14_sine", "link", (), {}),
    "unit_eq11": ("fig14_sine", "link", ("eq11",), {}),
    "unit_eq24": ("fig14_sine", "link", ("eq24",), {}),
    "unit_eps0_0.05_corrected": ("fig14_sine", "link", (), {"eps0": 0.05}),
    "unit_eps0_0.05_eq24": ("fig14_sine", "link", ("eq24",), {"eps0": 0.05}),
    "unit_eq47": ("fig14_sine", "link", ("eq47",), {}),
    "elbow_paper_corrected": ("elbow_table4_paper_observer", "elbow", (), {}),
    "elbow_paper_eq47": ("elbow_table4_paper_observer", "elbow", ("eq47",), {}),
    "elbow_paper_eq11": ("elbow_table4_paper_observer", "elbow", ("eq11",), {}),
}
"""The printed forms tried: each correction switched off alone (``printed`` gain), on the unit-plant sine
(Fig. 14, D = 100 + 10 sin 2t + 10 cos 5t, lam = 30) and on the hydraulic elbow with the paper's observer."""


def printed_group(quick: bool) -> Group:
    names = tuple(PRINTED_CASES) if not quick else ("unit_corrected", "unit_eq11", "unit_eq47")

    def over(p):
        sc, joint, printed, extra = PRINTED_CASES[p["case"]]
        out = _both(joint, "pdsmcspo", "printed", list(printed))
        for k, v in extra.items():
            out.update(_both(joint, "pdsmcspo", k, v))
        return out

    return Group("printed", "fig14_sine", "link", "pdsmcspo", "outcome", {"case": names}, over,
                 scenario_of=lambda p: PRINTED_CASES[p["case"]][0], joint_of=lambda p: PRINTED_CASES[p["case"]][1])


STRESS = {
    # name -> overrides on the elbow (the experiment's analogue); values in SI units
    "none": {},
    "payload_100kg": {"joints.elbow.faults": [{"kind": "payload", "start": 0.0, "value": 100.0}]},
    "friction_x3": {"joints.elbow.faults": [{"kind": "friction", "start": 0.0, "value": 3.0}]},
    "supply_drop_to_60pct": {"joints.elbow.faults": [{"kind": "supply_drop", "start": 2.0, "value": 0.6}]},
    "noise_1mrad": {"joints.elbow.sensor.noise_sd": 1e-3},
    "quantization_2mrad": {"joints.elbow.sensor.quantization": 2e-3},
    "valve_overlap_2pct": {"joints.elbow.actuator.underlap": -0.02},
    "delay_1_sample": {"joints.elbow.computation_delay": 1},
    "overlap_and_delay": {"joints.elbow.actuator.underlap": -0.02, "joints.elbow.computation_delay": 1},
    "narrow_layer_eps_c_0.01": {**_both("elbow", "pdsmcspo", "eps_c", 0.01)},
}
"""The stress search for a regime where PDSMCSPO's error is smaller than SMCSPO's (Fig. 16's shape)."""


def stress_group(quick: bool, record_dir=None) -> Group:
    names = tuple(STRESS) if not quick else ("none", "delay_1_sample")
    designs = ("paper", "plant-aware") if not quick else ("paper",)

    def over(p):
        return {**STRESS[p["stress"]], **_both("elbow", "pdsmcspo", "design", p["design"])}

    g = Group("stress", "elbow_table4_paper_observer", "elbow", "pdsmcspo", "outcome",
              {"stress": names, "design": designs}, over)
    if record_dir is not None:
        base_payload = g.payload

        def payload(point):
            d = base_payload(point)
            d["record"] = str(record_dir / f"stress_{point['stress']}_{point['design']}.rrd")
            return d

        g.payload = payload  # type: ignore[method-assign]
    return g


def _track_scenario(p: dict) -> str:
    if "elbow" in p["plant"]:
        return "fig16_hydraulic_sine_lam20"
    return "fig14_sine"


def _track_overrides(quick: bool) -> Callable[[dict], dict]:
    def over(p: dict) -> dict:
        if "elbow" in p["plant"]:  # the hydraulic elbow: lam and the observer design; no added disturbance
            design = "paper" if p["plant"] == "elbow_paper" else "plant-aware"
            return {**_both("elbow", "pdsmcspo", "lam", p["lam"]), **_both("elbow", "pdsmcspo", "design", design)}
        w1, w2 = (float(x) for x in p["w"].split(","))
        out = {**_both("link", "pdsmcspo", "lam", p["lam"]),
               "joints.link.disturbance.terms.1.amplitude": p["A"], "joints.link.disturbance.terms.1.omega": w1,
               "joints.link.disturbance.terms.2.amplitude": p["A"], "joints.link.disturbance.terms.2.omega": w2}
        if p["plant"] == "unit_J1.3":
            out["plant.J"] = 1.3  # the simulated plant only: the laws keep J = 1 (a model error)
        if quick:
            out["duration"] = 6.0
        return out
    return over


def _skip(group: Group, p: dict) -> bool:
    """Grid points that do not exist: the elbow has no disturbance amplitude or frequency axis."""
    return group.name == "track" and "elbow" in p["plant"] and (p["A"], p["w"]) != (group.axes["A"][0],
                                                                                    group.axes["w"][0])


def run_groups(gs: Sequence[Group], workers: int = 2, progress: bool = True) -> dict[str, list[tuple[dict, dict]]]:
    """Run every group's points (in parallel) -> group name -> [(point, result)]."""
    from hydrosim.studies.sweep import process_pool

    jobs = [(g, p) for g in gs for p in g.points() if not _skip(g, p)]
    out: dict[str, list] = {g.name: [] for g in gs}
    t0 = time.perf_counter()
    with process_pool(max(1, int(workers))) as pool:
        futures = [(g, p, pool.submit(run_point, g.payload(p))) for g, p in jobs]
        for i, (g, p, fut) in enumerate(futures, 1):
            out[g.name].append((p, fut.result()))
            if progress:
                print(f"\rverdict maps: {i}/{len(jobs)} points ({time.perf_counter() - t0:.0f} s)", end="",
                      file=sys.stderr, flush=True)
    if progress:
        print(file=sys.stderr)
    return out


# ---------------------------------------------------------------------------------------------- judging
def _rel_margin(a: float, b: float) -> float:
    """How far 'a smaller than b by the margin' is from flipping: (1 - MARGIN) - a/b (> 0: holds)."""
    if not (math.isfinite(a) and math.isfinite(b)) or b == 0:
        return math.nan
    return (1.0 - MARGIN) - a / b


def _break(omegas, gains) -> float:
    """The break frequency of a first-order low-pass fitted through the gains; nan where the measured response
    is not a first-order low-pass (the fit has no real solution): the claim is then not testable there."""
    try:
        return fit_first_order(omegas, gains)[1]
    except (ValueError, ZeroDivisionError):
        return math.nan


def _judge(paper: bool, matched: bool | None) -> str:
    return classify(paper, matched)


def _cell(point: dict, verdict: str, margin: float, **numbers) -> dict:
    return {"point": dict(point), "verdict": verdict, "margin": float(margin),
            "numbers": {k: float(v) for k, v in numbers.items()}}


def judge(results: Mapping[str, list]) -> dict[str, list[dict]]:
    """claim id -> the grid's cells: axis values, verdict, margin (and the numbers it comes from)."""
    cells: dict[str, list[dict]] = {}
    # chattering: three criteria, two windows
    rows = []
    for p, r in results.get("chatter", []):
        m = r.get("metrics")
        for w in WINDOWS:
            for crit in ("tv", "hf", "ripple"):
                if m is None:
                    rows.append(_cell({**p, "window": w, "criterion": crit}, "failed", math.nan))
                    continue
                a, b, c = m[f"pdsmc.{w}.{crit}"], m[f"smc.{w}.{crit}"], m[f"smc_matched.{w}.{crit}"]
                floor = CHATTER_FLOOR * max(m["smc.u_peak"], m["pdsmc.u_peak"])
                fa, fb, fc = max(a, floor), max(b, floor), max(c, floor)
                rows.append(_cell({**p, "window": w, "criterion": crit}, _judge(smaller(fa, fb), smaller(fa, fc)),
                                  _rel_margin(fa, fb), pdsmc=a, smc=b, smc_matched=c, floor=floor))
    cells["pdsmc_less_chattering"] = rows
    rows = []
    for p, r in results.get("gain", []):
        m = r.get("metrics")
        if m is None:
            rows.append(_cell(p, "failed", math.nan))
            continue
        k, kp = m["smc.K_min"], m["pdsmc.K_min"]
        kd = 0.5
        verdict = (_judge(smaller(kp, k), smaller(kp / kd, k)) if math.isfinite(k) and math.isfinite(kp)
                   else "not_testable")  # no gain up to the search's top holds the step
        rows.append(_cell(p, verdict, _rel_margin(kp, k), K_min=k, Kprime_min=kp, Kprime_min_over_kd=kp / kd))
    cells["pdsmc_smaller_switching_gain"] = rows
    brk, t3 = [], []
    for p, r in results.get("surface_bode", []):
        m = r.get("metrics")
        if m is None:
            brk.append(_cell(p, "failed", math.nan))
            continue
        om = sorted({float(k.split("|")[2]) for k in m if k.startswith("smc|")})
        fit = {lab: _break(om, [10 ** (m[_key(lab, "s_over_kd", w)] / 20) for w in om])
               for lab in ("smc", "pdsmc", "smc_matched")}
        verdict = (_judge(smaller(fit["pdsmc"], fit["smc"]), smaller(fit["pdsmc"], fit["smc_matched"]))
                   if all(math.isfinite(v) for v in fit.values()) else "not_testable")
        brk.append(_cell(p, verdict, _rel_margin(fit["pdsmc"], fit["smc"]), break_smc=fit["smc"],
                         break_pdsmc=fit["pdsmc"], break_smc_matched=fit["smc_matched"]))
        rel = {lab: {w: m[_key(lab, "s_over_kd", w)] - m[_key(lab, "s_over_kd", DC_OMEGA)] for w in TABLE3}
               for lab in ("smc", "pdsmc", "smc_matched")}
        aff = {lab: [rel[lab][w] > -3.0 for w in TABLE3] for lab in rel}
        pattern_pd = aff["smc"] == [True, True, False] and aff["pdsmc"] == [True, False, False]
        pattern_m = aff["smc_matched"] == [True, True, False] and aff["pdsmc"] == [True, False, False]
        # margin of the 3 dB rule: the smallest distance of a Table-3 case from the -3 dB threshold
        m3 = min(abs(rel[lab][w] + 3.0) for lab in ("smc", "pdsmc") for w in TABLE3)
        t3.append(_cell({**p, "rule": "3dB_relative"}, _judge(pattern_pd, pattern_m), m3,
                        smc_300_rel_db=rel["smc"][300.0], pdsmc_300_rel_db=rel["pdsmc"][300.0]))
        # the common scale: at 300 rad/s PD's |s/kd / psi| below SMC's by the margin (Table 3's asymmetry)
        d = m[_key("pdsmc", "s_over_kd", 300.0)] - m[_key("smc", "s_over_kd", 300.0)]
        dm = m[_key("pdsmc", "s_over_kd", 300.0)] - m[_key("smc_matched", "s_over_kd", 300.0)]
        t3.append(_cell({**p, "rule": "common_scale"}, _judge(d < MARGIN_DB, dm < MARGIN_DB), MARGIN_DB - d,
                        pd_minus_smc_300_db=d, pd_minus_matched_300_db=dm))
    cells["pdsmc_lower_break_frequency"] = brk
    cells["table3_frequency_cases"] = t3
    rows = []
    for p, r in results.get("spo", []):
        m = r.get("metrics")
        if m is None:
            rows.append(_cell(p, "failed", math.nan))
            continue
        lam = p["lam"]
        dev = max(abs(v - 20 * math.log10(abs(eq48(1j * float(k.split("|")[2]), lam)))) for k, v in m.items())
        rows.append(_cell(p, _judge(dev <= BODE_TOL_DB, None), BODE_TOL_DB - dev, max_deviation_db=dev))
    cells["spo_estimate_lowpass"] = rows
    surf, err = [], []
    for p, r in results.get("spo_laws", []):
        m = r.get("metrics")
        if m is None:
            surf.append(_cell(p, "failed", math.nan))
            err.append(_cell(p, "failed", math.nan))
            continue
        for sig, out in (("s_over_kd", surf), ("error", err)):
            d = max(m[_key("pdsmcspo", sig, w)] - m[_key("smcspo", sig, w)] for w in (3.0, 30.0))
            dm = max(m[_key("pdsmcspo", sig, w)] - m[_key("smcspo_matched", sig, w)] for w in (3.0, 30.0))
            out.append(_cell(p, _judge(d < MARGIN_DB, dm < MARGIN_DB), MARGIN_DB - d, pd_minus_smc_max_db=d,
                             pd_minus_matched_max_db=dm))
    cells["pdsmcspo_surface_attenuation"] = surf
    cells["pdsmcspo_error_attenuation"] = err
    st, sf = [], []
    for p, r in results.get("step", []):
        m = r.get("metrics")
        if m is None:
            st.append(_cell(p, "failed", math.nan))
            sf.append(_cell(p, "failed", math.nan))
            continue
        for key, out in (("settle", st), ("reach", sf)):
            a, b, c = m[f"pdsmcspo.{key}"], m[f"smcspo.{key}"], m[f"smcspo_matched.{key}"]
            out.append(_cell(p, _judge(smaller(a, b), smaller(a, c)), _rel_margin(a, b), pdsmcspo=a, smcspo=b,
                             smcspo_matched=c))
    cells["pdsmcspo_faster_step"] = st
    cells["pdsmcspo_faster_surface"] = sf
    tr, lam = [], []
    by: dict[tuple, dict] = {}
    for p, r in results.get("track", []):
        by.setdefault(tuple((k, v) for k, v in p.items() if k != "lam"), {})[p["lam"]] = r.get("metrics")
        m = r.get("metrics")
        for w in WINDOWS:
            if m is None:
                tr.append(_cell({**p, "window": w}, "failed", math.nan))
                continue
            a, b, c = (m[f"{lab}.{w}.rms_e"] for lab in ("pdsmcspo", "smcspo", "smcspo_matched"))
            tr.append(_cell({**p, "window": w}, _judge(smaller(a, b), smaller(a, c)), _rel_margin(a, b),
                            pdsmcspo=a, smcspo=b, smcspo_matched=c))
    for key, ms in by.items():
        if not {20.0, 30.0} <= set(ms):
            continue
        for w in WINDOWS:
            point = {**dict(key), "window": w}
            lo, hi = ms[20.0], ms[30.0]
            if lo is None or hi is None:
                lam.append(_cell(point, "failed", math.nan))
                continue
            ok = {lab: smaller(hi[f"{lab}.{w}.rms_e"], lo[f"{lab}.{w}.rms_e"])
                  for lab in ("pdsmcspo", "smcspo", "smcspo_matched")}
            worst = min(_rel_margin(hi[f"{lab}.{w}.rms_e"], lo[f"{lab}.{w}.rms_e"]) for lab in ("pdsmcspo", "smcspo"))
            lam.append(_cell(point, _judge(ok["pdsmcspo"] and ok["smcspo"], ok["smcspo_matched"]), worst,
                             **{f"{lab}_lam20": lo[f"{lab}.{w}.rms_e"] for lab in ("pdsmcspo", "smcspo")},
                             **{f"{lab}_lam30": hi[f"{lab}.{w}.rms_e"] for lab in ("pdsmcspo", "smcspo")}))
    cells["pdsmcspo_smaller_tracking_error"] = tr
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
MARGIN_UNITS = {
    "pdsmc_less_chattering": "(1 - margin) - PD/SMC of the criterion",
    "pdsmc_smaller_switching_gain": "(1 - margin) - K'_min/K_min",
    "pdsmc_lower_break_frequency": "(1 - margin) - break_PD/break_SMC",
    "table3_frequency_cases": "3 dB rule: dB from the -3 dB threshold (closest case); common scale: "
                              "-0.446 dB - (PD - SMC) at 300 rad/s, dB",
    "spo_estimate_lowpass": "0.5 dB - largest deviation from Eq. 48, dB",
    "pdsmcspo_surface_attenuation": "-0.446 dB - largest (PD - SMC) of |s/kd / psi|, dB",
    "pdsmcspo_error_attenuation": "-0.446 dB - largest (PD - SMC) of |e/psi|, dB",
    "pdsmcspo_faster_step": "(1 - margin) - PD/SMC settling time",
    "pdsmcspo_faster_surface": "(1 - margin) - PD/SMC reaching time",
    "pdsmcspo_smaller_tracking_error": "(1 - margin) - PD/SMC RMS error",
    "larger_lambda_smaller_error": "the worse law's (1 - margin) - RMS(lam 30)/RMS(lam 20)",
}


def _fmt(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def region_text(cells: Sequence[dict], verdict: str, list_up_to: int = 6) -> str:
    """Where ``verdict`` occurs: its points if there are at most ``list_up_to``, else the axis values it occurs
    at (axes on which it is not restricted left out; a projection on each axis, not necessarily a box)."""
    hit = [c for c in cells if c["verdict"] == verdict]
    if not hit:
        return "nowhere on the grid"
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


def summarize(cid: str, cells: list[dict]) -> dict:
    """The map entry of a claim for claims.json."""
    if not cells:
        return {"grid": {}, "points": 0, "shares": {}, "headline": "no grid", "cells": []}
    axes = list(cells[0]["point"])
    grid = {a: sorted({c["point"][a] for c in cells}, key=lambda v: (str(type(v)), v)) for a in axes}
    n = len(cells)
    shares = {v: sum(c["verdict"] == v for c in cells) / n for v in sorted({c["verdict"] for c in cells})}
    hp = HEADLINE.get(cid, {})
    head = next((c for c in cells if all(c["point"].get(k) == v for k, v in hp.items())), None)
    hv = head["verdict"] if head else "not_on_grid"
    hm = head["margin"] if head else math.nan
    text = f"{hv} at the headline point ({', '.join(f'{k} = {_fmt(v)}' for k, v in hp.items())})"
    fixed = {k: v for k, v in hp.items() if k in SLICE_AXES}
    part = [c for c in cells if all(c["point"].get(k) == v for k, v in fixed.items())]
    if fixed:
        text += "; with " + ", ".join(f"{k} = {_fmt(v)}" for k, v in fixed.items())
    others = sorted({c["verdict"] for c in part} - {hv})
    if not others:
        text += ": the same on the whole grid" if fixed else "; the same on the whole grid"
    else:
        text += (": " if fixed else "; ") + "; ".join(
            f"{v} {region_text(part, v)} ({sum(c['verdict'] == v for c in part)} of {len(part)} points)"
            for v in others)
    slices = {}
    for c in cells:
        key = ", ".join(f"{k} = {c['point'][k]}" for k in SLICE_AXES if k in c["point"]) or "all"
        slices.setdefault(key, {}).setdefault(c["verdict"], 0)
        slices[key][c["verdict"]] += 1

    def clean(x):
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        return None if isinstance(x, float) and not math.isfinite(x) else x

    return {"grid": grid, "points": n, "shares": shares, "headline_point": hp, "headline_verdict": hv,
            "margin_at_headline": clean(hm), "margin_means": MARGIN_UNITS.get(cid, ""), "headline": text,
            "slices": slices,
            "cells": [clean(c) for c in cells]}


def judge_outcomes(results: Sequence[tuple[dict, dict]], key: str) -> list[dict]:
    """Rows of the printed-form and stress runs: the point, each law's numbers, and whether PD's error is
    smaller than SMCSPO's (paper gains) by the margin, whole run and after the transient."""
    rows = []
    for p, r in results:
        m = r.get("metrics")
        row = {"point": p, "error": r.get("error"),
               "metrics": None if m is None else {k: (v if not isinstance(v, float) or math.isfinite(v) else None)
                                                  for k, v in m.items()}}
        if m is not None:
            for w in WINDOWS:
                a, b = m.get(f"pdsmcspo.{w}.rms_e", math.nan), m.get(f"smcspo.{w}.rms_e", math.nan)
                c = m.get(f"smcspo_matched.{w}.rms_e", math.nan)
                row[f"pd_smaller_{w}"] = bool(smaller(a, b)) if math.isfinite(a) and math.isfinite(b) else None
                row[f"pd_smaller_than_matched_{w}"] = (bool(smaller(a, c)) if math.isfinite(a) and math.isfinite(c)
                                                       else None)
        rows.append(row)
    return rows


def verdict_maps(quick: bool, workers: int = 2, progress: bool = True, record_dir=None) -> dict:
    """Run the grids, the printed forms and the stress search, and judge them: ``{"maps": claim id -> map
    entry, "printed": rows, "stress": rows, "points": number of grid points}``."""
    gs = [*groups(quick), printed_group(quick), stress_group(quick, record_dir)]
    results = run_groups(gs, workers, progress)
    cells = judge(results)
    return {"maps": {cid: summarize(cid, c) for cid, c in cells.items()},
            "printed": judge_outcomes(results["printed"], "printed"),
            "stress": judge_outcomes(results["stress"], "stress"),
            "points": sum(len(v) for v in results.values())}
