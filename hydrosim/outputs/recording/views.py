"""The default layout of a recording (a Rerun blueprint), its application id and its name.

It reads at 1440x900 and up: the 3D arm over the events in a left column of a quarter of the width; on the
right one tab per joint (the joint the recording is about first), each with sub-tabs by question (tracking;
actuator and hydraulics; observer and law: :data:`hydrosim.outputs.layout.QUESTIONS`), each a grid of at most
two columns; the joints held still in one small tab; the power unit in its own. Every plot's time axis is linked
to the others' (``rrb.TimeAxis(link=LinkToGlobal)``): zooming one zooms all. A legend only on a plot with several
lines. The viewer keeps one layout per application id, hence :func:`layout_application_id`.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence

import rerun.blueprint as rrb
from rerun.blueprint.encodings import TextLogColumn

from hydrosim.core.trace import Trace
from hydrosim.outputs.layout import QUESTIONS, TRACKING, focus_joint, identical_runs, joint_order
from hydrosim.outputs.recording.context import RunContext, run_context
from hydrosim.outputs.recording.geometry import camera_eye
from hydrosim.outputs.recording.paths import TIMELINE, entity_root, joint_entity
from hydrosim.outputs.recording.series import DIFF, as_mapping, line_count, plan, shared_inputs

__all__ = ["COLOR_NAMES", "LEFT_SHARE", "blueprint", "layout_application_id", "recording_name"]

#: the names of the runs' colours (hydrosim.outputs.recording.paths.PALETTE), for the 3D view's title
COLOR_NAMES = ("blue", "orange", "green", "red", "purple", "brown", "pink", "olive", "cyan")
LEFT_SHARE = (1, 3)  # the 3D and events column: a quarter of the width
MAX_COLUMNS = 2


def _linked() -> rrb.TimeAxis:
    return rrb.TimeAxis(link=rrb.components.LinkAxis.LinkToGlobal)


def _view(name: str, contents: list[str], lines: int) -> rrb.TimeSeriesView:
    legend = rrb.PlotLegend(corner=rrb.Corner2D.RightTop, visible=lines > 1)
    return rrb.TimeSeriesView(name=name, origin="/", contents=contents, plot_legend=legend, axis_x=_linked())


def _grid(views: list, name: str):
    if len(views) <= 2:
        return rrb.Vertical(*views, name=name)
    return rrb.Grid(*views, grid_columns=MAX_COLUMNS, name=name)


def _drawn(mapping: Mapping[str, Trace]) -> list[str]:
    """The runs drawn: a run bit-identical to an earlier one is that one's lines (named ``a = b``)."""
    twins = {b for _, b in identical_runs(mapping)} if len(mapping) > 1 else set()
    return [p for p in mapping if p not in twins]


def blueprint(trace: Trace | Mapping[str, Trace], prefixes: Sequence[str] = ("",), *, focus: str | None = None,
              contexts: Mapping[str, RunContext] | None = None, collapse_held: bool = True) -> rrb.Blueprint:
    """The default layout (see the module docstring). ``trace`` may be a Mapping prefix -> Trace (as given to
    :func:`hydrosim.outputs.recording.write_recording`); its keys are then the prefixes. Each plot overlays
    every run, one colour per run; an input bit-identical in every run (ref, disturbance) is shown once."""
    if isinstance(trace, Mapping):
        mapping = as_mapping(trace)
    else:
        mapping = {p: trace for p in (list(prefixes) or [""])}
    labels = list(mapping)
    compare = len(labels) > 1
    shared = shared_inputs(mapping) if compare else set()
    drawn = _drawn(mapping)
    tabs_plan, held = plan(mapping, focus, contexts, collapse_held=collapse_held)

    def nominal(prefix: str, joint: str):
        return run_context((contexts or {}).get(prefix)).nominal.get(joint)

    tabs = []
    for tab in tabs_plan:
        by_question: dict[str, list] = {q: [] for q in QUESTIONS}
        for plot in tab.plots:
            contents, lines = [], 0
            own = [s for s in plot.series if not s.given and (s.primary or not compare)]
            for p in drawn:
                if not compare or own:
                    contents.append(f"+ {joint_entity(tab.joint, plot.key, p)}")
                    lines += len(own) if compare else line_count(mapping[p], tab.joint, plot, nominal(p, tab.joint))
            given = [s for s in plot.series if s.given]
            for i, p in enumerate(drawn if compare else []):
                if given and (i == 0 or not all(f"{tab.joint}/{s.column}" in shared for s in given)):
                    contents.append(f"+ {joint_entity(tab.joint, plot.key, p)}/given")
                    lines += len(given)
            if plot.limits:
                contents.append(f"+ {joint_entity(tab.joint, plot.key, drawn[0])}/limits")
            if plot.fault_windows:
                contents += [f"+ {joint_entity(tab.joint, plot.key, p)}/faults" for p in drawn]
            by_question[plot.question].append(_view(plot.title_for(compare), contents, lines))
        if compare and len(drawn) > 1 and any(p.key == "angle" for p in tab.plots):
            by_question[TRACKING].append(_view(
                f"q - q({drawn[0]}) [rad]: difference to the first run",
                [f"+ {joint_entity(tab.joint, DIFF, p)}" for p in drawn[1:]], len(drawn) - 1))
        subtabs = [_grid(views, q) for q, views in by_question.items() if views]
        if len(subtabs) == 1:
            tabs.append(_grid(by_question[next(q for q, v in by_question.items() if v)], tab.name))
        elif subtabs:
            tabs.append(rrb.Tabs(*subtabs, active_tab=0, name=tab.name))
    if held:
        contents = [f"+ {joint_entity(j, 'error', p)}" for j in held for p in drawn]
        tabs.append(_view(f"held still: error q - ref [rad] ({', '.join(held)})", contents,
                          len(held) * len(drawn)))
        tabs[-1] = rrb.Vertical(tabs[-1], name=f"held: {', '.join(held)}")
    first = next(iter(mapping.values()))
    if compare:
        index = {p: i for i, p in enumerate(labels)}
        same = {a: [b for a2, b in identical_runs(mapping) if a2 == a] for a in drawn}
        names = [" = ".join([p, *same[p]]) for p in drawn]
        arm_name = f"arm: {names[0]} solid" + "".join(
            f", {n} {COLOR_NAMES[index[p] % len(COLOR_NAMES)]} ghost" for p, n in zip(drawn[1:], names[1:],
                                                                                     strict=True))
    else:
        arm_name = "arm (overview camera)"
    arm = rrb.Spatial3DView(name=arm_name, origin="/", contents=[f"+ {entity_root(p)}/world/**" for p in drawn],
                            eye_controls=camera_eye(first))
    columns = rrb.TextLogColumns(text_log_columns=[TextLogColumn("EntityPath", visible=False),
                                                   TextLogColumn("LogLevel"), TextLogColumn("Body")])
    log = rrb.TextLogView(name="events", origin="/", contents=[f"+ {entity_root(p)}/events" for p in labels],
                          columns=columns)
    left = rrb.Vertical(arm, log, row_shares=[1, 1])
    if len(tabs) > 1:
        right = rrb.Tabs(*tabs, active_tab=0)
    else:
        right = tabs[0] if tabs else None
    layout = rrb.Horizontal(left, right, column_shares=list(LEFT_SHARE)) if right is not None else left
    return rrb.Blueprint(layout, rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(state="collapsed", timeline=TIMELINE))


def layout_application_id(mapping: Mapping[str, Trace], focus: str | None = None,
                          contexts: Mapping[str, RunContext] | None = None) -> str:
    """``hydrosim-<scenario>-<digest>``: the digest of the entity paths and views (the viewer's layout key)."""
    mapping = as_mapping(mapping)
    tabs, held = plan(mapping, focus, contexts)
    parts = [repr(list(mapping)), repr(_drawn(mapping)), repr(held)]
    for tab in tabs:
        parts.append(repr((tab.joint, tab.name, [(p.key, p.title, p.question, [s.name for s in p.series],
                                                  [lim.name for lim in p.limits], p.fault_windows)
                                                 for p in tab.plots])))
    digest = hashlib.sha1("\n".join(parts).encode()).hexdigest()[:10]
    scen = next(iter(mapping.values())).scenario or "run"
    return f"hydrosim-{scen}-{digest}"


def recording_name(mapping: Mapping[str, Trace], focus: str | None = None) -> str:
    """``<scenario>: <joint> <controller>, ...`` for a run; ``<scenario>: <joint> <a> vs <b> ...`` for a
    comparison."""
    mapping = as_mapping(mapping)
    first = next(iter(mapping.values()))
    if len(mapping) == 1:
        order = [j for j in joint_order(mapping, focus) if j in first.joints]
        return f"{first.scenario}: " + ", ".join(f"{j} {first.controllers.get(j, '?')}" for j in order)
    joint = focus_joint(mapping, focus)
    return f"{first.scenario}: {joint} " + " vs ".join(mapping)
