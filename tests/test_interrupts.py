"""Ctrl-C, SIGTERM and SIGHUP sent to a real `hydrosim run` process: in the loop (partial outputs), while the
outputs are written (they are finished), twice (acknowledged). The test waits for what the process says
it is doing (its --progress lines on stderr), never for a fixed time."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys

import pytest
from tests_support import ROOT, rerun_cli

from hydrosim.outputs.rundir import read_parquet

pytestmark = pytest.mark.slow  # make check leaves this module out; make test runs it

SCENARIO = ROOT / "scenarios" / "elbow_hydraulic_sine.toml"


def _start(tmp_path, duration: float) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "hydrosim.cli", "run", str(SCENARIO), "--out", str(tmp_path / "run"),
                             "--set", f"duration={duration}", "--progress"], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _wait_for(proc: subprocess.Popen, pattern: str, seen: list[str]) -> re.Match:
    """Read the child's stderr line by line until one matches (the child says it got there)."""
    rx = re.compile(pattern)
    for line in proc.stderr:
        seen.append(line)
        m = rx.search(line)
        if m:
            return m
    raise AssertionError(f"the child ended without printing {pattern!r}: {''.join(seen)}")


def _finish(proc: subprocess.Popen, seen: list[str]) -> str:
    _, rest = proc.communicate(timeout=300)
    return "".join(seen) + rest


def _check_files(out, status: str) -> dict:
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == status
    cols = read_parquet(out / "trace.parquet")
    assert len(cols["t"]) == metrics["samples"]
    verify = subprocess.run([rerun_cli(), "rrd", "verify", str(out / "recording.rrd")], capture_output=True,
                            text=True)
    assert verify.returncode == 0, verify.stderr
    assert sorted(p.name for p in out.parent.iterdir()) == ["run"]  # no temporary directory left behind
    return metrics


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_a_signal_in_the_loop_writes_partial_outputs(sig, tmp_path):
    proc = _start(tmp_path, 600.0)  # minutes of wall time at most
    seen: list[str] = []
    _wait_for(proc, r"simulated ([1-9][0-9.]*|0\.[1-9]) of 600 s", seen)  # the loop has run rows
    proc.send_signal(sig)
    stderr = _finish(proc, seen)
    assert proc.returncode == 128 + sig, stderr
    assert f"interrupted by {signal.Signals(sig).name}" in stderr
    metrics = _check_files(tmp_path / "run", "partial")
    assert 0 < metrics["samples"] < 600_000


@pytest.mark.slow
def test_signals_while_the_outputs_are_written_are_held_until_they_are_complete(tmp_path):
    proc = _start(tmp_path, 200.0)  # a long recording to write
    seen: list[str] = []
    _wait_for(proc, r"writing the outputs", seen)
    proc.send_signal(signal.SIGTERM)
    _wait_for(proc, r"SIGTERM received: finishing the outputs first", seen)
    proc.send_signal(signal.SIGINT)  # a second, impatient one
    _wait_for(proc, r"SIGINT received: finishing the outputs first", seen)
    stderr = _finish(proc, seen)
    assert proc.returncode == 128 + signal.SIGTERM, stderr
    assert "interrupted (SIGTERM) after the run: its outputs are complete" in stderr
    metrics = _check_files(tmp_path / "run", "complete")
    assert metrics["samples"] == 200_000


@pytest.mark.slow
def test_a_second_ctrl_c_after_the_first_does_not_lose_the_run(tmp_path):
    proc = _start(tmp_path, 600.0)
    seen: list[str] = []
    _wait_for(proc, r"simulated ([1-9][0-9.]*|0\.[1-9]) of 600 s", seen)
    proc.send_signal(signal.SIGINT)
    _wait_for(proc, r"writing the outputs", seen)
    proc.send_signal(signal.SIGINT)
    stderr = _finish(proc, seen)
    assert proc.returncode == 130, stderr
    _check_files(tmp_path / "run", "partial")


# ------------------------------------------------------------------ every command stops the same way
def _command(tmp_path, *argv) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "hydrosim.cli", *argv], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_compare_stops_on_a_signal_with_the_runs_so_far(sig, tmp_path):
    out = tmp_path / "cmp"
    proc = _command(tmp_path, "compare", str(SCENARIO), "--joint", "elbow", "--controllers", "pdsmcspo,smcspo",
                    "--set", "duration=600", "--no-record", "--progress", "--out", str(out))
    seen: list[str] = []
    _wait_for(proc, r"simulated ([1-9][0-9.]*|0\.[1-9]) of 600 s", seen)  # the first run's loop has run rows
    proc.send_signal(sig)
    stderr = _finish(proc, seen)
    assert proc.returncode == 128 + sig, stderr
    assert f"interrupted by {signal.Signals(sig).name} in the run pdsmcspo" in stderr and "Traceback" not in stderr
    doc = json.loads((out / "compare.json").read_text())
    assert list(doc["runs"]) == ["pdsmcspo"]  # the second run never started
    metrics = json.loads((out / "pdsmcspo" / "metrics.json").read_text())
    assert metrics["status"] == "partial" and 0 < metrics["samples"] < 600_000
    assert len(read_parquet(out / "pdsmcspo" / "trace.parquet")["t"]) == metrics["samples"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cmp"]


@pytest.mark.slow
def test_identify_names_the_signal_that_stopped_it_and_keeps_the_rows(tmp_path):
    out = tmp_path / "ident"
    # a 0.02 Hz low end: 50 s periods, several segments of rows (the default run is one segment)
    proc = _command(tmp_path, "identify", "--band", "0.02,3", "--progress", "--out", str(out))
    seen: list[str] = []
    _wait_for(proc, r"simulated [1-9][0-9.]* s of the excitation", seen)
    proc.send_signal(signal.SIGTERM)
    stderr = _finish(proc, seen)
    assert proc.returncode == 128 + signal.SIGTERM, stderr
    assert "interrupted: interrupted by SIGTERM at t = " in stderr and "SIGINT" not in stderr, stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "partial" and metrics["samples"] > 0
    assert not (out / "identify.json").exists()  # no fit of a cut excitation


@pytest.mark.slow
def test_report_stops_on_a_signal_and_writes_nothing_half(tmp_path):
    from tests_support import wait_until

    out = tmp_path / "rep"
    proc = _command(tmp_path, "report", "--quick", "--out", str(out))
    # the report's runs are under way once the first overlaid recording is in its temporary directory
    wait_until(lambda: any(tmp_path.glob(".rep.*.tmp/recordings/*.rrd")), 600, "the report's first recording")
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 128 + signal.SIGTERM, stderr
    assert "interrupted (SIGTERM)" in stderr and "Traceback" not in stderr, stderr
    assert list(tmp_path.iterdir()) == []  # written whole or not at all: nothing, no temporary directory, no lock


def test_a_signal_a_thread_not_ours_takes_is_held_in_a_library_callers_deferred_block(python_sigint):
    """Without the command line's watcher, a thread started before the block (a BLAS pool's, say) has the stop
    signals unblocked; when it takes SIGINT, Python runs the handler in the main thread wherever it is. Inside
    a deferred block (here: starting and joining threads, where a KeyboardInterrupt corrupts the bookkeeping)
    it is held and raised at the block's end, once."""
    import threading

    from tests_support import wait_until

    from hydrosim.interrupts import Interrupted, deferred_signals, held_signals, interruptible

    release = threading.Event()
    foreign = threading.Thread(target=release.wait)
    foreign.start()  # before the block: its mask lets the signals in
    done = []
    try:
        with pytest.raises(Interrupted) as caught:
            with deferred_signals():
                signal.pthread_kill(foreign.ident, signal.SIGINT)
                wait_until(lambda: held_signals() == (signal.SIGINT,), 10, "the held SIGINT")
                t = threading.Thread(target=done.append, args=(1,))
                t.start()
                t.join()
                done.append(2)  # the block ran to its end
        assert done == [1, 2] and caught.value.signum == signal.SIGINT and held_signals() == ()
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # put back after the block
        with pytest.raises(Interrupted):  # inside, an interruptible part raises a held signal at once
            with deferred_signals():
                signal.pthread_kill(foreign.ident, signal.SIGINT)
                wait_until(lambda: held_signals() == (signal.SIGINT,), 10, "the held SIGINT")
                with interruptible():
                    done.append(3)
        assert done == [1, 2]
    finally:
        release.set()
        foreign.join()
