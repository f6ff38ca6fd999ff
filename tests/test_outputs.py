"""Run outputs: metrics.json, trace.parquet, recording.rrd, written whole or not at all."""

from __future__ import annotations

import json

import numpy as np
import pytest
from rerun.chunk import RrdReader
from tests_support import ELBOW_STEP

import hydrosim
from hydrosim import outputs
from hydrosim.outputs import read_parquet, run_metrics, write_run


@pytest.fixture(scope="module")
def elbow_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "elbow"
    result = hydrosim.run_scenario(ELBOW_STEP, overrides={"duration": 1.5}, out=out)
    return result, out


def test_run_directory_contents(elbow_run):
    result, out = elbow_run
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "recording.rrd", "scenario.toml",
                                                     "trace.parquet"]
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


def test_recording_holds_the_elbow_angle_of_the_trace(elbow_run):
    result, out = elbow_run
    reader = RrdReader(out / "recording.rrd")
    assert reader.recordings()[0].recording_id == json.loads((out / "metrics.json").read_text())["recording_id"]
    values, times = [], []
    for chunk in reader.stream().filter(content="/joints/elbow/q"):
        batch = chunk.to_record_batch()
        names = batch.schema.names
        if "Scalars:scalars" not in names:
            continue
        values += [v[0] for v in batch.column("Scalars:scalars").to_pylist()]
        times += batch.column("sim_time").cast("int64").to_pylist()
    order = np.argsort(times)
    np.testing.assert_array_equal(np.array(values)[order], result.trace.col("elbow", "q"))
    np.testing.assert_array_equal(np.array(times)[order], np.round(result.trace.t * 1e9).astype(np.int64))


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

    monkeypatch.setattr(outputs, "write_parquet", broken)
    with pytest.raises(OSError):
        write_run(out, sc, trace, run_metrics(sc, trace, 0.0), record=False)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert [p.name for p in tmp_path.iterdir()] == ["run"]  # no temporary directory left behind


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
