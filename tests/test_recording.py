"""Tests of hydrosim.outputs.recording: plots, files and ids, tabs, the blueprint, atomic writes, the cost and
runs told apart, from synthetic Traces written to .rrd and read back (the 3D scene, the events and overlays and
the live sinks: tests/test_recording_scene.py, _events.py, _live.py; shared helpers: tests/recording_support.py)."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import uuid
from pathlib import Path

import numpy as np
import pyarrow.compute as pc
import pytest
import rerun as rr
import rerun.blueprint as rrb
from recording_support import (
    blueprint_strings,
    entity_paths,
    full_rows,
    make_trace,
    properties,
    read_static,
    read_temporal,
    rrd_batches,
    rrd_reader,
    rrd_verify,
    views_in,
)
from rerun.chunk import RrdReader

from hydrosim.core.trace import Trace
from hydrosim.outputs import recording
from hydrosim.outputs.events import trace_events
from hydrosim.outputs.layout import focus_joint, joint_order, joint_plots
from hydrosim.outputs.recording import blueprint, log_trace, sim_time_ns, write_recording


@pytest.fixture
def trace() -> Trace:
    return make_trace()


# ---------------------------------------------------------------------------------------- plots
def test_every_plot_holds_its_columns_in_display_units(tmp_path, trace):
    path = tmp_path / "run.rrd"
    write_recording(path, trace)
    for joint in trace.joints:
        for plot in joint_plots(joint, trace.signals(joint)):
            names, values = full_rows(path, recording.joint_entity(joint, plot.key), len(trace))
            expected = [trace.col(joint, s.column) * s.scale for s in plot.series]
            # series with bit-identical values are one line named "a = b"
            assert len(names) == values.shape[1] <= len(expected)
            for name, col in zip(names, values.T, strict=True):
                first = name.split(" = ")[0]
                s = next(s for s in plot.series if s.name == first)
                np.testing.assert_array_equal(col, trace.col(joint, s.column) * s.scale)


def test_plot_titles_carry_units_and_the_sign_convention(trace):
    titles = {p.key: p.title for p in joint_plots("elbow", trace.signals("elbow") + ["spool", "spool_cmd", "g",
                                                                                     "x0", "p1", "p2", "Q_A"])}
    assert titles["angle"] == "angle [rad], + = link 3 out"
    assert titles["error"] == "error q - ref [rad]"
    assert titles["torque"].startswith("torque [N m]")
    assert "[normalised" in titles["spool"] and "[MPa gauge]" in titles["pressure"] and "[L/min]" in titles["flow"]
    assert titles["flags"] == "flags [0/1]"


def test_valve_plot_shows_the_law_command_as_a_spool_command_and_pressures_in_mpa(tmp_path):
    tr = make_trace(n=50)
    n = len(tr)
    extra = {"elbow/spool": np.linspace(-0.2, 0.3, n), "elbow/spool_cmd": np.linspace(-0.25, 0.3, n),
             "elbow/g": np.full(n, 4.0e4), "elbow/x0": np.full(n, -0.05), "elbow/p1": np.linspace(5e6, 9e6, n),
             "elbow/p2": np.linspace(8e6, 1e7, n), "elbow/Q_A": np.linspace(-1e-4, 1e-4, n)}
    tr = dataclasses.replace(tr, columns={**tr.columns, **extra})
    path = tmp_path / "valve.rrd"
    write_recording(path, tr)
    names, v = full_rows(path, recording.joint_entity("elbow", "spool"), n)
    assert names == ["spool", "cmd", "x0+u/g"]
    np.testing.assert_allclose(v[:, 2], -0.05 + tr.col("elbow", "u") / 4.0e4, rtol=0, atol=1e-15)
    _, p = full_rows(path, recording.joint_entity("elbow", "pressure"), n)
    np.testing.assert_allclose(p[:, 0], extra["elbow/p1"] / 1e6)
    _, q = full_rows(path, recording.joint_entity("elbow", "flow"), n)
    np.testing.assert_allclose(q[:, 0], extra["elbow/Q_A"] * 60_000.0)
    # without a valve u is in the torque plot; with one it is not (an equivalent torque, not the valve's)
    torque_names = read_static(path, recording.joint_entity("elbow", "torque"), "SeriesLines:names")
    assert "u" not in torque_names and "applied" in torque_names
    assert "u" in read_static(path, recording.joint_entity("shoulder", "torque"), "SeriesLines:names")
    # g and x0 are constants: recording properties, not series
    props = properties(path)
    assert props["runs/run"]["elbow.g"] == [4.0e4] and props["runs/run"]["elbow.x0"] == [-0.05]




def test_sim_time_is_rounded_to_the_nanosecond(tmp_path):
    # rr.TimeColumn(duration=<float s>) truncates t * 1e9: 1.025 s would become 1,024,999,999 ns.
    tr = make_trace(n=1100)
    path = tmp_path / "run.rrd"
    write_recording(path, tr)
    times, _ = read_temporal(path, recording.joint_entity("shoulder", "error"), "Scalars:scalars")
    np.testing.assert_array_equal(times, np.arange(len(tr)) * 1_000_000)
    assert times[1025] == 1_025_000_000


def test_changing_rows_keeps_exactly_the_ends_of_each_run_of_equal_rows():
    rng = np.random.default_rng(0)
    block = np.repeat(rng.integers(0, 3, size=(40, 2)).astype(float), rng.integers(1, 6, size=40), axis=0)
    keep = recording.changing_rows(block)
    assert keep[0] and keep[-1]
    kept = np.flatnonzero(keep)
    # filling each dropped row with the kept row before it gives the block back exactly
    filled = block[kept[np.searchsorted(kept, np.arange(len(block)), side="right") - 1]]
    np.testing.assert_array_equal(filled, block)
    # and no row is kept that equals both neighbours
    inner = np.arange(1, len(block) - 1)
    both = np.all(block[inner] == block[inner - 1], axis=1) & np.all(block[inner] == block[inner + 1], axis=1)
    assert not np.any(keep[inner][both])


def test_distinct_colours_within_every_plot_and_one_colour_per_run(tmp_path):
    tr1, tr2 = make_trace(phase=0.0), make_trace(phase=1.0)
    single = tmp_path / "one.rrd"
    write_recording(single, tr1)
    for plot in joint_plots("elbow", tr1.signals("elbow")):
        colors = read_static(single, recording.joint_entity("elbow", plot.key), "SeriesLines:colors")
        assert len(set(colors)) == len(colors), plot.key
    cmp = tmp_path / "cmp.rrd"
    write_recording(cmp, {"a": tr1, "b": tr2})
    first = {}
    for plot in joint_plots("elbow", tr1.signals("elbow")):
        for label in ("a", "b"):
            names = read_static(cmp, recording.joint_entity("elbow", plot.key, label), "SeriesLines:names")
            colors = read_static(cmp, recording.joint_entity("elbow", plot.key, label), "SeriesLines:colors")
            assert all(n == label or n.startswith((f"{label}: ", f"{label} (rms ")) for n in names)
            first.setdefault(label, set()).add(colors[0])  # a run's first series: its colour
    assert len(first["a"]) == 1 and len(first["b"]) == 1 and first["a"] != first["b"]


# -------------------------------------------------------------------------------- files and ids
def test_two_recordings_have_fresh_ids_verify_and_store_a_blueprint(tmp_path, trace):
    ids = []
    for name in ("a.rrd", "b.rrd"):
        path = tmp_path / name
        rid = write_recording(path, trace)
        reader = rrd_reader(path)
        (entry,) = reader.recordings()
        assert entry.recording_id == rid
        assert uuid.UUID(rid).version == 4
        assert reader.blueprints(), "no stored blueprint"
        result = rrd_verify(path)
        assert result.returncode == 0, result.stdout + result.stderr
        ids.append(rid)
    assert ids[0] != ids[1]
    assert sorted(os.listdir(tmp_path)) == ["a.rrd", "b.rrd"]  # no temp files left


def test_an_application_id_per_layout(tmp_path, trace):
    """The viewer keeps one layout per application id: two recordings share one only if their layouts match."""
    def app(traces, **kw):
        path = tmp_path / f"{uuid.uuid4()}.rrd"
        write_recording(path, traces, **kw)
        return rrd_reader(path).recordings()[0].application_id

    single, again = app(trace), app(make_trace(phase=3.0))
    cmp = app({"pid": trace, "smc": make_trace(phase=1.0)})
    other_signals = app(make_trace(controller_signals={"elbow": ("s", "s_hat")}))
    assert single == again  # same entities and views
    assert len({single, cmp, other_signals}) == 3
    assert single.startswith("hydrosim-synthetic-")
    assert app(trace, application_id="bench") == "bench"


def test_recording_name_and_facts(tmp_path, trace):
    path = tmp_path / "run.rrd"
    write_recording(path, trace)
    names = [ch.to_record_batch().column("RecordingInfo:name").to_pylist()[-1] for ch in rrd_reader(path).stream()
             if ch.entity_path == "/__properties" and "RecordingInfo:name" in ch.to_record_batch().schema.names]
    assert names == [["synthetic: elbow smcspo, shoulder pid"]]  # in tab order: the focus joint first
    facts = properties(path)["scenario"]
    assert facts["name"] == ["synthetic"] and facts["samples"] == [len(trace)]
    assert facts["sample_period_s"] == pytest.approx([1e-3])
    assert facts["focus_joint"] == ["elbow"] and facts["joints"] == ["shoulder", "elbow"]


# ------------------------------------------------------------------------------------ tab order
def test_first_tab_is_the_joint_the_recording_is_about(trace):
    assert focus_joint([trace]) == "elbow"  # driven, and not a PID
    held = make_trace()
    cols = dict(held.columns)
    cols["elbow/ref"] = np.zeros(len(held))
    cols["elbow/q"] = np.zeros(len(held))
    held = dataclasses.replace(held, columns=cols)
    assert focus_joint([held]) == "shoulder"
    assert joint_order([held]) == ["shoulder", "elbow"]  # the joint held still last
    faulted = dataclasses.replace(trace, columns={**trace.columns, "shoulder/fault_0_bias": np.ones(len(trace))})
    assert focus_joint([faulted]) == "shoulder"
    assert focus_joint([trace], "shoulder") == "shoulder"  # e.g. the compared joint
    tabs = blueprint(held).root_container.contents[1]
    # the joint held still: one small tab of its error, and only that is recorded of it
    assert [str(t.name) for t in tabs.contents] == ["shoulder: pid", "held: elbow"]
    assert tabs.active_tab is not None
    (view,) = views_in(tabs.contents[1]).values()
    assert [str(c) for c in view.contents] == ["+ /run/joints/elbow/error"]


# -------------------------------------------------------------------------------------- blueprint


def _prop(view, archetype: str) -> list:
    return [b.as_arrow_array().to_pylist() for b in view.properties[archetype].as_component_batches()]


def test_blueprint_layout_reads_at_1440x900(trace):
    """At most two columns of plots, a joint's plots in sub-tabs by question, the 3D and events column a quarter
    of the width, every time axis linked, a legend only where a plot has several lines."""
    from hydrosim.outputs.layout import QUESTIONS

    bp = blueprint(trace)
    root = bp.root_container
    assert isinstance(root, rrb.Horizontal) and list(root.column_shares) == [1, 3]
    views = views_in(root)
    arm = next(v for v in views.values() if isinstance(v, rrb.Spatial3DView))
    assert [str(c) for c in arm.contents] == ["+ /run/world/**"]
    assert isinstance(views["events"], rrb.TextLogView)
    tabs = root.contents[1]
    assert isinstance(tabs, rrb.Tabs)
    elbow = tabs.contents[0]
    assert isinstance(elbow, rrb.Tabs) and str(elbow.name) == "elbow: smcspo"
    assert [str(t.name) for t in elbow.contents] == [q for q in QUESTIONS if q != "actuator & hydraulics"]
    tracking = views_in(elbow.contents[0])
    assert [str(c) for c in tracking["angle [rad], + = link 3 out"].contents] == ["+ /run/joints/elbow/angle"]
    assert [str(c) for c in tracking["error q - ref [rad]"].contents] == ["+ /run/joints/elbow/error"]

    def containers(c):
        yield c
        for x in c.contents:
            if not isinstance(x, rrb.View):
                yield from containers(x)

    for c in containers(root):
        if isinstance(c, rrb.Grid):
            assert c.grid_columns <= 2
        if isinstance(c, rrb.Horizontal) and c is not root:
            raise AssertionError("plots side by side beyond the grid's two columns")
    for name, v in views.items():
        if isinstance(v, rrb.TimeSeriesView):
            assert _prop(v, "TimeAxis") == [[2]], name  # LinkAxis.LinkToGlobal
    legend = {name: _prop(v, "PlotLegend") for name, v in views.items() if isinstance(v, rrb.TimeSeriesView)}
    assert [True] in legend["angle [rad], + = link 3 out"]  # q, y, ref
    assert [False] in legend["error q - ref [rad]"]  # one line: the title names it


# ------------------------------------------------------------------------------------- atomicity
def _failing_log_trace(rec, trace, prefix="", **kw):
    log_trace(rec, trace, prefix, **kw)  # some data reaches the temp file first
    raise RuntimeError("boom")


def test_failure_leaves_no_file(tmp_path, trace, monkeypatch):
    monkeypatch.setattr(recording.writing, "log_trace", _failing_log_trace)  # in this process: write_here
    path = tmp_path / "run.rrd"
    with pytest.raises(RuntimeError, match="boom"):
        recording.write_here(path, trace)
    assert os.listdir(tmp_path) == []


def test_failure_leaves_existing_file_unchanged(tmp_path, trace, monkeypatch):
    path = tmp_path / "run.rrd"
    write_recording(path, trace)
    before = path.read_bytes()
    monkeypatch.setattr(recording.writing, "log_trace", _failing_log_trace)
    with pytest.raises(RuntimeError, match="boom"):
        recording.write_here(path, make_trace(phase=2.0))
    assert path.read_bytes() == before
    assert os.listdir(tmp_path) == ["run.rrd"]


def test_success_replaces_existing_file(tmp_path, trace):
    path = tmp_path / "run.rrd"
    path.write_bytes(b"old")
    rid = write_recording(str(path), trace)
    assert rrd_reader(path).recordings()[0].recording_id == rid
    assert os.listdir(tmp_path) == ["run.rrd"]


def test_empty_trace_and_escaped_names(tmp_path):
    tr = Trace("empty", t=np.zeros(0), columns={"my joint/q": np.zeros(0)}, joints=("my joint",), controllers={})
    path = tmp_path / "empty.rrd"
    write_recording(path, tr)
    assert rrd_verify(path).returncode == 0
    assert recording.joint_entity("my joint", "angle") in entity_paths(path)


# ------------------------------------------------------------------------------------------- cost
BUNDLED = sorted(str(p.relative_to(Path(__file__).resolve().parents[1]))
                 for p in (Path(__file__).resolve().parents[1] / "scenarios").glob("**/*.toml")
                 if "sweeps" not in p.parts and "paper" not in p.parent.name)


@pytest.mark.parametrize("scenario", BUNDLED)
def test_recordings_data_is_at_most_twice_the_parquet_and_its_layout_is_bounded(tmp_path, scenario):
    """Sizes are deterministic (not timings). The recording's data (recording.rrd less its stored layout) is at most
    2 x trace.parquet for the bundled scenarios, and the stored layout alone (the same blueprint saved with no
    data) at most 256 kB. Two bounds, not one: the layout is a fixed cost per plot (Rerun stores each view's
    properties, such as the linked time axis and the legend, as chunks of their own), which a short run's
    parquet cannot pay for (paper_smc_vs_pdsmc: 101 kB of layout beside a 159 kB parquet)."""
    from hydrosim import load, run_scenario
    from hydrosim.outputs.parquet import write_parquet
    from hydrosim.outputs.recording.series import as_mapping
    from hydrosim.outputs.recording.writing import contexts_of

    root = Path(__file__).resolve().parents[1]
    r = run_scenario(load(root / scenario))
    write_recording(tmp_path / "recording.rrd", r.trace, scenarios=r.scenario)
    write_parquet(r.trace, tmp_path / "trace.parquet")
    mapping = as_mapping(r.trace)
    layout_only = rr.RecordingStream("hydrosim-layout-size")
    layout_only.save(tmp_path / "layout.rrd", default_blueprint=recording.blueprint(
        mapping, contexts=contexts_of(mapping, r.scenario)))
    layout_only.flush()
    layout = (tmp_path / "layout.rrd").stat().st_size
    data = (tmp_path / "recording.rrd").stat().st_size - layout
    ratio = data / (tmp_path / "trace.parquet").stat().st_size
    assert ratio <= 2.0, f"{scenario}: the recording's data is {ratio:.3f} x trace.parquet"
    assert layout <= 256 * 1024, f"{scenario}: the stored layout is {layout / 1024:.0f} kB"


def test_a_power_unit_run_has_its_tab_and_relief_events(tmp_path):
    """The circuit/ group gets a tab of its own (pressures, flows, accumulator, pump) and its relief opening
    is an event on the timeline."""
    import hydrosim
    from hydrosim.outputs.layout import CIRCUIT, joint_order

    sc = hydrosim.load("circuit/elbow_relief_stall", {"duration": 1.5})
    tr = hydrosim.run(sc)
    assert CIRCUIT in joint_order({"": tr})
    texts = [e.text for e in trace_events(tr)]
    assert any("power unit: relief valve open" in x for x in texts)
    path = tmp_path / "r.rrd"
    recording.write_recording(path, tr, scenarios=sc)
    entities = {ch.entity_path for ch in RrdReader(path).stream()}
    assert {"/run/joints/circuit/pressure", "/run/joints/circuit/flow"} <= entities
    # the power unit's tab is named for it (never "circuit:  (held)"), the return pressure on its own axis
    tabs = blueprint(tr, contexts={"": recording.run_context(sc)}).root_container.contents[1]
    names = [str(t.name) for t in tabs.contents]
    assert "power unit" in names and not any("held" in n or n.startswith("circuit") for n in names)
    views = views_in(tabs.contents[names.index("power unit")])
    assert [str(c) for c in views["return pressure [MPa gauge]"].contents] == ["+ /run/joints/circuit/return"]
    assert "p_return" not in read_static(path, "/run/joints/circuit/pressure", "SeriesLines:names")
    # the relief valve's cracking pressure is drawn on the supply pressures
    (relief,) = read_static(path, "/run/joints/circuit/pressure/limits", "SeriesLines:names")
    _, v = read_temporal(path, "/run/joints/circuit/pressure/limits", "Scalars:scalars")
    assert relief == "relief cracks" and v[0, 0] == pytest.approx(sc.hydraulics.relief_cracking_pressure / 1e6)


# ------------------------------------------------------------------------------- runs told apart
def valve_trace(n: int = 400, phase: float = 0.0) -> Trace:
    tr = make_trace(n=n, phase=phase)
    t = tr.t
    extra = {"elbow/spool": np.sin(9 * t), "elbow/spool_cmd": np.clip(1.4 * np.sin(9 * t), -1, 1),
             "elbow/g": np.full(n, 4.0e4), "elbow/x0": np.zeros(n), "elbow/p1": np.linspace(5e6, 9e6, n),
             "elbow/p2": np.linspace(8e6, 1e7, n), "elbow/fault_0_bias": ((t >= 0.1) & (t < 0.2)) * 0.5}
    extra["elbow/u"] = 1.4 * np.sin(9 * t) * 4.0e4
    return dataclasses.replace(tr, columns={**tr.columns, **extra})


def test_limit_lines_and_fault_windows(tmp_path):
    from hydrosim.core.hydraulics.params import ValveCylinderParams

    hp = ValveCylinderParams()
    ctx = recording.RunContext(limits={"elbow": {"supply": hp.supply_pressure, "cavitation": -5e4}})
    tr = valve_trace()
    path = tmp_path / "v.rrd"
    write_recording(path, tr, scenarios=ctx)
    names = read_static(path, recording.joint_entity("elbow", "spool") + "/limits", "SeriesLines:names")
    times, v = read_temporal(path, recording.joint_entity("elbow", "spool") + "/limits", "Scalars:scalars")
    assert names == ["+1", "-1"] and v.tolist() == [[1.0, -1.0], [1.0, -1.0]]
    np.testing.assert_array_equal(times, sim_time_ns(tr.t[[0, -1]]))  # over the whole run
    names = read_static(path, recording.joint_entity("elbow", "pressure") + "/limits", "SeriesLines:names")
    _, v = read_temporal(path, recording.joint_entity("elbow", "pressure") + "/limits", "Scalars:scalars")
    assert names == ["supply", "cavitation"] and v[0].tolist() == [hp.supply_pressure / 1e6, -0.05]
    # the fault window on the tracking plots: the line again where the fault is on, NaN (a gap) elsewhere
    for plot, column in (("angle", "q"), ("error", "error")):
        _, w = full_rows(path, recording.joint_entity("elbow", plot) + "/faults", len(tr))
        on = tr.col("elbow", "fault_0_bias") != 0
        np.testing.assert_array_equal(w[on, 0], tr.col("elbow", column)[on])
        assert np.all(np.isnan(w[~on, 0]))
    assert not any("/faults" in p and "shoulder" in p for p in entity_paths(path))  # not faulted


def test_a_comparison_identifies_its_runs(tmp_path):
    """Gains and headline metrics per run as properties, the RMS error in the error plot's legend, a difference
    to the first run, and near-identical runs flagged with their largest difference."""
    a, b = valve_trace(), valve_trace(phase=0.4)
    c = dataclasses.replace(a, columns={**a.columns, "elbow/q": a.col("elbow", "q") * (1 + 3e-6),
                                        "elbow/s": a.col("elbow", "s") * 10})  # a PD law's s: kd times
    ctx = recording.RunContext(gains={"elbow": {"K": 30.0, "kd": 10.0}})
    path = tmp_path / "cmp.rrd"
    write_recording(path, {"a": a, "b": b, "c": c}, scenarios={"a": ctx, "b": ctx, "c": ctx}, focus="elbow")
    props = properties(path)
    rms = float(np.sqrt(np.mean(b.col("elbow", "error") ** 2)))
    assert props["runs/b"]["elbow.gains.K"] == [30.0] and props["runs/b"]["elbow.rms_error"] == [pytest.approx(rms)]
    assert props["runs/b"]["elbow.peak_torque"] == [pytest.approx(np.max(np.abs(b.col("elbow", "applied"))))]
    assert read_static(path, recording.joint_entity("elbow", "error", "b"), "SeriesLines:names") == [
        f"b (rms {rms:.3g})"]
    names, d = full_rows(path, recording.joint_entity("elbow", "diff", "b"), len(b))
    assert names == ["b"]
    np.testing.assert_array_equal(d[:, 0], b.col("elbow", "q") - a.col("elbow", "q"))
    diff = float(np.max(np.abs(c.col("elbow", "q") - a.col("elbow", "q"))))
    rel = diff / float(np.max(np.abs(c.col("elbow", "q"))))
    assert props["indistinguishable_runs"]["pairs"] == [f"a ~ c: largest output difference {diff:.3g} in "
                                                        f"elbow/q ({rel:.2g} of its largest value)"]
    assert props["runs/c"]["indistinguishable_from"] == ["a"]
    text = [x for bt in rrd_batches(path, "/c/events", "TextLog:text")
            for x in pc.list_flatten(bt.column("TextLog:text")).to_pylist()]
    assert text[0].startswith("c: indistinguishable from a (tolerance 0.0001): largest output difference")
    strings = blueprint_strings(path)
    assert any(x.startswith("arm: a solid, b orange ghost, c green ghost") for x in strings)  # no "solid;"


def _writes(code: str) -> dict:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=Path(__file__).resolve().parents[1])
    return eval(out.stdout.strip().splitlines()[-1])  # the dict the script prints last


LEAK = """
import os, sys, tempfile
import numpy as np
from hydrosim.outputs import recording
from hydrosim.core.trace import Trace
def threads(pid="self"):
    return len(os.listdir(f"/proc/{pid}/task"))
def rss_mib():
    return int(open("/proc/self/statm").read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
def trace(phase):
    t = np.arange(3000) * 1e-3
    cols = {f"elbow/{s}": np.sin(7 * t * (k + 1) + phase) for k, s in enumerate(("q", "ref", "error", "applied"))}
    return Trace("leak", t=t, columns=cols, joints=("elbow",), controllers={"elbow": "smc"})
d = tempfile.mkdtemp()
seen = []
for i in range(50):
    recording.write_recording(f"{d}/{i}.rrd", {"a": trace(0.0), "b": trace(1.0)})
    pid = recording.writer_pid()
    seen.append((threads(), rss_mib(), pid, threads(pid)))
print(dict(seen=seen, rerun="rerun" in sys.modules, files=len(os.listdir(d))))
"""


@pytest.mark.slow  # seconds of a real process or many runs: make test, not make check
def test_fifty_recordings_leave_threads_and_memory_bounded():
    """rerun-io/rerun#2116: each RecordingStream left OS threads and buffers behind (6 recordings: 6 -> 30
    threads). Recordings are written by the writer process (hydrosim.outputs.recording.sinks): the process that
    writes 50 never loads Rerun, its OS threads (counted from /proc/self/task) and memory stay flat, and the
    writer is replaced every WRITER_RECORDINGS recordings, which bounds its own threads."""
    from hydrosim.outputs.recording.sinks import WRITER_RECORDINGS

    got = _writes(LEAK)
    threads, rss, pids, writer_threads = zip(*got["seen"], strict=True)
    assert got["files"] == 50 and not got["rerun"]
    assert max(threads) == min(threads), threads  # no thread left behind by any recording
    assert rss[-1] - rss[9] < 10.0, rss  # MiB over the last 40 recordings (each holds ~0.4 MB of data)
    assert len(set(pids)) == 50 // WRITER_RECORDINGS + 1  # replaced after every WRITER_RECORDINGS
    assert max(writer_threads) <= writer_threads[0] + 2 * WRITER_RECORDINGS, writer_threads


def test_errors_in_the_writer_are_raised_here(tmp_path, trace):
    with pytest.raises(FileNotFoundError):
        write_recording(tmp_path / "missing" / "run.rrd", trace)
    bad = dataclasses.replace(trace, columns={**trace.columns, "nojoint": trace.t})
    with pytest.raises(ValueError, match="is not named '<joint>/<signal>'"):
        write_recording(tmp_path / "run.rrd", bad)
    assert os.listdir(tmp_path) == []
    assert recording.writer_pid() is not None  # and the writer still runs


def test_recordings_in_flight_are_matched_to_their_replies(tmp_path, trace):
    """begin_recording sends a recording and returns; the writer's replies come back in the order sent, whichever
    result() is asked for first: each id is its own file's, each error its own recording's."""
    other = make_trace(300, phase=1.0)
    pending = [recording.begin_recording(tmp_path / "a.rrd", trace),
               recording.begin_recording(tmp_path / "missing" / "b.rrd", trace),
               recording.begin_recording(tmp_path / "c.rrd", other)]
    c = pending[2].result()  # the last first: the earlier replies are read on the way and kept
    with pytest.raises(FileNotFoundError):
        pending[1].result()
    a = pending[0].result()
    assert pending[0].result() == a and a != c  # asked again: the same
    assert sorted(os.listdir(tmp_path)) == ["a.rrd", "c.rrd"]
    for name, rid, tr in (("a.rrd", a, trace), ("c.rrd", c, other)):
        (entry,) = rrd_reader(tmp_path / name).recordings()
        assert entry.recording_id == rid
        assert properties(tmp_path / name)["scenario"]["samples"] == [len(tr)]


def test_stopping_the_writer_keeps_the_replies_in_flight(tmp_path, trace, monkeypatch):
    """stop_writer lets the writer finish what it was sent and keeps the replies: result() then neither waits for
    a writer nor writes the recording again here."""
    def not_here(*args, **kwargs):
        raise AssertionError("written again in this process")

    pending = recording.begin_recording(tmp_path / "a.rrd", trace)
    recording.stop_writer()
    assert recording.writer_pid() is None
    monkeypatch.setattr(recording.writing, "write_here", not_here)
    rid = pending.result()
    assert rrd_reader(tmp_path / "a.rrd").recordings()[0].recording_id == rid
    assert recording.writer_pid() is None and os.listdir(tmp_path) == ["a.rrd"]
