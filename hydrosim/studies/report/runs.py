"""The runs of the report: the paper's scenarios (``scenarios/paper/``), what a report runs (:class:`Plan`,
quick or full), and :class:`Runner`, which runs scenarios, compares laws, sweeps frequencies and writes each
group's overlaid Rerun recording; with how a scenario and its gains are named in the report.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hydrosim.api import run_scenario
from hydrosim.bundled import scenarios_dir
from hydrosim.core.scenario import Scenario, load
from hydrosim.core.trace import Trace
from hydrosim.studies.compare import MATCHED, compare_scenarios
from hydrosim.studies.report.bode import bode_steps, phasor
from hydrosim.studies.report.claims import DC_OMEGA, TABLE3_OMEGAS
from hydrosim.studies.report.signals import window

PAPER_DIR = scenarios_dir() / "paper"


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


def repo(path: Path) -> str:
    """A bundled scenario as the repository names it (``scenarios/paper/...``), installed or not."""
    try:
        return "scenarios/" + path.resolve().relative_to(scenarios_dir().resolve()).as_posix()
    except ValueError:
        return str(path)


def format_gains(gains) -> str:
    if gains is None:
        return "-"
    parts = []
    for f in dataclasses.fields(gains):
        v = getattr(gains, f.name)
        if v is None or f.name == "lam":
            continue
        if f.name == "design" and not hasattr(gains, "k1"):
            continue
        if f.name == "printed":
            if v:
                parts.append("printed = " + "+".join(v))
            continue
        name = "K'" if f.name == "K" and hasattr(gains, "kd") else f.name
        parts.append(f"{name} = {v}" if isinstance(v, str) else f"{name} = {v:.5g}")
    lam = getattr(gains, "lam", None)
    return (f"lam = {lam:g}: " if lam is not None else "") + ", ".join(parts)


def gains_of(results: Mapping, joint: str) -> dict[str, str]:
    return {label: format_gains(r.scenario.joint(joint).gains) for label, r in results.items()}


class Runner:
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
        if result.interrupt is not None:  # a stop signal: the report is written whole or not at all
            raise result.interrupt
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
                physics, control = bode_steps(omega)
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
