"""Events of a run, computed from its Trace: fault onsets and ends, spool saturation, cavitation, end-stop
contact, relief-valve opening, and how the run ended. Each is (time s, level, text) for the recording's
``rr.TextLog`` (see :mod:`hydrosim.outputs.recording`).

- a fault ``fault_<i>_<kind>``: starts where its column becomes non-zero, ends where it returns to zero;
- spool saturation (a valve joint): where the spool command after the clamp (``spool_cmd``) differs from
  the law's command x0 + u/g (the clamp at the spool range, or a fault's cap);
- cavitation: a chamber pressure (``p1``, ``p2``, gauge) below the cavitation pressure (absolute) less the
  atmospheric pressure, by default those of :class:`hydrosim.core.hydraulics.ValveCylinderParams`;
- end-stop contact: the piston position outside [0, stroke], the stroke being the length range of the joint's
  cylinder tendon in the trace's geometry (``<joint>_cyl``), when the trace has it;
- relief valve: a column whose signal name starts with ``relief`` is non-zero, or the power unit's
  ``circuit/Q_relief`` is positive; the power unit's pump at full displacement (``circuit/swash`` = 1);
- the end: ``complete`` (INFO), ``diverged`` / ``failed`` (ERROR) or ``partial`` (WARN) at the last sample, with
  the message;
- one summary per run at its last sample (INFO): per driven joint the RMS tracking error, the peak applied
  torque and the time saturated (:func:`run_summary`).

Intervals closer than :data:`MERGE_S` are merged. A kind (per joint) with at most :data:`MAX_LISTED` intervals
gets a start and an end entry for each; one with more gets a single entry at its first start with the count,
the span (first start to last end) and the total time (repeated end-stop bounces do not push the rest out of
view). Saturation (the spool command clamped, the pump at full displacement) is a WARN.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hydrosim.core.trace import Trace

__all__ = ["Event", "intervals", "run_summary", "trace_events"]

MERGE_S = 0.05
MAX_LISTED = 3


@dataclass(frozen=True)
class Event:
    t: float  # s
    level: str  # rr.TextLogLevel names: INFO, WARN, ERROR
    text: str


def intervals(t: np.ndarray, mask: np.ndarray, merge_s: float = MERGE_S) -> list[tuple[int, int]]:
    """Index ranges [start, stop) where ``mask`` is true; gaps shorter than ``merge_s`` seconds are closed."""
    mask = np.asarray(mask, dtype=bool)
    if not mask.any():
        return []
    edges = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    out: list[list[int]] = []
    for a, b in zip(starts, stops, strict=True):
        if out and t[min(a, len(t) - 1)] - t[out[-1][1] - 1] < merge_s:
            out[-1][1] = int(b)
        else:
            out.append([int(a), int(b)])
    return [(a, b) for a, b in out]


def _end_time(t: np.ndarray, stop: int) -> float:
    return float(t[stop]) if stop < len(t) else float(t[-1])


def _interval_events(t, mask, what: str, level: str = "WARN", detail=None) -> list[Event]:
    spans = intervals(t, mask)
    if len(spans) > MAX_LISTED:  # repeats: one entry with the count, the span and the total time
        a0, b1 = spans[0][0], spans[-1][1]
        total = float(sum(_end_time(t, b) - t[a] for a, b in spans))
        return [Event(float(t[a0]), level, f"{what}: {len(spans)} times from {float(t[a0]):.3g} s to "
                                           f"{_end_time(t, b1):.3g} s, {total:.3g} s in all")]
    out = []
    for a, b in spans:
        extra = f" ({detail(a, b)})" if detail else ""
        out.append(Event(float(t[a]), level, f"{what} starts{extra}"))
        if b < len(t):
            out.append(Event(_end_time(t, b), "INFO", f"{what} ends after {float(t[b] - t[a]):.3g} s"))
    return out


def _dt(t: np.ndarray) -> float:
    return float(t[1] - t[0]) if len(t) >= 2 else 0.0


def run_summary(trace: Trace) -> dict[str, dict[str, float]]:
    """joint -> headline numbers of the run, from its trace: ``rms_error`` (rad), ``peak_torque`` (N m, the
    largest |applied|) and ``saturated_s`` (s with the law's ``saturated`` flag on, else with the spool command
    clamped), for the joints that have them."""
    t = np.asarray(trace.t, dtype=np.float64)
    dt = _dt(t)
    out: dict[str, dict[str, float]] = {}
    for joint in trace.joints:
        sig = set(trace.signals(joint))
        row: dict[str, float] = {}
        if "error" in sig and len(t):
            e = np.asarray(trace.col(joint, "error"), dtype=np.float64)
            row["rms_error"] = float(np.sqrt(np.mean(e * e)))
        if "applied" in sig and len(t):
            row["peak_torque"] = float(np.max(np.abs(trace.col(joint, "applied"))))
        if "saturated" in sig:
            row["saturated_s"] = float(np.count_nonzero(trace.col(joint, "saturated") != 0) * dt)
        elif {"spool_cmd", "u", "g", "x0"} <= sig:
            row["saturated_s"] = float(np.count_nonzero(_clamped(trace, joint)) * dt)
        if row:
            out[joint] = row
    return out


def _clamped(trace: Trace, joint: str) -> np.ndarray:
    wanted = trace.col(joint, "x0") + trace.col(joint, "u") / trace.col(joint, "g")
    return np.abs(wanted - trace.col(joint, "spool_cmd")) > 1e-9 * np.maximum(1.0, np.abs(wanted))


def _summary_text(trace: Trace, joints) -> str:
    parts = []
    rows = run_summary(trace)
    for joint in joints:  # in the order given (the recording's tab order)
        row = rows.get(joint)
        if row is None:
            continue
        bits = []
        if "rms_error" in row:
            bits.append(f"rms error {row['rms_error']:.3g} rad")
        if "peak_torque" in row:
            bits.append(f"peak torque {row['peak_torque']:.4g} N m")
        if "saturated_s" in row:
            bits.append(f"saturated {row['saturated_s']:.3g} s")
        parts.append(f"{joint} " + ", ".join(bits))
    return "summary: " + ("; ".join(parts) if parts else "no driven joint")


def _cavitation_threshold(params=None) -> float:
    if params is None:
        from hydrosim.core.hydraulics.params import ValveCylinderParams

        params = ValveCylinderParams()
    return float(params.cavitation_pressure - params.atmospheric_pressure)


def _stroke(trace: Trace, joint: str) -> float | None:
    for g in trace.geometry:
        if g.type == "tendon" and g.name == f"{joint}_cyl":
            return float(g.size[1] - g.size[0])
    return None


def trace_events(trace: Trace, hydraulics: dict | None = None, driven=None) -> list[Event]:
    """The run's events in time order. ``hydraulics``: joint -> ValveCylinderParams when known (for the
    cavitation threshold), else the defaults. ``driven``: the joints the summary covers (default: all)."""
    t = np.asarray(trace.t, dtype=np.float64)
    n = len(t)
    out: list[Event] = []
    if n:
        for joint in trace.joints:
            sig = trace.signals(joint)
            col = {s: np.asarray(trace.col(joint, s)) for s in sig}
            for s in sig:
                if s.startswith("fault_"):
                    c = col[s]
                    spans = intervals(t, c != 0.0, merge_s=0.0)
                    for a, b in spans:
                        out.append(Event(float(t[a]), "WARN", f"{joint}: fault {s[len('fault_'):]} starts "
                                                              f"(value {c[a]:g})"))
                        if b < n:
                            out.append(Event(float(t[b]), "INFO", f"{joint}: fault {s[len('fault_'):]} ends"))
                elif s.startswith("relief"):
                    out += _interval_events(t, col[s] != 0.0, f"{joint}: relief valve open ({s})")
            if {"spool_cmd", "u", "g", "x0"} <= col.keys():
                wanted = col["x0"] + col["u"] / col["g"]
                sat = _clamped(trace, joint)
                out += _interval_events(t, sat, f"{joint}: spool command clamped (saturated)",
                                        detail=lambda a, b, w=wanted: f"law asks {w[a]:+.3g}")
            if {"p1", "p2"} <= col.keys():
                pcav = _cavitation_threshold((hydraulics or {}).get(joint))
                low = np.minimum(col["p1"], col["p2"])
                out += _interval_events(t, low < pcav, f"{joint}: cavitation (a chamber below "
                                                       f"{pcav / 1e6:.3g} MPa gauge)")
            stroke = _stroke(trace, joint)
            if "piston_pos" in col and stroke is not None:
                y = col["piston_pos"]
                out += _interval_events(t, (y < 0.0) | (y > stroke), f"{joint}: cylinder end-stop contact",
                                        detail=lambda a, b, y=y: "retracted end" if y[a] < 0 else "extended end")
        # the hydraulic power unit (a circuit/ group): relief open, pump at full displacement (the accumulator's
        # empty time is in metrics.json: the trace does not hold its precharge volume)
        c = {s: np.asarray(trace.col("circuit", s)) for s in trace.signals("circuit")}
        if "Q_relief" in c:
            out += _interval_events(t, c["Q_relief"] > 0.0, "power unit: relief valve open")
        if "swash" in c:
            out += _interval_events(t, c["swash"] >= 1.0 - 1e-9, "power unit: pump at full displacement "
                                                                 "(saturated)")
    if trace.status == "complete" and n:
        out.append(Event(float(t[-1]), "INFO", f"run complete: {float(t[-1] - t[0]):.4g} s simulated"))
    if trace.status != "complete":
        level = "WARN" if trace.status == "partial" else "ERROR"
        when = float(t[-1]) if n else 0.0
        out.append(Event(when, level, f"run {trace.status}: {trace.message}".rstrip(": ")))
    if n:
        out.append(Event(float(t[-1]), "INFO", _summary_text(trace, trace.joints if driven is None else driven)))
    out.sort(key=lambda e: e.t)
    return out
