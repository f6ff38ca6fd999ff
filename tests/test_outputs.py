"""Run outputs: metrics.json, trace.parquet, recording.rrd, written whole or not at all, in process, from the
final trace (the one way a run directory is written: hydrosim.outputs.rundir.write_run)."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import threading

import numpy as np
import pytest
from rerun.chunk import RrdReader
from tests_support import ELBOW_STEP, ROOT, recording_content, sent_rows_match

import hydrosim
from hydrosim.core.simulation import Simulation
from hydrosim.outputs import rundir
from hydrosim.outputs.rundir import read_parquet, run_metrics, write_run

DEMO = ROOT / "scenarios" / "three_joint_demo.toml"


@pytest.fixture(scope="module")
def elbow_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "elbow"
    result = hydrosim.run_scenario(ELBOW_STEP, overrides={"duration": 1.5}, out=out)
    return result, out


def test_run_directory_contents(elbow_run):
    result, out = elbow_run
    assert sorted(p.name for p in out.iterdir()) == [".hydrosim-output", "metrics.json", "recording.rrd",
                                                     "scenario.toml", "trace.parquet"]
    # the resolved scenario reproduces the run
    again = hydrosim.run(hydrosim.load(out / "scenario.toml"))
    np.testing.assert_array_equal(again.col("elbow", "q"), result.trace.col("elbow", "q"))


def test_parquet_holds_the_trace(elbow_run):
    result, out = elbow_run
    cols = read_parquet(out / "trace.parquet")
    np.testing.assert_array_equal(cols["t"], result.trace.t)
    for joint in ("base", "shoulder", "elbow"):
        for sig in ("q", "qd", "ref", "error", "u", "applied", "disturbance"):
            np.testing.assert_array_equal(cols[f"{joint}/{sig}"], result.trace.col(joint, sig))
    np.testing.assert_allclose(cols["elbow/error"], cols["elbow/q"] - cols["elbow/ref"], rtol=0, atol=0)


def test_metrics_json(elbow_run):
    result, out = elbow_run
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["scenario"] == "elbow_step" and doc["status"] == "complete"
    assert doc["duration"] == pytest.approx(1.5)
    elbow = doc["joints"]["elbow"]
    e = result.trace.col("elbow", "error")
    assert elbow["controller"] == "pid"
    assert elbow["rms_error"] == pytest.approx(float(np.sqrt(np.mean(e**2))), rel=1e-12)
    assert elbow["max_abs_error"] == pytest.approx(float(np.max(np.abs(e))), rel=1e-12)
    assert elbow["settling_time_s"] is not None and elbow["rise_time_s"] is not None
    # a constant reference is not a step: step metrics are null
    assert doc["joints"]["base"]["settling_time_s"] is None
    assert doc["recording_id"]


def recorded_q(content, t) -> list[float]:
    """The elbow's q from a recording's angle plot (q first) at the times ``t``: rows inside runs of equal values
    are left out of the recording, each repeats the row kept before it."""
    rows = content[("/run/joints/elbow/angle", "Scalars:scalars")]
    times = np.array([r[0] for r in rows])
    values = np.array([r[1][0] for r in rows])
    return values[np.searchsorted(times, np.round(np.asarray(t) * 1e9).astype(np.int64), side="right") - 1].tolist()


def test_recording_holds_the_elbow_angle_of_the_trace(elbow_run):
    result, out = elbow_run
    reader = RrdReader(out / "recording.rrd")
    assert reader.recordings()[0].recording_id == json.loads((out / "metrics.json").read_text())["recording_id"]
    values, times = [], []
    for chunk in reader.stream().filter(content="/run/joints/elbow/angle"):  # the angle plot: q first
        batch = chunk.to_record_batch()
        names = batch.schema.names
        if "Scalars:scalars" not in names:
            continue
        values += [v[0] for v in batch.column("Scalars:scalars").to_pylist()]
        times += batch.column("sim_time").cast("int64").to_pylist()
    order = np.argsort(times)
    times, values = np.array(times)[order], np.array(values)[order]
    t_ns = np.round(result.trace.t * 1e9).astype(np.int64)
    assert np.isin(times, t_ns).all()
    # rows inside runs of equal values are left out (the same line): each repeats the row kept before it
    held = values[np.searchsorted(times, t_ns, side="right") - 1]
    np.testing.assert_array_equal(held, result.trace.col("elbow", "q"))


def test_two_runs_in_one_process_give_two_recording_ids(tmp_path):
    ids = []
    for k in range(2):
        hydrosim.run_scenario(ELBOW_STEP, overrides={"duration": 0.1}, out=tmp_path / f"r{k}")
        ids.append(RrdReader(tmp_path / f"r{k}" / "recording.rrd").recordings()[0].recording_id)
    assert ids[0] != ids[1]


def test_failed_write_leaves_previous_run_untouched(tmp_path, monkeypatch):
    out = tmp_path / "run"
    hydrosim.run_scenario(ELBOW_STEP, overrides={"duration": 0.1}, out=out, record=False)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    sc = hydrosim.load(ELBOW_STEP, {"duration": 0.2})
    trace = hydrosim.run(sc)

    def broken(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(rundir, "write_parquet", broken)
    with pytest.raises(rundir.OutputWriteError, match="disk full.*could not be kept elsewhere either"):
        write_run(out, sc, trace, run_metrics(sc, trace, 0.0), record=False)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert [p.name for p in tmp_path.iterdir()] == ["run"]  # no temporary directory left behind


@pytest.mark.parametrize("room", ["ample", "short"])
def test_a_failed_write_waits_for_the_recording_before_the_directory_goes(tmp_path, monkeypatch, room):
    """The recording is written by its writer process while trace.parquet is written here: when the parquet
    fails, the recording is complete (under its name, no temporary file) before the directory is removed, in its
    place and in the system's temporary directory tried next; nothing is left. On a file system short of room the
    recording comes after the other files (Rerun can hang on a full disk): a failed parquet stops it first."""
    if room == "short":
        from hydrosim.outputs.recording import sinks

        monkeypatch.setattr(sinks, "ROOM_FLOOR", 2**62)
    sc = hydrosim.load(ELBOW_STEP, {"duration": 0.2})
    trace = hydrosim.run(sc)
    seen = []
    files = rundir.write_run_files

    def listed(directory, *args, **kwargs):
        try:
            files(directory, *args, **kwargs)
        finally:
            seen.append(sorted(p.name for p in directory.iterdir()))

    def broken(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(rundir, "write_run_files", listed)
    monkeypatch.setattr(rundir, "write_parquet", broken)
    with pytest.raises(rundir.OutputWriteError, match="disk full.*could not be kept elsewhere either"):
        write_run(tmp_path / "run", sc, trace, run_metrics(sc, trace, 0.0))
    assert seen == [["recording.rrd", "scenario.toml"] if room == "ample" else ["scenario.toml"]] * 2
    assert list(tmp_path.iterdir()) == []


def test_partial_run_outputs_are_complete_and_marked(tmp_path):
    from tests_support import RaisingController

    result = hydrosim.run_scenario(ELBOW_STEP, controllers={"elbow": RaisingController(at=0.3)},
                                   out=tmp_path / "failed")
    doc = json.loads((tmp_path / "failed" / "metrics.json").read_text())
    assert doc["status"] == "failed" and "elbow" in doc["message"]
    cols = read_parquet(tmp_path / "failed" / "trace.parquet")
    assert len(cols["t"]) == len(result.trace) == 300


def test_metrics_summarise_each_fault_and_its_active_time():
    from tests_support import ROOT

    result = hydrosim.run_scenario(ROOT / "scenarios" / "faults" / "sensor_faults.toml")
    faults = result.metrics["joints"]["elbow"]["faults"]
    assert [f["kind"] for f in faults] == ["sensor_bias", "sensor_dropout", "sensor_delay"]
    for f in faults:  # active exactly over its window [start, end)
        assert f["first_active_t"] == pytest.approx(f["start"])
        assert f["active_s"] == pytest.approx(f["end"] - f["start"], abs=1.5e-3)


# ------------------------------------------------------------- the outputs are a function of the final trace
def _same_outputs(a, b) -> None:
    """Two run directories hold the same trace.parquet (bytes), scenario.toml, recording data and metrics."""
    assert (a / "trace.parquet").read_bytes() == (b / "trace.parquet").read_bytes()
    assert (a / "scenario.toml").read_text() == (b / "scenario.toml").read_text()
    ra, rb = recording_content(a / "recording.rrd"), recording_content(b / "recording.rrd")
    assert ra.keys() == rb.keys()
    for key in ra:
        assert ra[key] == rb[key], key
    ma, mb = (json.loads((d / "metrics.json").read_text()) for d in (a, b))
    for m in (ma, mb):
        m.pop("recording_id")
        m.pop("wall_time_s")
    assert ma == mb


@pytest.fixture(scope="module")
def short_demo():
    return hydrosim.load(DEMO, {"duration": 1.7})


def test_run_scenario_writes_what_write_run_writes_from_the_trace(tmp_path, short_demo):
    result = hydrosim.run_scenario(short_demo, out=tmp_path / "api")
    assert result.run_dir == tmp_path / "api"
    assert {p.name for p in (tmp_path / "api").iterdir()} == {"scenario.toml", "trace.parquet", "recording.rrd",
                                                               "metrics.json", ".hydrosim-output"}
    trace = Simulation(short_demo).run()
    write_run(tmp_path / "direct", short_demo, trace, run_metrics(short_demo, trace, 0.0))
    _same_outputs(tmp_path / "api", tmp_path / "direct")
    cols = read_parquet(tmp_path / "api" / "trace.parquet")
    assert len(cols["t"]) == len(trace) == 1700
    for name, col in trace.columns.items():
        np.testing.assert_array_equal(cols[name], col)
    content = recording_content(tmp_path / "api" / "recording.rrd")
    assert recorded_q(content, trace.t) == trace.col("elbow", "q").tolist()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["api", "direct"]  # no temporary directory left


def test_an_empty_run_gives_complete_files(tmp_path):
    sc = hydrosim.load(ELBOW_STEP, {"duration": 0.3})
    full = hydrosim.run(sc)
    empty = full.rows(0, 0)
    write_run(tmp_path / "run", sc, empty, run_metrics(sc, empty, 0.0))
    cols = read_parquet(tmp_path / "run" / "trace.parquet")
    assert set(cols) == {"t", *full.columns} and len(cols["t"]) == 0
    doc = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert doc["samples"] == 0 and doc["duration"] == 0.0
    reader = RrdReader(tmp_path / "run" / "recording.rrd")  # readable to its footer
    assert reader.recordings()[0].recording_id == doc["recording_id"]
    temporal = [k for k in recording_content(tmp_path / "run" / "recording.rrd") if len(k) == 2]
    assert not [k for k in temporal if "/joints/" in k[0]]  # no sample of any joint


def test_a_final_trace_cut_back_is_what_is_written(tmp_path, short_demo):
    # e.g. a run whose failure time falls before rows already streamed to a live sink
    sent = []
    trace = Simulation(short_demo).run(on_chunk=sent.append)
    cut = dataclasses.replace(trace.rows(0, 700), status="failed", message="cut back")
    assert sum(len(r) for r in sent) == 1700
    write_run(tmp_path / "run", short_demo, cut, run_metrics(short_demo, cut, 0.0))
    cols = read_parquet(tmp_path / "run" / "trace.parquet")
    np.testing.assert_array_equal(cols["elbow/q"], trace.col("elbow", "q")[:700])
    content = recording_content(tmp_path / "run" / "recording.rrd")
    assert recorded_q(content, trace.t[:700]) == trace.col("elbow", "q")[:700].tolist()
    assert content[("/run/joints/elbow/angle", "Scalars:scalars")][-1][0] == round(trace.t[699] * 1e9)
    assert json.loads((tmp_path / "run" / "metrics.json").read_text())["status"] == "failed"


# ------------------------------------------------------------------ nothing half-written, whatever happens
def test_an_exception_in_the_run_leaves_nothing(tmp_path, monkeypatch):
    sc = hydrosim.load(ELBOW_STEP, {"duration": 1.2})

    def boom(*args, **kwargs):
        raise RuntimeError("metrics broke")

    monkeypatch.setattr(hydrosim.api, "run_metrics", boom)
    with pytest.raises(RuntimeError, match="metrics broke"):
        hydrosim.run_scenario(sc, out=tmp_path / "run")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("exc", [KeyboardInterrupt, RuntimeError])
def test_an_interruption_while_writing_leaves_the_old_directory_and_no_temporary_files(tmp_path, monkeypatch, exc):
    old = tmp_path / "run"
    sc = hydrosim.load(ELBOW_STEP, {"duration": 0.3})
    hydrosim.run_scenario(sc, out=old, record=False)  # an earlier run (hydrosim's: it may be replaced)
    for p in old.iterdir():
        if p.name != ".hydrosim-output":
            p.unlink()
    (old / "keep.txt").write_text("old run")
    written = []
    real = rundir.write_json

    def interrupted(path, doc):  # metrics.json is written last: the other files are there by then
        written.extend(sorted(p.name for p in path.parent.iterdir()))
        real(path, doc)
        raise exc("stop")

    monkeypatch.setattr(rundir, "write_json", interrupted)
    with pytest.raises(exc):
        hydrosim.run_scenario(sc, out=old)
    assert written == ["recording.rrd", "scenario.toml", "trace.parquet"]
    assert [p.name for p in tmp_path.iterdir()] == ["run"]
    assert sorted(p.name for p in old.iterdir()) == [".hydrosim-output", "keep.txt"]


def test_two_run_directories_written_at_once_share_nothing(tmp_path):
    scs = [hydrosim.load(ELBOW_STEP, {"duration": d}) for d in (0.4, 0.6)]
    traces = [hydrosim.run(sc) for sc in scs]
    start = threading.Barrier(2)
    errors = []

    def write(i, name):
        try:
            start.wait(timeout=30)
            write_run(tmp_path / name, scs[i], traces[i], run_metrics(scs[i], traces[i], 0.0))
        except BaseException as e:  # re-raised below
            errors.append(e)

    threads = [threading.Thread(target=write, args=(i, f"at_once{i}")) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    for i in range(2):  # the same files as written alone
        write_run(tmp_path / f"alone{i}", scs[i], traces[i], run_metrics(scs[i], traces[i], 0.0))
        _same_outputs(tmp_path / f"at_once{i}", tmp_path / f"alone{i}")
    ids = {json.loads((tmp_path / f"at_once{i}" / "metrics.json").read_text())["recording_id"] for i in range(2)}
    assert len(ids) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["alone0", "alone1", "at_once0", "at_once1"]


# -------------------------------------------------------------------------------------------- a live sink
def test_a_live_sink_gets_every_row_and_the_directory_is_written_too(tmp_path):
    class Sink:
        def __init__(self):
            self.rows = []

        def send(self, rows):
            self.rows.append(rows)

    sink = Sink()
    sc = hydrosim.load(ELBOW_STEP, {"duration": 1.2})
    result = hydrosim.run_scenario(sc, out=tmp_path / "run", live=sink)
    assert [len(r) for r in sink.rows] == [500, 500, 200] and sent_rows_match(sink.rows, result.trace)
    np.testing.assert_array_equal(read_parquet(tmp_path / "run" / "trace.parquet")["elbow/q"],
                                  result.trace.col("elbow", "q"))
    content = recording_content(tmp_path / "run" / "recording.rrd")
    assert recorded_q(content, result.trace.t) == result.trace.col("elbow", "q").tolist()


def test_sent_rows_match_is_exact():
    """The check the live-sink tests rely on: bit for bit, in order, a prefix of the trace."""
    trace = hydrosim.run(hydrosim.load(ELBOW_STEP, {"duration": 0.05}))
    assert sent_rows_match([], trace)
    assert sent_rows_match([trace.rows(0, 20), trace.rows(20, 35)], trace)  # a prefix
    assert not sent_rows_match([trace.rows(0, 20), trace.rows(25, 35)], trace)  # a gap
    assert not sent_rows_match([trace, trace.rows(0, 1)], trace)  # more rows than the trace
    cols = dict(trace.columns)
    cols["elbow/q"] = cols["elbow/q"].copy()
    cols["elbow/q"][3] = np.nextafter(cols["elbow/q"][3], np.inf)  # one ulp
    assert not sent_rows_match([dataclasses.replace(trace, columns=cols)], trace)
    reordered = dict(reversed(list(trace.columns.items())))
    assert not sent_rows_match([dataclasses.replace(trace, columns=reordered)], trace)
    nan = dict(trace.columns)
    nan["elbow/u"] = nan["elbow/u"].copy()
    nan["elbow/u"][5] = np.nan
    with_nan = dataclasses.replace(trace, columns=nan)
    assert sent_rows_match([with_nan.rows(0, 10)], with_nan)  # NaN equals the same NaN
    moved = dataclasses.replace(trace, body_pos=trace.body_pos + 1e-9)
    assert not sent_rows_match([moved.rows(0, 10)], trace)


def test_the_output_modules_load_no_mujoco():
    # hydrosim's names are imported on first use: a run directory is read or written without MuJoCo
    code = ("import sys, hydrosim, hydrosim.outputs.rundir, hydrosim.outputs.recording, hydrosim.outputs.parquet; "
            "print('mujoco' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "False"
