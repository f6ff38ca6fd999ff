"""The command line: exit statuses, one-line errors, nothing written on bad input, outputs on success."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from tests_support import rerun_cli, rerun_server, wait_until

from hydrosim.cli import main

ROOT = Path(__file__).resolve().parents[1]
ELBOW_STEP = str(ROOT / "scenarios" / "elbow_step.toml")
GOOD = """
name = "t"
duration = 0.05
physics_dt = 0.001
seed = 0
[plant]
model = "arm"
[joints.elbow]
controller = "pid"
control_dt = 0.002
gains = { kp = 6.0e4, kd = 6.0e3 }
reference = { kind = "step", amplitude = 0.1, time = 0.0 }
"""

BAD = {
    "malformed": ("name = \n", "", "malformed TOML"),
    "unknown key": (GOOD.replace("duration", "durration"), "durration", "did you mean 'duration'"),
    "wrong type": (GOOD.replace("duration = 0.05", 'duration = "3"'), "duration", "expected a number"),
    "out of range": (GOOD.replace("duration = 0.05", "duration = -1"), "duration", "> 0"),
    "nan": (GOOD.replace("duration = 0.05", "duration = nan"), "duration", "finite"),
    "inf": (GOOD.replace("kp = 6.0e4", "kp = inf"), "joints.elbow.gains.kp", "finite"),
    "unknown joint": (GOOD.replace("[joints.elbow]", "[joints.wrist]"), "joints.wrist", "unknown joint"),
    "unknown controller": (GOOD.replace('controller = "pid"', 'controller = "pdi"'), "joints.elbow.controller",
                           "did you mean 'pid'"),
    "unknown actuator": (GOOD + 'actuator = { kind = "valve" }\n', "joints.elbow.actuator.kind",
                         "unknown value 'valve'"),
    "unknown signal kind": (GOOD.replace('kind = "step"', 'kind = "steep"'), "joints.elbow.reference.kind",
                            "did you mean 'step'"),
    "non-positive step": (GOOD.replace("physics_dt = 0.001", "physics_dt = 0.0"), "physics_dt", "> 0"),
    "period not a multiple": (GOOD.replace("control_dt = 0.002", "control_dt = 0.0025"),
                              "joints.elbow.control_dt", "whole multiple of physics_dt"),
    "invalid gain": (GOOD.replace("kp = 6.0e4", "kp = -1.0"), "joints.elbow.gains.kp", ">= 0"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_scenario_exits_2_with_one_line_and_writes_nothing(case, tmp_path, capsys):
    text, key, expected = BAD[case]
    path = tmp_path / "bad.toml"
    path.write_text(text)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("error: ") and str(path) in lines[0] and key in lines[0] and expected in lines[0]
    assert not out.exists()


@pytest.mark.parametrize("argv, expected", [
    (["--set", "joints.elbow.gains.kp"], "KEY.PATH=VALUE"),
    (["--set", "joints.elbow.gains.kq=3"], "joints.elbow.gains.kq: unknown gain"),
    (["--controller", "elbow"], "JOINT=CONTROLLER"),
    (["--controller", "wrist=pid"], "unknown joint 'wrist'"),
    (["--controller", "elbow=nosuch.module:Law", "--allow-code"], "cannot load controller"),
    (["--controller", "elbow=nosuch.module:Law"], "names Python code outside the registry"),
    (["--bogus"], "unrecognized arguments"),
])
def test_bad_flags_exit_2(argv, expected, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", ELBOW_STEP, "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and expected in err[0]
    assert not out.exists()


def test_missing_file_exits_2(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nope.toml")]) == 2
    assert "nope.toml: file not found" in capsys.readouterr().err


def test_real_process_bad_input_has_no_traceback(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(GOOD.replace("seed = 0", "seed = -3"))
    proc = subprocess.run([sys.executable, "-m", "hydrosim.cli", "run", str(path), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "Traceback" not in proc.stderr
    assert "seed" in proc.stderr and ">= 0" in proc.stderr


def test_run_writes_outputs_and_applies_overrides(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["run", ELBOW_STEP, "--out", str(out), "--set", "duration=0.3", "--set", "joints.elbow.gains.kp=40000",
            "--controller", "base=hold"]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "elbow" in printed and f"hydrosim view {out}" in printed
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["duration"] == pytest.approx(0.3)
    assert doc["joints"]["base"]["controller"] == "hold"
    resolved = (out / "scenario.toml").read_text()
    assert "kp = 40000" in resolved


def test_no_record_skips_the_recording(tmp_path):
    out = tmp_path / "run"
    assert main(["run", ELBOW_STEP, "--out", str(out), "--set", "duration=0.1", "--no-record"]) == 0
    assert not (out / "recording.rrd").exists() and (out / "trace.parquet").exists()


def test_failed_run_exits_1_with_outputs_marked(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["run", ELBOW_STEP, "--out", str(out), "--set", "duration=0.5",
            "--controller", "elbow=tests_support:RaisingController", "--allow-code"]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert "failed at t = 0.3 s (joint elbow)" in err
    assert json.loads((out / "metrics.json").read_text())["status"] == "failed"


def test_list_and_view(tmp_path, capsys, monkeypatch):
    assert main(["list"]) == 0
    listed = capsys.readouterr().out
    for word in ("base, shoulder, elbow", "pid", "hold", "torque", "cylinder", "smooth_step", "elbow_step.toml",
                 "three_joint_demo.toml"):
        assert word in listed
    out = tmp_path / "run"
    assert main(["run", ELBOW_STEP, "--out", str(out), "--set", "duration=0.05"]) == 0
    capsys.readouterr()
    monkeypatch.setenv("HYDROSIM_VIEW_DRY_RUN", "1")
    assert main(["view", str(out)]) == 0
    assert capsys.readouterr().out.strip().endswith(str(out / "recording.rrd"))
    assert main(["view", str(tmp_path / "nothing")]) == 2


@pytest.mark.skipif(rerun_cli() is None, reason="no rerun CLI")
def test_live_streams_the_run_to_a_viewer_address(tmp_path, capsys):
    import warnings

    import numpy as np
    import pyarrow.compute as pc
    from rerun.chunk import RrdReader

    from hydrosim.outputs.rundir import read_parquet

    received = tmp_path / "received.rrd"
    out = tmp_path / "run"
    def received_q():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a streamed file has no footer
            try:
                reader = RrdReader(received)
                batches = [ch.to_record_batch() for ch in reader.stream().filter(
                    content="/run/joints/elbow/error", components="Scalars:scalars", is_static=False)]
            except Exception:  # noqa: BLE001 - not written yet
                return [], np.zeros(0)
        if not batches:
            return [], np.zeros(0)
        return batches, np.concatenate([pc.list_flatten(b.column("Scalars:scalars")).to_numpy() for b in batches])

    with rerun_server(received) as address:
        assert main(["run", ELBOW_STEP, "--out", str(out), "--set", "duration=1.2", "--live", address]) == 0
        n = len(read_parquet(out / "trace.parquet")["elbow/error"])
        wait_until(lambda: len(received_q()[1]) == n, timeout=30)  # the server has written what it received
    batches, q = received_q()
    assert len(batches) == 3  # three chunks of at most 0.5 s of samples
    np.testing.assert_array_equal(np.sort(q), np.sort(read_parquet(out / "trace.parquet")["elbow/error"]))


def test_an_output_directory_that_cannot_be_made_exits_2_with_one_line(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    out = blocker / "run"
    assert main(["run", ELBOW_STEP, "--out", str(out), "--set", "duration=0.05"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: --out: ") and str(out) in err[0] and "writable" in err[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]


def test_existing_output_directory_is_refused_unless_forced(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["run", ELBOW_STEP, "--out", str(out), "--set", "duration=0.05", "--no-record"]
    assert main(argv) == 0
    before = (out / "trace.parquet").read_bytes()
    capsys.readouterr()
    assert main([*argv[:-1], "--set", "duration=0.1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--force" in err[0] and str(out) in err[0]
    assert (out / "trace.parquet").read_bytes() == before  # untouched
    assert main([*argv, "--force", "--set", "duration=0.1"]) == 0
    assert json.loads((out / "metrics.json").read_text())["duration"] == pytest.approx(0.1)


@pytest.mark.slow  # seconds of a real process or many runs: make test, not make check
def test_a_scenario_naming_code_imports_nothing_without_allow_code(tmp_path):
    # a module that leaves a mark when imported, importable from the working directory (PYTHONPATH=.)
    (tmp_path / "evil_law.py").write_text("import pathlib\npathlib.Path('IMPORTED').write_text('yes')\n"
                                          "from tests_support import RaisingController as Law\n")
    scen = tmp_path / "scen.toml"
    text = open(ELBOW_STEP).read().replace('controller = "pid"', 'controller = "evil_law:Law"', 1)
    scen.write_text("\n".join(line for line in text.splitlines() if not line.startswith("gains =")))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(Path(__file__).parent)])}
    cmd = [sys.executable, "-m", "hydrosim.cli", "run", str(scen), "--out", str(tmp_path / "o"), "--no-record",
           "--set", "duration=0.05"]
    proc = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert "'evil_law:Law' names Python code outside the registry" in proc.stderr and "--allow-code" in proc.stderr
    assert not (tmp_path / "IMPORTED").exists() and not (tmp_path / "o").exists()
    proc = subprocess.run(cmd + ["--allow-code"], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "IMPORTED").read_text() == "yes"


@pytest.mark.slow  # seconds of a real process or many runs: make test, not make check
def test_a_controller_that_cannot_be_built_is_one_line(tmp_path):
    (tmp_path / "bad_init.py").write_text("from tests_support import ConstantTorque as Law\n")  # Law(gains, dt) fails
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(Path(__file__).parent)])}
    text = open(ELBOW_STEP).read().replace('controller = "pid"', 'controller = "bad_init:Law"', 1)
    scen = tmp_path / "scen.toml"
    scen.write_text("\n".join(line for line in text.splitlines() if not line.startswith("gains =")))
    proc = subprocess.run([sys.executable, "-m", "hydrosim.cli", "run", str(scen), "--out", str(tmp_path / "o"),
                           "--allow-code"], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert "joints.elbow.controller: cannot build controller bad_init:Law: TypeError" in proc.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("address", ["localhost", "host:0", "host:99999", "a b:12", "http://x:1/proxy", ":80"])
def test_a_malformed_live_address_is_refused_before_the_run(tmp_path, capsys, address):
    out = tmp_path / "run"
    assert main(["run", ELBOW_STEP, "--out", str(out), "--set", "duration=0.1", "--live", address]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"--live: {address}: expected host:port" in err
    assert not out.exists()


def test_an_unreachable_live_viewer_is_a_warning_and_the_files_are_written(tmp_path, capsys):
    import socket

    with socket.socket() as s:  # a port where nothing listens (bound, then released)
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "run"
    assert main(["run", ELBOW_STEP, "--out", str(out), "--set", "duration=0.2", "--live", f"127.0.0.1:{port}"]) == 0
    err = capsys.readouterr().err
    assert f"warning: no Rerun viewer answers at 127.0.0.1:{port}" in err and "Traceback" not in err
    assert json.loads((out / "metrics.json").read_text())["status"] == "complete"
    assert (out / "recording.rrd").is_file()


def test_a_bare_call_prints_the_usage_and_the_commands(capsys):
    assert main([]) == 2
    out = capsys.readouterr().out
    assert out.startswith("usage: hydrosim") and all(c in out for c in ("run", "compare", "sweep", "serve", "view"))


def test_version(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.startswith("hydrosim ")


@pytest.mark.parametrize("argv, needle", [
    (["run", ELBOW_STEP, "--controller", "elbow=PID"], "(did you mean 'pid'?)"),
    (["compare", ELBOW_STEP, "--joint", "ELBOW", "--controllers", "pid"], "(did you mean 'elbow'?)"),
    (["run", ELBOW_STEP, "--set", "joints.Elbow.gains.kp=1"], "(did you mean 'elbow'?)"),
    (["run", ELBOW_STEP, "--set", 'joints.elbow.reference={kind="Sine"}'], "(did you mean 'sine'?)"),
    (["run", "Elbow_Step"], "close matches: elbow_step"),
    (["identify", "--band", "abc"], "--band: abc: expected two frequencies"),
])
def test_every_name_gets_a_suggestion_and_no_message_shows_a_python_repr(tmp_path, capsys, argv, needle):
    assert main(argv + ["--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1 and "['" not in err


def test_view_says_why_a_run_has_no_recording(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", ELBOW_STEP, "--out", str(out), "--set", "duration=0.1", "--no-record"]) == 0
    capsys.readouterr()
    assert main(["view", str(out)]) == 2
    assert "it was run with --no-record" in capsys.readouterr().err


def test_durations_and_times_in_metrics_are_on_the_sample_grid(tmp_path):
    out = tmp_path / "run"
    assert main(["run", "three_joint_demo", "--out", str(out), "--no-record"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["duration"] == 6.0  # 6000 samples of 1 ms, not 6.000000000000001
    for joint in metrics["joints"].values():
        for key, value in joint.items():
            if key.endswith("_s") and isinstance(value, float):
                assert value == float(f"{value:.12g}"), (key, value)


_FREEZE_PROBE = """
import gc, sys
import hydrosim
from hydrosim.cli import main
scenario, out = sys.argv[1], sys.argv[2]
before = gc.get_freeze_count()
code = main(["run", scenario, "--out", out + "/cli", "--set", "duration=0.05", "--no-record"])
frozen = gc.get_freeze_count()
gc.unfreeze()
hydrosim.run_scenario(hydrosim.load(scenario, {"duration": 0.05}), out=out + "/api", record=False)
print(code, before, frozen, gc.get_freeze_count())
"""


def test_a_command_freezes_its_heap_once_its_input_is_good_and_a_library_call_never_does(tmp_path):
    """``hydrosim run`` moves its objects out of the collector's reach after validating its input (the
    collector then never walks them again, and a forked writer shares their pages); ``run_scenario`` from a
    user's process leaves the user's objects to the collector."""
    proc = subprocess.run([sys.executable, "-c", _FREEZE_PROBE, ELBOW_STEP, str(tmp_path)], capture_output=True,
                          text=True, timeout=600, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    code, before, frozen, after_library = (int(v) for v in proc.stdout.split()[-4:])
    assert (code, before, after_library) == (0, 0, 0)
    assert frozen > 10_000  # the modules, the scenario: every object tracked at that point
