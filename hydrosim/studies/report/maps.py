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
parent process, from those numbers (:mod:`~hydrosim.studies.report.mapjudge`).

Windows: ``whole`` is the whole run, ``after`` is the claim's own window, the one its headline verdict is
judged on (:data:`~hydrosim.studies.report.claims.CHATTER_WINDOW` from 0.5 s for chattering,
:data:`~hydrosim.studies.report.claims.SINE_WINDOW` from 2 s for tracking and the outcome rows): one window rule
for headline and map. Step and surface claims are measured on the whole run by their definition (settling and
reaching times). Every cell is judged by the claim's rule (:data:`~hydrosim.studies.report.rules.RULES`), the
same function its headline calls; cells the claim does not speak of are ``outside_domain``
(:func:`~hydrosim.studies.report.rules.domain`), shown and left out of the shares. Chattering is measured without a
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

from hydrosim.studies.report.bode import phasor
from hydrosim.studies.report.claims import CHATTER_WINDOW, SINE_WINDOW, SURFACE_BAND, smallest_holding_gain, step_held
from hydrosim.studies.report.signals import settle_time, total_variation_per_s, window

HF_CUTOFF_HZ = 50.0
"""Hz: chattering power is the part of u above this frequency (the step's own transient is below 5 Hz)."""
WINDOWS = ("whole", "after")
"""Evaluation windows: the whole run, and the claim's own window after the transient (the headline's)."""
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


def _windows(t: np.ndarray, after: float) -> dict[str, np.ndarray]:
    """``whole``, and ``after``: t >= ``after`` (the claim's window, the same as its headline's)."""
    return {"whole": np.ones_like(t, dtype=bool), "after": window(t, after)}


def _switch_gain(payload) -> float:
    """The switching acceleration both laws command outside the layer (rad/s^2): K, and K'/kd for a PD law
    (the same on Table 2's matched pair); the smaller of the two."""
    from hydrosim.core.scenario import load
    from hydrosim.studies.compare import MATCHED, compare_scenarios
    from hydrosim.studies.report.runs import PAPER_DIR

    base = load(PAPER_DIR / f"{payload['scenario']}.toml", dict(payload.get("overrides", {})))
    j = payload["joint"]
    scs = compare_scenarios(base, j, [MATCHED[payload["pd"]], payload["pd"]], matched=False)
    return min(float(sc.joint(j).gains.K) / float(getattr(sc.joint(j).gains, "kd", 1.0)) for sc in scs.values())


def _m_chatter(payload) -> dict:
    out = {}
    for label, tr in _runs(payload).items():
        j = payload["joint"]
        u, e = tr.col(j, "u"), tr.col(j, "error")
        for w, m in _windows(tr.t, CHATTER_WINDOW[0]).items():
            hf, pp = _hf(tr.t[m], u[m], HF_CUTOFF_HZ)
            out[f"{label}.{w}.tv"] = total_variation_per_s(tr.t[m], u[m])
            out[f"{label}.{w}.hf"] = hf
            out[f"{label}.{w}.ripple"] = pp
            out[f"{label}.{w}.mean_abs_e"] = float(np.mean(np.abs(e[m])))
        out[f"{label}.u_peak"] = float(np.max(np.abs(u)))
    out["K_switch"] = _switch_gain(payload)
    return out


def _m_gain(payload) -> dict:
    """Bisection of the smallest switching gain that holds the step (claims.step_held, the headline's criterion)."""
    from hydrosim.api import run_scenario
    from hydrosim.core.scenario import load
    from hydrosim.studies.report.runs import PAPER_DIR

    base = load(PAPER_DIR / f"{payload['scenario']}.toml", dict(payload.get("overrides", {})))
    j = payload["joint"]
    hi0 = float(payload["opts"]["k_hi"])

    def holds(law, k):
        sc = base.replace({f"joints.{j}.gains.K": float(k)}, controllers={j: law})
        return step_held(run_scenario(sc, record=False).trace, j)

    iterations = int(payload["opts"]["iterations"])
    return {f"{law}.K_min": smallest_holding_gain(lambda k, law=law: holds(law, k), hi0, iterations)[0]
            for law in (payload["opts"]["conv"], payload["pd"])}


def _bode_point(sc, joint: str, omega: float, ts: float, settle: float, signals: Sequence[str],
                min_periods: int, min_fit: float) -> tuple[dict[str, complex], float]:
    """The complex gains of ``signals`` to psi, and the share of the fit window inside the boundary layer (1.0
    for a law without one)."""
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
    inside = float(np.mean(tr.col(joint, "ctrl_in_layer")[m])) if "ctrl_in_layer" in tr.signals(joint) else 1.0
    return {s: phasor(tr.t[m], tr.col(joint, s)[m], omega) / psi for s in signals}, inside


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
        inside = 1.0
        for omega in o["omegas"]:
            g, frac = _bode_point(sc, j, float(omega), float(o["ts"]), float(o["settle"]), o["signals"],
                                  int(o["min_periods"]), float(o["min_fit"]))
            inside = min(inside, frac)
            for s, v in g.items():
                out[gain_key(label, s, omega)] = 20.0 * math.log10(max(abs(v), 1e-300))
        out[f"in_layer.{label}"] = inside
    return out


def gain_key(label: str, signal: str, omega: float) -> str:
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
        j = payload["joint"]
        e, u = tr.col(j, "error"), tr.col(j, "u")
        for w, m in _windows(tr.t, SINE_WINDOW).items():
            out[f"{label}.{w}.rms_e"] = float(np.sqrt(np.mean(e[m] ** 2)))
        out.update({f"{label}.{k}": v for k, v in effort(tr.t, u, SINE_WINDOW).items()})
    return out


def effort(t: np.ndarray, u: np.ndarray, after: float) -> dict[str, float]:
    """What a law spends in the window t >= ``after``: the RMS torque (N m), the RMS torque rate (N m/s), and its
    chattering, the RMS of u above :data:`HF_CUTOFF_HZ` (N m)."""
    m = window(t, after)
    tt, uu = t[m], u[m]
    rate = np.diff(uu) / np.diff(tt)
    return {"rms_u": float(np.sqrt(np.mean(uu ** 2))), "rms_du": float(np.sqrt(np.mean(rate ** 2))),
            "hf_u": _hf(tt, uu, HF_CUTOFF_HZ)[0]}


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
        for w, m in _windows(tr.t, SINE_WINDOW).items():
            out[f"{label}.{w}.rms_e"] = float(np.sqrt(np.mean(e[m] ** 2))) if np.any(m) else math.nan
            out[f"{label}.{w}.max_e"] = float(np.max(np.abs(e[m]))) if np.any(m) else math.nan
        m = _windows(tr.t, SINE_WINDOW)["after"]
        if np.count_nonzero(m) > 2:  # the error's drift over the window (rad/s): a rate, whatever the run length
            out[f"{label}.drift"] = float(np.polyfit(tr.t[m], e[m], 1)[0])
        if len(tr.t) > 2 and tr.status == "complete":
            out.update({f"{label}.{k}": v for k, v in effort(tr.t, tr.col(joint, "u"), SINE_WINDOW).items()})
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


def both_laws(joint: str, pd: str, key: str, value) -> dict:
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
        lambda p: {**both_laws("link", "pdsmc", "eps_c", p["eps_c"]), **_ts("link", p["Ts"]),
                   "joints.link.disturbance.value": p["D"]})
    gain = Group(
        "gain", "table2_step", "link", "pdsmc", "gain",
        {"D": (500.0,) if q else (250.0, 500.0, 1000.0), "Ts": (1e-3,) if q else (1e-3, 1e-4)},
        lambda p: {**_ts("link", p["Ts"]), "joints.link.disturbance.value": p["D"]},
        lambda p: {"k_hi": 2.2 * p["D"], "iterations": 6 if q else 9, "conv": "smc"})
    surface = Group(
        "surface_bode", "fig08_surface_bode", "link", "pdsmc", "bode",
        {"eps_c": (1.0,) if q else (0.5, 1.0, 2.0), "Ts": (1e-4,) if q else (1e-4, 1e-3)},
        lambda p: both_laws("link", "pdsmc", "eps_c", p["eps_c"]),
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
        lambda p: {**both_laws("link", "pdsmcspo", "lam", p["lam"]), "joints.link.disturbance.amplitude": p["D"]},
        lambda p: {"omegas": (3.0, 30.0), "ts": p["Ts"], "settle": 1.0, "signals": ("s_over_kd", "error"),
                   "min_periods": 2 if q else 4, "min_fit": 0.3 if q else 0.5})
    step = Group(
        "step", "table4_step", "link", "pdsmcspo", "step",
        {"lam": (30.0,) if q else (20.0, 30.0, 50.0), "eps_c": (1.0,) if q else (0.5, 1.0, 2.0),
         "Ts": (1e-3,) if q else (1e-3, 1e-4)},
        lambda p: {**both_laws("link", "pdsmcspo", "lam", p["lam"]),
                   **both_laws("link", "pdsmcspo", "eps_c", p["eps_c"]),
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
        out = both_laws(joint, "pdsmcspo", "printed", list(printed))
        for k, v in extra.items():
            out.update(both_laws(joint, "pdsmcspo", k, v))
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
    "narrow_layer_eps_c_0.01": {**both_laws("elbow", "pdsmcspo", "eps_c", 0.01)},
}
"""The stress search for a regime where PDSMCSPO's error is smaller than SMCSPO's (Fig. 16's shape)."""


def stress_group(quick: bool, record_dir=None) -> Group:
    names = tuple(STRESS) if not quick else ("none", "delay_1_sample")
    designs = ("paper", "plant-aware") if not quick else ("paper",)

    def over(p):
        return {**STRESS[p["stress"]], **both_laws("elbow", "pdsmcspo", "design", p["design"])}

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
            return {**both_laws("elbow", "pdsmcspo", "lam", p["lam"]),
                    **both_laws("elbow", "pdsmcspo", "design", design)}
        w1, w2 = (float(x) for x in p["w"].split(","))
        out = {**both_laws("link", "pdsmcspo", "lam", p["lam"]),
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
