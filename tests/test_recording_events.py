"""Tests of the recording's events and comparison overlays (hydrosim.outputs.events, recording.views)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pytest
from recording_support import (
    blueprint_strings,
    entity_paths,
    full_rows,
    make_trace,
    properties,
    read_static,
    read_temporal,
    rrd_batches,
    views_in,
)

from hydrosim.core.trace import GeomSpec, Trace
from hydrosim.outputs import recording
from hydrosim.outputs.events import trace_events
from hydrosim.outputs.recording import blueprint, write_recording


@pytest.fixture
def trace() -> Trace:
    return make_trace()


# ---------------------------------------------------------------------------------------- events
def test_events_from_the_trace():
    n = 1000
    t = np.arange(n) * 1e-3
    on = ((t >= 0.2) & (t < 0.5)).astype(float) * 0.8
    u = np.where((t >= 0.6) & (t < 0.7), 9e4, 1e3)  # spool command beyond +-1 for 0.1 s
    cmd = np.clip(-0.05 + u / 4e4, -1, 1)
    p1 = np.where((t >= 0.3) & (t < 0.35), -9e4, 5e6)  # below 0.5 bar absolute
    y = np.where(t >= 0.9, 0.48, 0.2)  # past the 0.47 m stroke
    relief = (t >= 0.8).astype(float)
    cols = {"elbow/fault_0_supply_drop": on, "elbow/u": u, "elbow/g": np.full(n, 4e4), "elbow/x0": np.full(n, -0.05),
            "elbow/spool_cmd": cmd, "elbow/p1": p1, "elbow/p2": np.full(n, 6e6), "elbow/piston_pos": y,
            "elbow/relief_open": relief}
    geometry = (GeomSpec("elbow_cyl", "world", "tendon", (0.63, 1.10, 0.03), (0, 0, 0), (1, 0, 0, 0), (1, 1, 1, 1)),)
    tr = Trace("ev", t=t, columns=cols, joints=("elbow",), controllers={"elbow": "smcspo"}, geometry=geometry,
               status="diverged", message="state not finite")
    ev = [(round(e.t, 3), e.level, e.text) for e in trace_events(tr)]
    assert (0.2, "WARN", "elbow: fault 0_supply_drop starts (value 0.8)") in ev
    assert (0.5, "INFO", "elbow: fault 0_supply_drop ends") in ev
    assert (0.3, "WARN", "elbow: cavitation (a chamber below -0.0513 MPa gauge) starts") in ev
    assert (0.6, "WARN", "elbow: spool command clamped (saturated) starts (law asks +2.2)") in ev
    assert (0.7, "INFO", "elbow: spool command clamped (saturated) ends after 0.1 s") in ev
    assert (0.8, "WARN", "elbow: relief valve open (relief_open) starts") in ev
    assert (0.9, "WARN", "elbow: cylinder end-stop contact starts (extended end)") in ev
    assert ev[-2] == (0.999, "ERROR", "run diverged: state not finite")
    # one summary per run (what the trace has of the RMS error, the peak torque, the time saturated: here the
    # spool command clamped for 100 samples of 1 ms)
    assert ev[-1] == (0.999, "INFO", "summary: elbow saturated 0.1 s")
    assert [e[0] for e in ev] == sorted(e[0] for e in ev)


def test_events_are_text_log_entries(tmp_path, trace):
    faulted = dataclasses.replace(trace, columns={**trace.columns,
                                                  "elbow/fault_0_bias": (trace.t >= 0.05).astype(float)})
    path = tmp_path / "run.rrd"
    write_recording(path, faulted)
    batches = rrd_batches(path, "/run/events", "TextLog:text")
    text = [x for b in batches for x in pc.list_flatten(b.column("TextLog:text")).to_pylist()]
    when = np.concatenate([b.column("sim_time").cast(pa.int64()).to_numpy() for b in batches])
    assert text[0] == "elbow: fault 0_bias starts (value 1)" and when[0] == 50_000_000  # a single run: no label
    assert text[-2] == "run complete: 0.199 s simulated"
    assert text[-1].startswith("summary: elbow rms error")  # in tab order: the focus joint first


# ---------------------------------------------------------------------------------------- overlay
def test_comparison_keeps_each_run_and_ghosts_the_others(tmp_path):
    tr1 = make_trace(phase=0.0)
    tr2 = make_trace(phase=1.0, controller_signals={"elbow": ("s", "s_hat")})
    path = tmp_path / "cmp.rrd"
    write_recording(path, {"smcspo": tr1, "pdsmcspo": tr2})
    for prefix, tr in (("smcspo", tr1), ("pdsmcspo", tr2)):
        names, v = full_rows(path, recording.joint_entity("elbow", "angle", prefix), len(tr))
        assert names == [prefix]  # one line per run in a comparison, named by the run (y: single runs only)
        np.testing.assert_array_equal(v[:, 0], tr.col("elbow", "q"))
        _, trans = read_temporal(path, f"/{prefix}/world/arm/link2", "Transform3D:translation", width=3)
        np.testing.assert_allclose(trans, tr.body_pos[recording.pose_rows(tr.t), 1], atol=1e-6)
    # the second arm is a ghost in its run's colour; the floor is drawn once
    color = read_static(path, "/pdsmcspo/world/arm/link1/link1_box", "Boxes3D:colors")[0]
    assert color & 0xFF == round(255 * recording.geometry.GHOST_ALPHA)  # translucent
    assert color >> 8 == 0xFF7F0E  # the second run's colour (orange), also its lines'
    assert read_static(path, recording.joint_entity("elbow", "angle", "pdsmcspo"), "SeriesLines:colors") == [
        0xFF7F0EFF]
    assert "/smcspo/world/arm/world/floor" in entity_paths(path)
    assert "/pdsmcspo/world/arm/world/floor" not in entity_paths(path)
    strings = blueprint_strings(path)
    for query in ("+ /smcspo/joints/elbow/angle", "+ /pdsmcspo/joints/elbow/angle", "+ /smcspo/world/**"):
        assert any(query in s for s in strings), query


def test_inputs_identical_in_every_run_are_shown_once(trace):
    other = dataclasses.replace(trace, columns={**trace.columns, "elbow/q": trace.col("elbow", "q") + 0.1})
    bp = blueprint({"a": trace, "b": other})  # the same ref and disturbance, another q
    views = views_in(bp.root_container)
    angle = views["angle [rad], + = link 3 out"]
    assert [str(c) for c in angle.contents] == ["+ /a/joints/elbow/angle", "+ /b/joints/elbow/angle",
                                                "+ /a/joints/elbow/angle/given"]


def test_bit_identical_runs_are_said_so(tmp_path, trace):
    from hydrosim.outputs.layout import identical_runs

    twin = make_trace()
    assert identical_runs({"a": trace, "b": twin, "c": make_trace(phase=0.5)}) == [("a", "b")]
    path = tmp_path / "cmp.rrd"
    write_recording(path, {"a": trace, "b": twin})
    assert properties(path)["identical_runs"]["pairs"] == ["a = b"]
    assert properties(path)["runs/b"]["identical_to"] == ["a"]
    text = [x for b in rrd_batches(path, "/b/events", "TextLog:text")
            for x in pc.list_flatten(b.column("TextLog:text")).to_pylist()]
    assert text[0] == "b: bit-identical to a: not written again, its lines are a's"
    # drawn once: the first run's lines name both; the twin is referenced, not written again
    rms = float(np.sqrt(np.mean(trace.col("elbow", "error") ** 2)))
    assert read_static(path, recording.joint_entity("elbow", "error", "a"), "SeriesLines:names") == [
        f"a = b (rms {rms:.3g})"]
    assert not any(p.startswith(("/b/joints", "/b/world")) for p in entity_paths(path))
    strings = blueprint_strings(path)
    assert any("+ /a/joints/elbow/error" in x for x in strings)
    assert not any("+ /b/joints/" in x for x in strings)
    # so the pair's file is about the size of one run's (it was 1.77x); two distinct runs: about twice
    long = make_trace(n=5000)
    sizes = {}
    for name, traces in (("single", long), ("twins", {"a": long, "b": make_trace(n=5000)}),
                         ("distinct", {"a": long, "c": make_trace(n=5000, phase=0.5)})):
        write_recording(tmp_path / f"{name}.rrd", traces)
        sizes[name] = (tmp_path / f"{name}.rrd").stat().st_size
    assert sizes["twins"] < 1.2 * sizes["single"] and sizes["distinct"] > 1.6 * sizes["single"], sizes


def test_compare_prints_identical_runs():
    from types import SimpleNamespace

    from hydrosim.studies.compare import metrics_table

    tr = make_trace()
    metrics = {"joints": {"elbow": {"rms_error": 1.0}}}
    results = {k: SimpleNamespace(trace=tr if k != "c" else make_trace(phase=1.0), metrics=metrics)
               for k in ("a", "b", "c")}
    rows = metrics_table(results, "elbow")
    assert rows[-1] == ("identical_to", "b", "a", "-")
    assert all(r[0] != "identical_to" for r in metrics_table({"a": results["a"], "c": results["c"]}, "elbow"))


def test_events_merge_repeats_and_warn_of_saturation():
    from hydrosim.outputs.events import MAX_LISTED

    n = 4000
    t = np.arange(n) * 1e-3
    y = np.where((np.arange(n) // 200) % 2 == 1, 0.48, 0.2)  # 10 end-stop bounces of 0.2 s
    swash = np.where(t >= 3.0, 1.0, 0.5)
    geometry = (GeomSpec("elbow_cyl", "world", "tendon", (0.63, 1.10, 0.03), (0, 0, 0), (1, 0, 0, 0), (1, 1, 1, 1)),)
    tr = Trace("ev", t=t, columns={"elbow/piston_pos": y, "circuit/swash": swash}, joints=("elbow",),
               controllers={"elbow": "smcspo"}, geometry=geometry)
    ev = [(round(e.t, 3), e.level, e.text) for e in trace_events(tr)]
    bounces = [e for e in ev if "end-stop" in e[2]]
    assert len(bounces) == 1 and 10 > MAX_LISTED  # one entry for the ten, with their count and span
    assert bounces[0] == (0.2, "WARN", "elbow: cylinder end-stop contact: 10 times from 0.2 s to 4 s, 2 s in all")
    assert (3.0, "WARN", "power unit: pump at full displacement (saturated) starts") in ev
