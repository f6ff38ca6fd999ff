"""The plots' data: which joints get which plots (:func:`plan`, shared with the blueprint) and the logging of a
run's series (:func:`log_trace`): one entity per plot and run, several lines per entity, in display units.

Under a run's root ``/<label>/joints/<joint>/<plot>``: the plot's lines (a single run: its inputs too, after the
outputs, drawn thin and grey; an input zero over the whole run, e.g. no disturbance, is left out);
``<plot>/given``: a comparison's inputs of that plot (shown once when bit-identical in every run);
``<plot>/limits``: the plot's limit lines (the first run only); ``<plot>/faults``: the fault windows of a faulted
joint's tracking plots (the line again, wide and red, where a fault is active); ``joints/<joint>/diff``: in a
comparison, each later run's q less the first run's. A joint held still in every run (and not the one the
recording is about) has only its error logged: the held joints share one small tab.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from hydrosim.core.trace import Trace
from hydrosim.outputs.events import run_summary
from hydrosim.outputs.layout import (
    CIRCUIT,
    Plot,
    Series,
    constant_flags,
    is_held,
    joint_order,
    joint_plots,
)
from hydrosim.outputs.recording.context import RunContext, run_context
from hydrosim.outputs.recording.geometry import log_arm
from hydrosim.outputs.recording.paths import (
    FAULT,
    FAULT_WIDTH,
    GIVEN,
    GIVEN_WIDTH,
    LIMIT,
    LIMIT_WIDTH,
    OUTPUT_WIDTH,
    PALETTE,
    joint_entity,
    run_color,
    run_label,
    send_series,
    time_column,
    tint,
)

__all__ = ["DIFF", "JointTab", "as_mapping", "joint_signals", "line_count", "log_trace", "plan", "shared_inputs"]

DIFF = "diff"  # the entity of a comparison's difference-to-the-first-run plot
POWER_UNIT = "power unit"


@dataclass(frozen=True)
class JointTab:
    joint: str
    name: str
    plots: tuple[Plot, ...]


def as_mapping(traces: Trace | Mapping[str, Trace]) -> dict[str, Trace]:
    if isinstance(traces, Trace):
        return {"": traces}
    if not isinstance(traces, Mapping) or not traces:
        raise TypeError("traces must be a Trace or a non-empty Mapping prefix -> Trace")
    out = {}
    for prefix, tr in traces.items():
        if not isinstance(tr, Trace):
            raise TypeError(f"traces[{prefix!r}] is not a Trace")
        out[str(prefix)] = tr
    return out


def _split_column(name: str) -> tuple[str, str]:
    joint, sep, signal = name.partition("/")
    if not sep or not joint or not signal:
        raise ValueError(f"trace column {name!r} is not named '<joint>/<signal>'")
    return joint, signal


def joint_signals(traces: Iterable[Trace]) -> dict[str, list[str]]:
    """joint -> signals (union over the traces, in first-seen order); joints in model order."""
    out: dict[str, list[str]] = {}
    for tr in traces:
        for j in tr.joints:
            out.setdefault(j, [])
        for name in tr.columns:
            joint, signal = _split_column(name)
            sigs = out.setdefault(joint, [])
            if signal not in sigs:
                sigs.append(signal)
    return out


def shared_inputs(traces: Mapping[str, Trace]) -> set[str]:
    """The input columns (ref, disturbance) that are bit-identical in every run."""
    trs = list(traces.values())
    out = set()
    for name in trs[0].columns:
        if name.rpartition("/")[2] not in ("ref", "disturbance"):
            continue
        first = np.asarray(trs[0].columns[name]).tobytes()
        if all(name in tr.columns and np.asarray(tr.columns[name]).tobytes() == first for tr in trs[1:]):
            out.add(name)
    return out


def _first(contexts: Mapping[str, RunContext], attr: str, joint: str):
    return next((getattr(c, attr)[joint] for c in contexts.values() if joint in getattr(c, attr)), None)


def _tab_name(joint: str, mapping: Mapping[str, Trace]) -> str:
    if joint == CIRCUIT:
        return POWER_UNIT
    ctrls = list(dict.fromkeys(tr.controllers.get(joint) or "?" for tr in mapping.values() if joint in tr.joints))
    return f"{joint}: {' vs '.join(ctrls)}" if len(ctrls) <= 3 else f"{joint}: {len(ctrls)} controllers"


def plan(mapping: Mapping[str, Trace], focus: str | None = None, contexts: Mapping[str, RunContext] | None = None,
         collapse_held: bool = True) -> tuple[list[JointTab], list[str]]:
    """(the joints' tabs in tab order, the joints held still in every run, which share one small tab; none with
    ``collapse_held=False``, e.g. a live view, whose first chunk cannot tell)."""
    contexts = {p: run_context((contexts or {}).get(p)) for p in mapping}
    signals = joint_signals(mapping.values())
    order = joint_order(mapping, focus)
    held = [j for j in order[1:] if collapse_held and j != CIRCUIT
            and all(is_held(tr, j) for tr in mapping.values() if j in tr.joints)]
    tabs = []
    for joint in order:
        if joint in held:
            continue
        plots = joint_plots(joint, signals.get(joint, []), _first(contexts, "nominal", joint),
                            constant=constant_flags(list(mapping.values()), joint),
                            limits=_first(contexts, "limits", joint))
        tabs.append(JointTab(joint, _tab_name(joint, mapping), tuple(plots)))
    return tabs, held


def _values(trace: Trace, joint: str, s: Series, nominal) -> np.ndarray:
    col = trace.col
    if s.derive == "spool_u":
        return col(joint, "x0") + col(joint, "u") / col(joint, "g")
    if s.derive == "d_true":
        J, B = nominal
        return J * col(joint, "qdd") + B * col(joint, "qd") - col(joint, "u")
    if s.derive in ("minus_q", "minus_qd"):
        return np.asarray(col(joint, s.column), dtype=np.float64) - col(joint, s.derive[len("minus_"):])
    return np.asarray(col(joint, s.column), dtype=np.float64) * s.scale


def _merge_identical(names: list[str], colors: list, values: list[np.ndarray], widths: list[float]):
    """One line for series with bit-identical values (e.g. y = q without sensor effects, u = applied below the
    torque limit), named ``"a = b"``: the same picture, and no data logged twice."""
    out, seen = ([], [], [], []), []
    for name, color, v, w in zip(names, colors, values, widths, strict=True):
        key = np.asarray(v, dtype=np.float64).tobytes()
        if key in seen:
            i = seen.index(key)
            out[0][i] = f"{out[0][i]} = {name.split(': ', 1)[-1]}"
            out[3][i] = max(out[3][i], w)
            continue
        seen.append(key)
        for lst, x in zip(out, (name, color, v, w), strict=True):
            lst.append(x)
    return out


def line_count(trace: Trace, joint: str, plot: Plot, nominal=None) -> int:
    """The lines a single run's plot draws: its series in the trace, less an input zero over the run, bit-identical
    ones counted once (as :func:`log_trace` logs them)."""
    present = [s for s in plot.series if f"{joint}/{s.column}" in trace.columns
               and (s.derive != "d_true" or nominal is not None)]
    if not len(trace):
        return len(present)
    present = [s for s in present if not s.given or np.any(trace.col(joint, s.column) != 0.0)]
    return len({_values(trace, joint, s, nominal).tobytes() for s in present})


def _fault_mask(trace: Trace, joint: str) -> np.ndarray | None:
    sig = trace.signals(joint)
    cols = [trace.col(joint, s) != 0.0 for s in sig if s.startswith("fault_")]
    if "faults_active" in sig:
        cols.append(trace.col(joint, "faults_active") > 0)
    return np.any(cols, axis=0) if cols else None


def log_trace(
    rec, trace: Trace, prefix: str = "", *, static_geometry: bool = True, run_index: int = 0,
    series_lines: bool = True, compare: bool = False, shared: Iterable[str] = (), context: RunContext | None = None,
    live: bool = False, legend_label: str | None = None,
    tabs: Sequence[JointTab] | None = None, held: Sequence[str] = (), first: Trace | None = None,
) -> None:
    """Log ``trace`` into ``rec`` under ``/<prefix>`` (``/run`` when empty): its plots' series and the 3D arm
    (see the module docstring).

    ``compare``: a run of a comparison (one line per run for each plot's primary series, named by the run's
    label, in the run's colour; a ghosted arm after the first run; ``first``: the first run, for the difference
    plot); ``shared``: the columns ``"<joint>/<signal>"`` of inputs that are bit-identical in every run (named
    without the label, grey); ``tabs``, ``held``: :func:`plan` of the recording (default: of this trace). Calling
    it again with later rows of the same run appends to the timeline (pass ``static_geometry=False`` and
    ``series_lines=False`` after the first chunk, and ``live=True`` for every chunk: no row thinning, no merging
    of identical series, no limit lines or fault windows).
    """
    n = len(trace)
    label = legend_label or run_label(prefix)
    shared = set(shared)
    times = time_column(trace.t) if n else None
    base = run_color(run_index)
    context = run_context(context)
    summary = run_summary(trace) if compare and n else {}
    if tabs is None:
        tabs, held = plan({prefix: trace}, None, {prefix: context}, collapse_held=not live)

    def send(path, names, colors, values, widths, thin=True):
        if n and not live:  # a live chunk keeps every series (later chunks must match the first)
            names, colors, values, widths = _merge_identical(names, colors, values, widths)
        send_series(rec, path, names, colors, values, trace.t, times, n, series_lines, thin=thin and not live,
                    widths=widths if len(set(widths)) > 1 or widths[:1] != [OUTPUT_WIDTH] else None)

    for tab in tabs:
        joint = tab.joint
        if joint != CIRCUIT and joint not in trace.joints:
            continue
        nominal = context.nominal.get(joint)
        mask = _fault_mask(trace, joint) if n and not live else None
        for plot in tab.plots:
            present = [s for s in plot.series if f"{joint}/{s.column}" in trace.columns
                       and (s.derive != "d_true" or nominal is not None)]
            series_all = [s for s in present if s.primary or not compare]
            # a single run: its inputs in the plot's entity (one time index fewer); a comparison: apart, so that an
            # input the same in every run is shown once
            given = [s for s in series_all if s.given]
            own = [s for s in series_all if not s.given]
            if not compare and n and not live:  # an input that is zero over the whole run draws nothing useful
                given = [s for s in given if np.any(trace.col(joint, s.column) != 0.0)]
            parts = (("", own), ("/given", given)) if compare else (("", own + given),)
            for sub, series in parts:
                if not series:
                    continue
                names, colors, widths = [], [], []
                outputs = [s for s in series if not s.given]
                for k, s in enumerate(series):
                    common = s.given and f"{joint}/{s.column}" in shared
                    if not compare or common:
                        names.append(s.name)
                    elif len(outputs) == 1 and not s.given:
                        metric = summary.get(joint, {}).get("rms_error") if plot.key == "error" else None
                        names.append(label if metric is None else f"{label} (rms {metric:.3g})")
                    else:
                        names.append(f"{label}: {s.name}")
                    if s.given:
                        colors.append(GIVEN[k % 2] if (common or not compare) else tint(base, 2 + k))
                        widths.append(GIVEN_WIDTH)
                    else:
                        colors.append(tint(base, k) if compare else PALETTE[k % len(PALETTE)])
                        widths.append(OUTPUT_WIDTH)
                values = [_values(trace, joint, s, nominal) for s in series] if n else []
                send(joint_entity(joint, plot.key, prefix) + sub, names, colors, values, widths)
            if live or not n or not own:
                continue
            if plot.limits and run_index == 0:
                path = joint_entity(joint, plot.key, prefix) + "/limits"
                ends = trace.t[[0, -1]]
                send_series(rec, path, [lim.name for lim in plot.limits], [LIMIT] * len(plot.limits),
                            [np.full(2, lim.value) for lim in plot.limits], ends, time_column(ends), 2, True,
                            thin=False, widths=[LIMIT_WIDTH] * len(plot.limits))
            if plot.fault_windows and mask is not None and mask.any():
                v = np.where(mask, _values(trace, joint, own[0], nominal), np.nan)
                send(joint_entity(joint, plot.key, prefix) + "/faults",
                     ["fault on" if not compare else f"{label}: fault on"], [(*FAULT, 0x70)], [v], [FAULT_WIDTH])
        if compare and first is not None and run_index > 0 and n and not live and joint != CIRCUIT \
                and f"{joint}/q" in first.columns and f"{joint}/q" in trace.columns and len(first) == n:
            send(joint_entity(joint, DIFF, prefix), [label], [base],
                 [trace.col(joint, "q") - first.col(joint, "q")], [OUTPUT_WIDTH])
    for k, joint in enumerate(held):
        if joint in trace.joints and f"{joint}/error" in trace.columns:
            color = tint(base, k) if compare else PALETTE[k % len(PALETTE)]
            send(joint_entity(joint, "error", prefix), [f"{label}: {joint}" if compare else joint], [color],
                 [trace.col(joint, "error")] if n else [], [OUTPUT_WIDTH])

    ghost = run_color(run_index) if compare and run_index > 0 else None
    log_arm(rec, trace, prefix, static_geometry=static_geometry, ghost_rgb=ghost, floor=run_index == 0)
