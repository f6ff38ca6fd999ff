"""``hydrosim validate``: every bundled cross-tool case against Hopsan's reference traces (docs/validation.md).

Per case and variable: the error by Hopsan's own rule (:mod:`hydrosim.validation.rule`) and pass or fail;
the experiments that size each difference by construction (``--experiments``: the same case at another
step or with one of Hopsan's discretisation choices switched on). Written to ``--out``: ``report.json``
(every number), ``report.md`` (the tables docs/validation.md quotes) and ``figures/<case>.png`` (overlays
and the pointwise relative error against the tolerance). Exit 1 when a case fails, 2 on bad input.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hydrosim.errors import InputError
from hydrosim.validation import CASE_KEYS
from hydrosim.validation.cases import (
    PUMP_CASE,
    RELIEF,
    RELIEF_CASE,
    VALVE43_CASE,
    Case,
    at_reference,
    hopsan_relief_cutoff,
    reference,
    tlm_relief_model,
)
from hydrosim.validation.cylinder_q import CYLINDER_Q_CASE, at_the_stops, tlm_cylinder_q_model
from hydrosim.validation.rule import judge, relative_errors
from hydrosim.validation.servo import RELIEF as SERVO_RELIEF
from hydrosim.validation.servo import SERVO_CASE
from hydrosim.validation.servo_tlm import tlm_servo_model

CASES: dict[str, Case] = {c.key: c for c in (SERVO_CASE, VALVE43_CASE, PUMP_CASE, RELIEF_CASE, CYLINDER_Q_CASE)}
assert tuple(CASES) == CASE_KEYS


@dataclass(frozen=True)
class Experiment:
    """The case again with one thing changed, to size a difference by construction."""

    name: str
    change: str  # what is changed, in words
    step: float
    options: dict = field(default_factory=dict)
    #: another model of the same case (same signals), instead of the case's own
    model: Callable | None = None
    #: also judge this run against hydrosim's at its default step (Hopsan's rule, hydrosim as reference)
    against_default: bool = False


#: the TLM impedance of Hopsan's 3-port volume in the relief case: n beta dt / (2 V (1 - alpha)), Pa s/m^3
RELIEF_VOLUME_ZC = 3 * 1e9 * 1e-3 / (2 * 1e-3 * (1 - 0.1))
#: the TLM impedance of the Position Servo's 3-port supply volume (alpha 0.3, step 1e-4 s), Pa s/m^3
SERVO_VOLUME_ZC = 3 * 1e9 * 1e-4 / (2 * 1e-3 * (1 - 0.3))
#: the relief case's inflow, m^3/s
RELIEF_INFLOW = 5e-4

EXPERIMENTS: dict[str, tuple[Experiment, ...]] = {
    "position_servo": (
        Experiment("half_step", "hydrosim at half its step (h = 5e-5 s)", 5e-5, against_default=True),
        Experiment("valve_input_delay", "the valve command one step (1e-4 s) late, as Hopsan's valve reads it",
                   1e-4, {"command_delay": 1}),
        Experiment("hopsan_relief_cutoff", "the relief poppet's time constant divided by Hopsan's (1 + b_2/b_1) "
                   "at 21.85 MPa", 1e-4, {"relief": hopsan_relief_cutoff(SERVO_RELIEF, 2.185e7, 1e5, SERVO_VOLUME_ZC)}),
        Experiment("tlm", "the model rebuilt from TLM components (servo_tlm) and stepped as Hopsan steps it, at "
                   "Hopsan's step (1e-4 s)", 1e-4, model=tlm_servo_model),
        Experiment("tlm_fine", "the TLM rebuild at a tenth of Hopsan's step (1e-5 s)", 1e-5, model=tlm_servo_model),
        Experiment("chamber_void", "hydrosim with cylinder chambers that keep their oil deficit while cavitating "
                   "(as Hopsan's TLM chambers do) instead of forgetting the vapour", 1e-4, {"chamber_void": True}),
    ),
    "valve43": (
        Experiment("hopsan_step", "hydrosim's ROS2 at Hopsan's step (h = 1e-3 s)", 1e-3),
        Experiment("tustin_spool", "spool by Hopsan's bilinear transform at 1e-3 s", 1e-3, {"spool": "tustin"}),
        Experiment("tustin_spool_delayed", "bilinear spool at 1e-3 s and the command one step (1e-3 s) late",
                   1e-3, {"spool": "tustin", "command_delay": 1e-3}),
    ),
    "fixed_pump": (
        Experiment("tenth_step", "hydrosim at a tenth of Hopsan's step (h = 1e-4 s)", 1e-4),
    ),
    "relief_valve": (
        Experiment("hopsan_step", "hydrosim's ROS2 at Hopsan's step (h = 1e-3 s)", 1e-3),
        Experiment("hopsan_cutoff", "the poppet's time constant divided by Hopsan's (1 + b_2/b_1) at 20.08 MPa",
                   1e-4, {"relief": hopsan_relief_cutoff(RELIEF, 2.0083e7, 1e5, RELIEF_VOLUME_ZC)}),
        Experiment("tlm", "the case rebuilt from TLM components (tlm_relief_model) at Hopsan's step (1e-3 s)", 1e-3,
                   model=tlm_relief_model),
        Experiment("tlm_advanced", "the TLM rebuild's trace one step (1e-3 s) earlier", 1e-3, {"advance": 1},
                   model=tlm_relief_model),
    ),
    "cylinder_q": (
        Experiment("tlm", "the model rebuilt from TLM components (cylinder_q) and stepped as Hopsan steps it, at "
                   "Hopsan's step (1e-3 s)", 1e-3, model=tlm_cylinder_q_model),
        Experiment("tlm_fine", "the TLM rebuild at a hundredth of Hopsan's step (1e-5 s)", 1e-5,
                   model=tlm_cylinder_q_model, against_default=True),
    ),
}

#: the window of the Position Servo's first transient (before the loop starts hunting), s
SERVO_FIRST_TRANSIENT = (0.0, 0.1)
#: the windows where the Position Servo hunts about a constant set point (the step at 1 s left out), s
HUNTING_WINDOWS = ((0.3, 0.99), (1.5, 3.0))


def run_case(case: Case, step: float | None = None, model: Callable | None = None, **options) -> dict:
    """Run ``case`` (or ``model`` in its place) and judge each of its variables:
    {"step", "time", "signals", "reference", "verdicts"}."""
    h = case.step if step is None else step
    t, values = (case.model if model is None else model)(h, **options)
    ref = reference(case.key)
    t_ref = np.asarray(ref["time"], float)
    sim = at_reference(t, values, t_ref)
    verdicts, signals, refs = {}, {}, {}
    for var in ref["variables"]:
        signal = case.signals[var["name"]][0]
        verdicts[var["name"]] = judge(t_ref, sim[signal], t_ref, ref["columns"][var["name"]], var["tolerance"])
        signals[var["name"]] = sim[signal]
        refs[var["name"]] = np.asarray(ref["columns"][var["name"]], float)
    return {"step": h, "time": t_ref, "signals": signals, "reference": refs, "verdicts": verdicts,
            "extra": {k: v for k, v in sim.items() if k not in {case.signals[n][0] for n in signals}}}


def window_verdicts(run: dict, window: tuple[float, float]) -> dict:
    """Hopsan's rule on the samples inside ``window`` only (a part of the trace, reported beside the whole)."""
    t = run["time"]
    keep = (t >= window[0]) & (t <= window[1])
    return {name: judge(t[keep], run["signals"][name][keep], t[keep], run["reference"][name][keep],
                        run["verdicts"][name].tolerance) for name in run["signals"]}


def hunting(t, x, setpoint, window) -> dict:
    """The limit cycle of a position loop in ``window``: RMS of the error and its zero crossings per second."""
    keep = (t >= window[0]) & (t <= window[1])
    e = np.asarray(x)[keep] - np.asarray(setpoint)[keep]
    crossings = int(np.count_nonzero(np.signbit(e[1:]) != np.signbit(e[:-1])))
    return {"window": list(window), "rms_error": float(np.sqrt(np.mean(e * e))),
            "crossings_per_s": crossings / (window[1] - window[0])}


#: below this a chamber counts as cavitating (Pa; a cavitating chamber is at 0 in every model here)
CAVITATION_PA = 1.0


def cavitating_share(t, p, window) -> float:
    """The share of the samples in ``window`` at which pressure ``p`` is below :data:`CAVITATION_PA`."""
    keep = (np.asarray(t) >= window[0]) & (np.asarray(t) <= window[1])
    return float(np.mean(np.asarray(p)[keep] < CAVITATION_PA))


def strokes(run: dict) -> dict:
    """Per variable of the cylinder case: its samples out of tolerance while Hopsan's piston travels between
    the end stops and while it is at one, and the median error during the travel."""
    stopped = at_the_stops(run["reference"]["HydraulicCylinderQTest2$Position_Transducer#out#Value"])
    out = {}
    for name in run["signals"]:
        err, tested = relative_errors(run["signals"][name], run["reference"][name])
        bad = tested & (err > run["verdicts"][name].tolerance)
        out[name] = {"failing_travelling": int(np.count_nonzero(bad & ~stopped)),
                     "failing_at_stops": int(np.count_nonzero(bad & stopped)),
                     "median_travelling": float(np.median(err[tested & ~stopped]))}
    return out


def rise_delay(t, x, step_time: float, level: float = 0.45) -> float:
    """Time from the set-point step to the position's first crossing of ``level`` (linear between samples)."""
    t, x = np.asarray(t, float), np.asarray(x, float)
    i = int(np.flatnonzero((t > step_time) & (x >= level))[0])
    return float(t[i - 1] + (level - x[i - 1]) * (t[i] - t[i - 1]) / (x[i] - x[i - 1]) - step_time)


#: the step times of the phase experiment: one hunting period (about 40 ms) around Hopsan's 1 s
PHASE_STEP_TIMES = tuple(round(0.98 + 0.005 * k, 3) for k in range(9))


def step_phase(log=None) -> dict:
    """The Position Servo's rise delay (step to 0.45 m) when the step comes at another phase of the hunting:
    hydrosim with the step at each of :data:`PHASE_STEP_TIMES`, and Hopsan's (step at 1 s)."""
    ref = reference("position_servo")
    hopsan = rise_delay(ref["time"], ref["columns"]["Position_Sensor#out#Value"], 1.0)
    rows = []
    for ts in PHASE_STEP_TIMES:
        if log:
            log(f"position_servo: step at {ts:g} s")
        t, v = SERVO_CASE.model(SERVO_CASE.step, duration=ts + 0.12, step_time=ts)
        rows.append({"step_time": ts, "rise_delay": rise_delay(t, v["position"], ts),
                     "x_v_at_step": float(np.interp(ts, t, v["x_v"]))})
    return {"level": 0.45, "hopsan_rise_delay": hopsan, "hydrosim": rows}


def self_difference(a: dict, b: dict) -> dict:
    """Hopsan's rule applied to hydrosim against itself (run ``a`` judged against run ``b``)."""
    return {name: judge(a["time"], a["signals"][name], b["time"], b["signals"][name],
                        a["verdicts"][name].tolerance).to_dict() for name in a["signals"]}


def run_all(keys: list[str] | None = None, experiments: bool = False, log=None) -> dict:
    """Every case in ``keys`` (all when None), with its experiments if asked: the report as a dict."""
    keys = list(CASES) if not keys else keys
    report = {"rule": "Hopsan: fail when |1 - sim/ref| > tolerance at any sample, samples with |sim| < 1e-100 "
                      "or |ref| < 1e-10 not tested", "cases": {}}
    runs = {}
    for key in keys:
        case = CASES[key]
        if log:
            log(f"{key}: running at h = {case.step:g} s")
        run = runs[key] = run_case(case)
        ref = reference(key)
        entry = {"title": case.title, "step": case.step, "hopsan_step": case.hopsan_step, "source": ref["source"],
                 "passed": all(v.passed for v in run["verdicts"].values()),
                 "variables": {name: {"signal": case.signals[name][0], "unit": case.signals[name][1],
                                      **v.to_dict()} for name, v in run["verdicts"].items()}}
        if key == "position_servo":
            entry["first_transient"] = {"window": list(SERVO_FIRST_TRANSIENT), "variables": {
                n: v.to_dict() for n, v in window_verdicts(run, SERVO_FIRST_TRANSIENT).items()}}
            pos, stp = "Position_Sensor#out#Value", "Step#out#Value"
            entry["hunting"] = {who: [hunting(run["time"], x, run["signals"][stp], w) for w in HUNTING_WINDOWS]
                                for who, x in (("hopsan", run["reference"][pos]), ("hydrosim", run["signals"][pos]))}
            entry["chamber_1_cavitating"] = [cavitating_share(run["time"], run["extra"]["p_1"], w)
                                             for w in HUNTING_WINDOWS]
        if key == "cylinder_q":
            entry["strokes"] = strokes(run)
        if key == "relief_valve":
            name = "Turbulent_Orifice#P2#Pressure"
            entry["first_step"] = {"hopsan_jump": float(run["reference"][name][1] - run["reference"][name][0]),
                                   "hydrosim_jump": float(run["signals"][name][1] - run["signals"][name][0]),
                                   "tlm_impedance_jump": RELIEF_VOLUME_ZC * RELIEF_INFLOW,
                                   "time": float(run["time"][1])}
        entry["experiments"] = {}
        for ex in EXPERIMENTS.get(key, ()) if experiments else ():
            if log:
                log(f"{key}: experiment {ex.name}")
            other = run_case(case, ex.step, ex.model, **ex.options)
            options = {k: (dataclasses.asdict(v) if dataclasses.is_dataclass(v) else v) for k, v in ex.options.items()}
            item = {"change": ex.change, "step": ex.step, "options": options,
                    "model": None if ex.model is None else f"{ex.model.__module__}.{ex.model.__name__}",
                    "passed": all(v.passed for v in other["verdicts"].values()),
                    "variables": {n: v.to_dict() for n, v in other["verdicts"].items()}}
            if ex.against_default:
                item["against_default_step"] = self_difference(other, run)
            if key == "position_servo":
                pos, stp = "Position_Sensor#out#Value", "Step#out#Value"
                item["hunting"] = [hunting(other["time"], other["signals"][pos], other["signals"][stp], w)
                                   for w in HUNTING_WINDOWS]
                item["chamber_1_cavitating"] = [cavitating_share(other["time"], other["extra"]["p_1"], w)
                                                for w in HUNTING_WINDOWS]
                item["rise_delay"] = rise_delay(other["time"], other["signals"][pos], 1.0)
            entry["experiments"][ex.name] = item
            runs[f"{key}/{ex.name}"] = other
        if key == "position_servo":
            pos = "Position_Sensor#out#Value"
            entry["rise_delay"] = {"hopsan": rise_delay(run["time"], run["reference"][pos], 1.0),
                                   "hydrosim": rise_delay(run["time"], run["signals"][pos], 1.0)}
            if experiments:
                entry["step_phase"] = step_phase(log)
        report["cases"][key] = entry
    report["passed"] = all(c["passed"] for c in report["cases"].values())
    return report, runs


def _fmt(x) -> str:
    return "n/a" if x is None else f"{x:.3g}"


def results_table(report: dict) -> str:
    """The per-variable table (markdown) that docs/validation.md quotes."""
    lines = ["| case | variable | hydrosim signal | samples (not tested) | out of tolerance | worst abs(1 - sim/ref) "
             "| at t (s) | median | verdict |", "|---|---|---|---|---|---|---|---|---|"]
    for key, c in report["cases"].items():
        for name, v in c["variables"].items():
            lines.append(f"| {key} | `{name}` | {v['signal']} | {v['samples']} ({v['exempt']}) | {v['failing']} | "
                         f"{_fmt(v['worst'])} | {_fmt(v['worst_time'])} | {_fmt(v['median'])} | "
                         f"{'pass' if v['passed'] else 'FAIL'} |")
    return "\n".join(lines)


def experiments_table(report: dict) -> str:
    """The experiments table (markdown): per case and experiment, the worst error and failing samples."""
    lines = ["| case | experiment | variable | out of tolerance | worst abs(1 - sim/ref) | median | verdict |",
             "|---|---|---|---|---|---|---|"]
    for key, c in report["cases"].items():
        for ex_name, ex in c["experiments"].items():
            for name, v in ex["variables"].items():
                lines.append(f"| {key} | {ex_name}: {ex['change']} | `{name}` | {v['failing']} | {_fmt(v['worst'])} | "
                             f"{_fmt(v['median'])} | {'pass' if v['passed'] else 'FAIL'} |")
            for name, v in ex.get("against_default_step", {}).items():
                lines.append(f"| {key} | {ex_name} judged against hydrosim at its default step | `{name}` | "
                             f"{v['failing']} | {_fmt(v['worst'])} | {_fmt(v['median'])} | "
                             f"{'pass' if v['passed'] else 'FAIL'} |")
    return "\n".join(lines)


def servo_table(report: dict) -> str:
    """The Position Servo's first transient and hunting (markdown)."""
    c = report["cases"].get("position_servo")
    if c is None:
        return ""
    w = c["first_transient"]["window"]
    lines = [f"First transient, t in [{w[0]:g}, {w[1]:g}] s, by Hopsan's rule:", "",
             "| variable | out of tolerance | worst abs(1 - sim/ref) | median |", "|---|---|---|---|"]
    for name, v in c["first_transient"]["variables"].items():
        lines.append(f"| `{name}` | {v['failing']} of {v['samples'] - v['exempt']} | {_fmt(v['worst'])} | "
                     f"{_fmt(v['median'])} |")
    cav = c.get("chamber_1_cavitating")
    lines += ["", "Hunting about the set point (position error; chamber 1 cavitating: share of the window's samples "
                  f"with p_1 < {CAVITATION_PA:g} Pa, not in Hopsan's trace):", "",
              "| window (s) | Hopsan RMS (m) | hydrosim RMS (m) | Hopsan crossings/s | hydrosim crossings/s "
              "| chamber 1 cavitating |", "|---|---|---|---|---|---|"]
    for k, (a, b) in enumerate(zip(c["hunting"]["hopsan"], c["hunting"]["hydrosim"], strict=True)):
        lines.append(f"| {a['window'][0]:g} to {a['window'][1]:g} | {a['rms_error']:.3g} | {b['rms_error']:.3g} | "
                     f"{a['crossings_per_s']:.3g} | {b['crossings_per_s']:.3g} | "
                     f"{'' if cav is None else f'{cav[k]:.3f}'} |")
    for name, ex in c["experiments"].items():
        for k, h in enumerate(ex.get("hunting", ())):
            share = ex.get("chamber_1_cavitating")
            lines.append(f"| {h['window'][0]:g} to {h['window'][1]:g}, hydrosim {name} | | {h['rms_error']:.3g} | | "
                         f"{h['crossings_per_s']:.3g} | {'' if share is None else f'{share[k]:.3f}'} |")
    r = c["rise_delay"]
    lines += ["", f"Rise delay after the step at 1 s (to 0.45 m): Hopsan {r['hopsan'] * 1e3:.1f} ms, hydrosim "
                  f"{r['hydrosim'] * 1e3:.1f} ms"
              + "".join(f"; {name} {ex['rise_delay'] * 1e3:.1f} ms" for name, ex in c["experiments"].items()
                        if "rise_delay" in ex) + "."]
    if "step_phase" in c:
        sp = c["step_phase"]
        lines += ["", "Phase experiment: hydrosim with the step at other times within one hunting period:", "",
                  "| step at (s) | spool x_v at the step (m) | rise delay (ms) |", "|---|---|---|"]
        lines += [f"| {r['step_time']:g} | {r['x_v_at_step']:.3g} | {r['rise_delay'] * 1e3:.1f} |"
                  for r in sp["hydrosim"]]
        d = [r["rise_delay"] * 1e3 for r in sp["hydrosim"]]
        lines += ["", f"hydrosim's rise delay spans {min(d):.1f} to {max(d):.1f} ms with the phase; Hopsan's is "
                      f"{sp['hopsan_rise_delay'] * 1e3:.1f} ms."]
    return "\n".join(lines)


def parameter_table(case: Case) -> str:
    """Every Hopsan parameter of ``case`` and hydrosim's counterpart (markdown; docs/validation.md quotes it)."""
    lines = ["| Hopsan component | parameter | Hopsan value | hydrosim | note |", "|---|---|---|---|---|"]
    lines += [f"| {p.component} | {p.name} | {p.value} | {p.hydrosim} | {p.note} |" for p in case.parameters]
    return "\n".join(lines)


def relief_table(report: dict) -> str:
    """The relief case's first step (markdown): the pressure rise in the first logged step, and the TLM
    volume's instantaneous response Z_c q."""
    c = report["cases"].get("relief_valve")
    if c is None:
        return ""
    f = c["first_step"]
    return "\n".join([f"| pressure rise in the first {f['time'] * 1e3:g} ms | Pa |", "|---|---|",
                      f"| Hopsan | {f['hopsan_jump']:.3g} |", f"| hydrosim | {f['hydrosim_jump']:.3g} |",
                      f"| Z_c q of Hopsan's volume (n beta dt/(2 V (1 - alpha)) times the inflow) | "
                      f"{f['tlm_impedance_jump']:.3g} |"])


def report_markdown(report: dict) -> str:
    parts = ["# hydrosim against Hopsan's reference traces", "", f"Rule: {report['rule']}.", "",
             "## Verdicts", "", results_table(report), ""]
    if "position_servo" in report["cases"]:
        parts += ["## Position Servo", "", servo_table(report), ""]
    if "relief_valve" in report["cases"]:
        parts += ["## Pressure Relief Valve Characteristics", "", relief_table(report), ""]
    if any(c["experiments"] for c in report["cases"].values()):
        parts += ["## Experiments", "", experiments_table(report), ""]
    parts += ["## Sources", ""]
    for key, c in report["cases"].items():
        s = c["source"]
        parts.append(f"- {key}: {s['repository']} at {s['commit']}, `{s['validation']}`, `{s['reference']}`, "
                     f"model `{s['model']}` ({s['sampling']})")
    parts += ["", "Figures: " + ", ".join(f"`figures/{k}.png`" for k in report["cases"]), ""]
    return "\n".join(parts)


def write_figures(folder: Path, runs: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hydrosim.validation.rule import relative_errors

    for key, case in CASES.items():
        if key not in runs:
            continue
        run = runs[key]
        names = list(run["signals"])
        fig, axes = plt.subplots(len(names), 2, figsize=(11, 2.4 * len(names)), squeeze=False)
        for row, name in enumerate(names):
            t, sim, ref = run["time"], run["signals"][name], run["reference"][name]
            ax = axes[row][0]
            ax.plot(t, ref, "k-", lw=1.2, label="Hopsan (reference)")
            ax.plot(t, sim, "C1--", lw=1.0, label=f"hydrosim (h = {run['step']:g} s)")
            ax.set_ylabel(f"{name.split('$')[-1]}\n[{case.signals[name][1]}]", fontsize=7)
            ax.legend(fontsize=7, loc="best")
            err, tested = relative_errors(sim, ref)
            ax = axes[row][1]
            ax.semilogy(t[tested], np.maximum(err[tested], 1e-9), "C0.", ms=2)
            ax.axhline(run["verdicts"][name].tolerance, color="r", lw=0.8, label="tolerance")
            ax.set_ylabel("abs(1 - sim/ref)", fontsize=7)
            ax.legend(fontsize=7, loc="best")
        axes[-1][0].set_xlabel("t (s)")
        axes[-1][1].set_xlabel("t (s)")
        fig.suptitle(case.title, fontsize=9)
        fig.tight_layout()
        fig.savefig(folder / f"{key}.png", dpi=90)
        plt.close(fig)


def print_summary(report: dict, stream=None) -> None:
    stream = sys.stdout if stream is None else stream
    for key, c in report["cases"].items():
        print(f"{key}: {'pass' if c['passed'] else 'FAIL'} ({c['title']})", file=stream)
        for name, v in c["variables"].items():
            print(f"  {'pass' if v['passed'] else 'FAIL'}  {name}: worst abs(1 - sim/ref) {_fmt(v['worst'])} "
                  f"(tolerance {v['tolerance']:g}), {v['failing']} of {v['samples'] - v['exempt']} tested samples "
                  f"out of tolerance", file=stream)


def main_validate(args) -> int:
    """The ``hydrosim validate`` command (hydrosim.cli)."""
    from hydrosim.outputs.rundir import atomic_directory, claim_output

    keys = args.case or None
    for key in keys or ():
        if key not in CASES:
            raise InputError("--case", key, f"expected one of {', '.join(CASES)}")
    out = Path(args.out) if args.out else Path("runs") / "validation"
    with claim_output(out, force=args.force):
        report, runs = run_all(keys, experiments=args.experiments, log=lambda m: print(m, file=sys.stderr))
        with atomic_directory(out) as tmp:
            tmp = Path(tmp)
            (tmp / "figures").mkdir()
            write_figures(tmp / "figures", runs)
            (tmp / "report.json").write_text(json.dumps(report, indent=1) + "\n")
            (tmp / "report.md").write_text(report_markdown(report))
    print_summary(report)
    print(f"outputs: {out}/")
    return 0 if report["passed"] else 1
