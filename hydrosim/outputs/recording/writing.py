"""Writing one .rrd file in this process: the properties, every run's series, arm and events, the stored
blueprint, atomically (a temporary file beside the target, moved onto it once complete).

Rerun 0.46 notes (checked by running it): ``rec.save(path, default_blueprint=bp)`` stores the blueprint in the file
(about 5 kB a view: most of a short run's file); ``rec.disconnect()`` writes the footer;
``rec.send_recording_name`` names the recording in the viewer. Each ``RecordingStream`` leaves OS threads and
buffers behind when it is dropped (rerun-io/rerun#2116): the data stream's go with
``rerun_bindings.flush_and_cleanup_orphaned_recordings()`` (what ``rr.init`` does on re-initialisation), which
:func:`write_here` calls; the blueprint stream Rerun creates inside ``save(default_blueprint=...)`` keeps its two
(``RecordingStream``, ``ChunkBatcher``) for the life of the process. Hence the writer process
(:mod:`hydrosim.outputs.recording.sinks`), which is replaced every few dozen recordings.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from uuid import uuid4

import numpy as np
import pyarrow as pa
import rerun as rr
import rerun_bindings

from hydrosim.core.trace import Trace
from hydrosim.outputs import events as run_events
from hydrosim.outputs.layout import (
    CONSTANTS,
    INDISTINGUISHABLE_REL,
    close_text,
    constant_flags,
    focus_joint,
    identical_runs,
    indistinguishable_runs,
)
from hydrosim.outputs.recording.context import RunContext, run_context
from hydrosim.outputs.recording.paths import SINGLE_LABEL, entity_root, run_label, time_column
from hydrosim.outputs.recording.series import as_mapping, log_trace, plan, shared_inputs
from hydrosim.outputs.recording.views import blueprint, layout_application_id, recording_name

__all__ = ["contexts_of", "release_streams", "warm_up", "write_here"]


def contexts_of(mapping: Mapping[str, Trace], scenarios) -> dict[str, RunContext]:
    """prefix -> RunContext, from a Scenario (or RunContext) for every run or a Mapping prefix -> one."""
    if scenarios is None or not isinstance(scenarios, Mapping):
        ctx = run_context(scenarios)
        return {p: ctx for p in mapping}
    return {p: run_context(scenarios.get(p)) for p in mapping}


def release_streams() -> None:
    """End the threads and free the buffers of the recording streams no longer referenced (rerun-io/rerun#2116)."""
    rerun_bindings.flush_and_cleanup_orphaned_recordings()


def warm_up() -> None:
    """What the first recording of a process would otherwise pay for on its way (pyarrow's first conversion of a
    numpy array imports ``numpy.ma``, its first scalar ``dateutil``: ~30 ms of the first file, docs/recordings.md),
    done ahead: the writer process calls it once Rerun is imported, while the run it writes for simulates."""
    pa.array(np.zeros(1, dtype=bool))
    pa.scalar(0.0)


def _facts(mapping: dict[str, Trace], focus: str | None, contexts: Mapping[str, RunContext]) -> dict:
    first = next(iter(mapping.values()))
    facts = {"name": first.scenario, "recording": recording_name(mapping, focus),
             "focus_joint": focus_joint(mapping, focus) or "", "joints": list(first.joints),
             "runs": [p or SINGLE_LABEL for p in mapping], "samples": len(first)}
    if len(first) >= 2:
        facts["sample_period_s"] = float(first.t[1] - first.t[0])
        facts["duration_s"] = float(first.t[-1] - first.t[0] + facts["sample_period_s"])
    facts.update(contexts[next(iter(mapping))].facts)
    if focus:
        facts["compared_joint"] = focus
    return facts


def _constant(col: np.ndarray) -> bool:
    return len(col) > 0 and bool(np.all(col == col[0]))


def _run_facts(tr: Trace, ctx: RunContext, identical_to: list[str], close: list[str]) -> dict:
    out = {"status": tr.status}
    if tr.message:
        out["message"] = tr.message
    for j in tr.joints:
        out[f"{j}.controller"] = tr.controllers.get(j, "")
        for name, value in ctx.gains.get(j, {}).items():
            out[f"{j}.gains.{name}"] = value
        for flag in constant_flags([tr], j):
            out[f"{j}.{flag} (constant)"] = float(tr.col(j, flag)[0])
        for c in CONSTANTS:
            col = tr.columns.get(f"{j}/{c}")
            if col is not None and _constant(col):
                out[f"{j}.{c}"] = float(col[0])
    for j, row in run_events.run_summary(tr).items():
        for k, v in row.items():
            out[f"{j}.{k}"] = v
    if identical_to:
        out["identical_to"] = identical_to
    if close:
        out["indistinguishable_from"] = close
    return out


def _close_text(a: str, b: str, rel: float, column: str, diff: float) -> str:
    return f"{a} ~ {b}: {close_text(rel, column, diff)}"


def _send_properties(rec, mapping, focus, contexts, pairs, close) -> None:
    rec.send_property("scenario", rr.AnyValues(**_facts(mapping, focus, contexts)))
    for prefix, tr in mapping.items():
        twins = [a if b == prefix else b for a, b in pairs if prefix in (a, b)]
        near = [a if b == prefix else b for a, b, *_ in close if prefix in (a, b)]
        rec.send_property(f"runs/{prefix or SINGLE_LABEL}", rr.AnyValues(**_run_facts(tr, contexts[prefix], twins,
                                                                                        near)))
    if pairs:
        rec.send_property("identical_runs", rr.AnyValues(pairs=[f"{a} = {b}" for a, b in pairs]))
    if close:
        rec.send_property("indistinguishable_runs", rr.AnyValues(pairs=[_close_text(*c) for c in close]))


def _log_events(rec, trace: Trace, prefix: str, ctx: RunContext, driven: Sequence[str],
                extra: Sequence[tuple[float, str, str]] = (), compare: bool = False) -> None:
    """The run's events as ``TextLog`` entries, named ``<label>: ...`` in a comparison."""
    events = [(e.t, e.level, e.text) for e in run_events.trace_events(trace, ctx.hydraulics, driven=driven)]
    events += list(extra)
    if not events:
        return
    events.sort(key=lambda e: e[0])
    label = run_label(prefix)
    rec.send_columns(f"{entity_root(prefix)}/events", indexes=[time_column(np.array([e[0] for e in events]))],
                     columns=rr.TextLog.columns(text=[f"{label}: {e[2]}" if compare else e[2] for e in events],
                                                level=[e[1] for e in events]))


def write_here(path: str | os.PathLike[str], traces: Trace | Mapping[str, Trace], *,
               application_id: str | None = None, scenarios=None, focus: str | None = None) -> str:
    """:func:`hydrosim.outputs.recording.write_recording` in this process."""
    mapping = as_mapping(traces)
    contexts = contexts_of(mapping, scenarios)
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    bp = blueprint(mapping, focus=focus, contexts=contexts)
    app = application_id or layout_application_id(mapping, focus, contexts)
    recording_id = str(uuid4())
    compare = len(mapping) > 1
    pairs = identical_runs(mapping) if compare else []
    close = indistinguishable_runs(mapping) if compare else []
    shared = shared_inputs(mapping) if compare else set()
    tabs, held = plan(mapping, focus, contexts)
    driven = [t.joint for t in tabs]
    twins = {b for _, b in pairs}
    first = next(iter(mapping.values()))

    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=directory)
    os.close(fd)
    tmp = Path(tmp_name)
    rec = None
    try:
        rec = rr.RecordingStream(app, recording_id=recording_id)
        rec.save(tmp, default_blueprint=bp)
        rec.send_recording_name(recording_name(mapping, focus))
        _send_properties(rec, mapping, focus, contexts, pairs, close)
        rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        for run_index, (prefix, tr) in enumerate(mapping.items()):
            t0 = float(tr.t[0]) if len(tr) else 0.0
            extra = [(t0, "WARN", f"bit-identical to {a}: not written again, its lines are {a}'s")
                     for a, b in pairs if b == prefix]
            extra += [(t0, "WARN", f"indistinguishable from {a} (tolerance {INDISTINGUISHABLE_REL:g}): "
                                   f"{close_text(rel, col, diff)}")
                      for a, b, rel, col, diff in close if b == prefix]
            if prefix not in twins:  # a bit-identical twin is referenced (events, properties), not written again
                same = [b for a, b in pairs if a == prefix]
                log_trace(rec, tr, prefix, run_index=run_index, compare=compare, shared=shared,
                          context=contexts[prefix], legend_label=" = ".join([prefix, *same]) if same else None,
                          tabs=tabs, held=held, first=first)
            _log_events(rec, tr, prefix, contexts[prefix], driven, extra, compare)
        rec.disconnect()  # flushes and writes the footer
        rec = None
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp made it 0600
        os.replace(tmp, path)
    except BaseException:
        if rec is not None:
            try:
                rec.disconnect()
            except Exception:  # the original error matters more
                pass
        rec = None
        tmp.unlink(missing_ok=True)
        raise
    finally:
        release_streams()
    return recording_id

