"""Tests of hydrosim.writer: the run directory streamed to a helper process gives the same files as the
in-process writer, whatever happens to the helper."""

from __future__ import annotations

import dataclasses
import io
import json
import os
import pickle
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from tests_support import recording_content

import hydrosim
from hydrosim import writer
from hydrosim.outputs import read_parquet, run_metrics
from hydrosim.simulation import Simulation
from hydrosim.writer import RunWriter, sent_rows_match

ROOT = Path(__file__).resolve().parents[1]
ELBOW_STEP = ROOT / "scenarios" / "elbow_step.toml"
DEMO = ROOT / "scenarios" / "three_joint_demo.toml"


def _inline(monkeypatch, on: bool = True) -> None:
    if on:
        monkeypatch.setenv(writer.ENV, "inline")
    else:
        monkeypatch.delenv(writer.ENV, raising=False)


def _write(scenario, out: Path, *, tamper=None, final=None) -> RunWriter:
    """Run ``scenario`` with a RunWriter into ``out``; ``tamper`` may change each chunk before it is sent,
    ``final`` the final trace before it is written."""
    w = RunWriter(out)
    sim = Simulation(scenario)
    send = w.send if tamper is None else (lambda rows: w.send(tamper(rows)))
    trace = sim.run(on_chunk=send)
    if final is not None:
        trace = final(trace)
    w.finish(scenario, trace, run_metrics(scenario, trace, sim.wall_time_s))
    return w


def _same_outputs(a: Path, b: Path) -> None:
    """Two run directories hold the same trace.parquet (bytes), recording data and metrics."""
    assert (a / "trace.parquet").read_bytes() == (b / "trace.parquet").read_bytes()
    assert (a / "scenario.toml").read_text() == (b / "scenario.toml").read_text()
    ra, rb = recording_content(a / "recording.rrd"), recording_content(b / "recording.rrd")
    assert ra.keys() == rb.keys()
    for key in ra:
        assert ra[key] == rb[key], key
    ma, mb = (json.loads((d / "metrics.json").read_text()) for d in (a, b))
    for m in (ma, mb):
        m.pop("recording_id")
        m.pop("wall_time_s", None)
        m.pop("real_time_factor", None)
    assert ma == mb


@pytest.fixture(scope="module")
def short_demo():
    return hydrosim.load(DEMO, {"duration": 1.7})


# --------------------------------------------------------------------------------------- same files
def test_helper_writes_the_same_files_as_the_inline_writer(tmp_path, monkeypatch, short_demo):
    _inline(monkeypatch, False)
    w = _write(short_demo, tmp_path / "helper")
    assert w.fallback_reason is None and not w.rewritten
    assert w.helper_timings["logs"] >= 1  # the rows went through the helper
    _inline(monkeypatch)
    w2 = _write(short_demo, tmp_path / "inline")
    assert w2.helper_timings == {}
    _same_outputs(tmp_path / "helper", tmp_path / "inline")
    trace = Simulation(short_demo).run()
    cols = read_parquet(tmp_path / "helper" / "trace.parquet")
    np.testing.assert_array_equal(cols["elbow/q"], trace.col("elbow", "q"))
    assert len(cols["t"]) == len(trace) == 1700


def test_run_scenario_and_the_cli_use_the_helper(tmp_path, monkeypatch):
    _inline(monkeypatch, False)
    sc = hydrosim.load(ELBOW_STEP, {"duration": 1.2})
    seen = []
    real = RunWriter.finish

    def finish(self, *args):
        out = real(self, *args)
        seen.append((self.fallback_reason, self.helper_timings.get("logs", 0)))
        return out

    monkeypatch.setattr(RunWriter, "finish", finish)
    result = hydrosim.run_scenario(sc, out=tmp_path / "api")
    assert seen == [(None, seen[0][1])] and seen[0][1] >= 1
    assert result.metrics["joints"]["elbow"]["rms_error"] > 0
    assert {p.name for p in (tmp_path / "api").iterdir()} == {"scenario.toml", "trace.parquet", "recording.rrd",
                                                               "metrics.json"}
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary directory left


def test_an_empty_run_gives_a_complete_recording(tmp_path, monkeypatch):
    _inline(monkeypatch, False)
    sc = hydrosim.load(ELBOW_STEP, {"duration": 0.3})
    w = _write(sc, tmp_path / "helper", final=lambda tr: tr.rows(0, 0))
    assert w.fallback_reason is None
    _inline(monkeypatch)
    _write(sc, tmp_path / "inline", final=lambda tr: tr.rows(0, 0))
    _same_outputs(tmp_path / "helper", tmp_path / "inline")
    assert len(read_parquet(tmp_path / "helper" / "trace.parquet")["t"]) == 0


# ------------------------------------------------------------------------ outputs follow the trace
def test_rows_that_differ_from_the_final_trace_are_rewritten(tmp_path, monkeypatch, short_demo):
    _inline(monkeypatch, False)

    def tamper(rows):
        cols = dict(rows.columns)
        cols["elbow/u"] = cols["elbow/u"] + 1.0
        return dataclasses.replace(rows, columns=cols)

    w = _write(short_demo, tmp_path / "helper", tamper=tamper)
    assert w.rewritten and w.fallback_reason is None
    _inline(monkeypatch)
    _write(short_demo, tmp_path / "inline")
    _same_outputs(tmp_path / "helper", tmp_path / "inline")


def test_a_final_trace_shorter_than_the_rows_sent_is_rewritten(tmp_path, monkeypatch, short_demo):
    # e.g. a run whose failure time falls before rows already streamed
    _inline(monkeypatch, False)
    w = _write(short_demo, tmp_path / "helper", final=lambda tr: dataclasses.replace(tr.rows(0, 700), status="failed"))
    assert w.rewritten
    _inline(monkeypatch)
    _write(short_demo, tmp_path / "inline", final=lambda tr: dataclasses.replace(tr.rows(0, 700), status="failed"))
    _same_outputs(tmp_path / "helper", tmp_path / "inline")
    assert len(read_parquet(tmp_path / "helper" / "trace.parquet")["t"]) == 700


def _rows(n=10, **cols):
    base = Simulation(hydrosim.load(ELBOW_STEP, {"duration": 0.05})).run()
    return base.rows(0, n) if not cols else dataclasses.replace(base.rows(0, n), columns=cols)


def test_sent_rows_match_is_exact():
    trace = Simulation(hydrosim.load(ELBOW_STEP, {"duration": 0.05})).run()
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


# ------------------------------------------------------------------------------- helper failures
def test_a_killed_helper_falls_back_to_the_inline_writer(tmp_path, monkeypatch, short_demo):
    _inline(monkeypatch, False)
    killed = []

    def tamper(rows):
        if not killed:
            helper = writer._helper
            helper.proc.kill()
            helper.proc.wait()
            killed.append(helper.proc.pid)
        return rows

    with pytest.warns(RuntimeWarning, match="outputs written in-process"):
        w = _write(short_demo, tmp_path / "helper", tamper=tamper)
    assert killed and w.fallback_reason is not None
    _inline(monkeypatch)
    _write(short_demo, tmp_path / "inline")
    _same_outputs(tmp_path / "helper", tmp_path / "inline")
    _inline(monkeypatch, False)
    w = _write(short_demo, tmp_path / "again")  # a new helper for the next run
    assert w.fallback_reason is None and writer._helper.proc.pid != killed[0]


def _serve(messages: list[tuple]) -> list[tuple]:
    """Run the helper's loop in this process on the given messages; its answers."""
    stdin = io.BytesIO(b"".join(pickle.dumps(m) for m in messages))
    stdout = io.BytesIO()
    writer.serve(stdin, stdout)
    stdout.seek(0)
    answers = []
    while stdout.tell() < len(stdout.getvalue()):
        answers.append(pickle.load(stdout))
    return answers


def test_the_helper_reports_an_error_and_deletes_its_files(tmp_path):
    trace = Simulation(hydrosim.load(ELBOW_STEP, {"duration": 0.05})).run()
    bad = dataclasses.replace(trace, columns={"noslash": trace.t.copy()})  # not "<joint>/<signal>"
    answers = _serve([("open", str(tmp_path), "hydrosim"), ("rows", bad), ("close", bad.rows(0, 0), None)])
    assert answers[0][0] == "error" and "noslash" in answers[0][1]
    assert list(tmp_path.iterdir()) == []
    answers = _serve([("open", str(tmp_path), "hydrosim"), ("close", trace.rows(0, 0), None)])
    assert answers == [("error", "no rows were sent")]


def test_the_helper_answers_ok_with_its_recording_id(tmp_path):
    trace = Simulation(hydrosim.load(ELBOW_STEP, {"duration": 0.05})).run()
    answers = _serve([("open", str(tmp_path), "app"), ("rows", trace.rows(0, 20)), ("rows", trace.rows(20, 50)),
                      ("close", trace.rows(0, 0), None), ("open", str(tmp_path / "x"), "app"), ("abort",)])
    assert answers[0][0] == "ok" and len(answers[0][1]) == 36 and answers[1] == ("aborted",)
    content = recording_content(tmp_path / "recording.rrd")
    q = content[("/joints/elbow/q", "Scalars:scalars")]
    assert [v[0] for _, v in q] == trace.col("elbow", "q").tolist()
    np.testing.assert_array_equal(read_parquet(tmp_path / "trace.parquet")["elbow/q"], trace.col("elbow", "q"))


def test_abort_leaves_the_old_directory_and_no_temporary_files(tmp_path, monkeypatch, short_demo):
    _inline(monkeypatch, False)
    old = tmp_path / "run"
    old.mkdir()
    (old / "keep.txt").write_text("old run")
    w = RunWriter(old)
    trace = Simulation(short_demo).run(on_chunk=w.send)
    assert w.streaming and len(trace) == 1700
    w.abort()
    assert [p.name for p in tmp_path.iterdir()] == ["run"]
    assert [p.name for p in old.iterdir()] == ["keep.txt"]
    w = _write(short_demo, tmp_path / "next")  # the helper is free for the next run
    assert w.fallback_reason is None


def test_an_exception_in_the_run_leaves_nothing(tmp_path, monkeypatch):
    _inline(monkeypatch, False)
    sc = hydrosim.load(ELBOW_STEP, {"duration": 1.2})

    def boom(*args, **kwargs):
        raise RuntimeError("metrics broke")

    monkeypatch.setattr(hydrosim.api, "run_metrics", boom)
    with pytest.raises(RuntimeError, match="metrics broke"):
        hydrosim.run_scenario(sc, out=tmp_path / "run")
    assert list(tmp_path.iterdir()) == []


def test_inline_turns_the_helper_off(tmp_path, monkeypatch):
    _inline(monkeypatch)
    w = RunWriter(tmp_path / "run")
    assert not w.streaming
    w.abort()
    _inline(monkeypatch, False)
    w = RunWriter(tmp_path / "run", record=False)  # parquet only: written at the end, here
    assert not w.streaming
    w.abort()


def test_two_writers_at_once_share_nothing(tmp_path, monkeypatch, short_demo):
    _inline(monkeypatch, False)
    first = RunWriter(tmp_path / "a")
    second = RunWriter(tmp_path / "b")  # the helper is busy: this one writes in-process
    assert first.streaming and not second.streaming
    first.abort()
    second.abort()


# ----------------------------------------------------------------------------------- the process
def test_the_helper_process_loads_no_mujoco():
    code = ("import sys, hydrosim, hydrosim.writer, hydrosim.recording, hydrosim.parquet; "
            "print(sorted(m for m in ('mujoco', 'scipy', 'numba') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]"


def test_the_helper_ignores_ctrl_c_and_exits_when_its_parent_closes_stdin():
    helper = writer._Helper()
    try:
        assert os.getsid(helper.proc.pid) == helper.proc.pid  # its own session: no terminal Ctrl-C
        time.sleep(0.2)
        helper.proc.send_signal(signal.SIGINT)
        time.sleep(0.2)
        assert helper.proc.poll() is None
    finally:
        helper.close()
    assert helper.proc.wait(timeout=30) == 0


def test_a_forked_child_does_not_use_its_parents_helper(monkeypatch):
    _inline(monkeypatch, False)
    writer.prestart()
    helper = writer._helper
    helper_pid = helper.proc.pid
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: it must see the helper as not its own
        try:
            os.write(write, b"1" if not helper.alive() else b"0")
        finally:
            os._exit(0)
    os.waitpid(pid, 0)
    assert os.read(read, 1) == b"1"
    assert helper.alive() and helper.proc.pid == helper_pid


def test_concurrent_threads_get_distinct_writers(tmp_path, monkeypatch):
    _inline(monkeypatch, False)
    got = []

    def make(i):
        w = RunWriter(tmp_path / f"r{i}")
        got.append(w.streaming)
        time.sleep(0.1)
        w.abort()

    threads = [threading.Thread(target=make, args=(i,)) for i in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert got.count(True) <= 1


def test_a_live_sink_and_the_writer_both_get_every_row(tmp_path, monkeypatch):
    _inline(monkeypatch, False)

    class Sink:
        def __init__(self):
            self.rows = []

        def send(self, rows):
            self.rows.append(rows)

    sink = Sink()
    sc = hydrosim.load(ELBOW_STEP, {"duration": 1.2})
    result = hydrosim.run_scenario(sc, out=tmp_path / "run", live=sink)
    assert len(sink.rows) == 3 and sent_rows_match(sink.rows, result.trace)
    assert sum(len(r) for r in sink.rows) == len(result.trace)
    np.testing.assert_array_equal(read_parquet(tmp_path / "run" / "trace.parquet")["elbow/q"],
                                  result.trace.col("elbow", "q"))
    content = recording_content(tmp_path / "run" / "recording.rrd")
    assert [v[0] for _, v in content[("/joints/elbow/q", "Scalars:scalars")]] == result.trace.col("elbow", "q").tolist()


def test_a_helper_is_replaced_after_its_last_run(tmp_path, monkeypatch):
    # Rerun never frees a recording stream (4 threads and ~5 MB each): a helper serves RUNS_PER_HELPER runs
    _inline(monkeypatch, False)
    monkeypatch.setattr(writer, "RUNS_PER_HELPER", 2)
    monkeypatch.setattr(writer, "SUCCESSOR_AHEAD", 1)
    writer._shutdown()  # a fresh helper, so that its runs are counted from here
    sc = hydrosim.load(ELBOW_STEP, {"duration": 0.6})
    used = []
    for i in range(5):
        w = RunWriter(tmp_path / f"r{i}")
        assert w.streaming
        used.append(w._helper.proc)
        trace = Simulation(sc).run(on_chunk=w.send)
        w.finish(sc, trace, run_metrics(sc, trace, 0.1))
        assert w.fallback_reason is None
        assert len(recording_content(tmp_path / f"r{i}" / "recording.rrd")[("/joints/elbow/q", "Scalars:scalars")]) \
            == len(trace)
    pids = [p.pid for p in used]
    assert pids[0] == pids[1] != pids[2] == pids[3] != pids[4]
    for proc in (used[0], used[2]):
        assert proc.wait(timeout=30) == 0  # a retired helper exits by itself
