"""Hostile input through the real command line: what a run would allocate and simulate is bounded before it
starts, only regular files are read, finite numbers that would overflow are refused at load (naming the
key), and what can only show in the run stops it with its outputs. Each case: exit 2, one line, nothing
written; or the run's own status with its files."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from tests_support import ROOT

from hydrosim.cli import main
from hydrosim.outputs.rundir import read_parquet

ELBOW_STEP = str(ROOT / "scenarios" / "elbow_step.toml")
UNIT = """name = "unit"
duration = 3.0
physics_dt = 0.001
[plant]
model = "mass_damper"
J = 1.0
[joints.link]
controller = "pid"
gains = { kp = 100.0, kd = 20.0 }
"""


def _refused(capsys, argv, *needles) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and "Traceback" not in err, err
    for n in needles:
        assert n in err, err
    return err


@pytest.mark.parametrize("sets, needles", [
    (["duration=5e4"], ["duration: the run would hold", "GiB of arrays in memory (at most 2 GiB)"]),
    (["duration=1e6"], ["duration: expected at most 5e7 physics steps"]),
    (["duration=0.01", "joints.elbow.control_dt=1e5"], ["joints.elbow.control_dt: expected at most the duration"]),
    (["joints.elbow.initial.qd=1e300"], ["joints.elbow.initial.qd: expected a number <= 10000"]),
    (["joints.elbow.sensor.quantization=1e-320"], ["joints.elbow.sensor.quantization: expected 0 (none) or at least"]),
    (['joints.elbow.reference={kind="ramp",slope=1e308}'], ["joints.elbow.reference: expected a finite signal"]),
    (['joints.elbow.reference={kind="sine",amplitude=1e308,omega=1.0}'], ["joints.elbow.reference: expected"]),
    (['joints.elbow.reference={kind="step",amplitude=1e4}'], ["joints.elbow.reference: expected values within"]),
])
def test_bounds_decided_at_load(tmp_path, capsys, sets, needles):
    out = tmp_path / "run"
    argv = ["run", ELBOW_STEP, "--out", str(out), "--no-record"]
    for s in sets:
        argv += ["--set", s]
    _refused(capsys, argv, *needles)
    assert not out.exists()


def test_a_tiny_inertia_is_refused(tmp_path, capsys):
    path = tmp_path / "unit.toml"
    path.write_text(UNIT.replace("J = 1.0", "J = 1e-300"))
    _refused(capsys, ["run", str(path), "--out", str(tmp_path / "o")], "plant.J: expected a number >= 1e-06")


@pytest.mark.parametrize("depth, needle", [(10, "joints.link.reference.terms[0].terms[0]"),
                                           (200, "malformed TOML: nested too deeply")])
def test_sum_signals_nested_deep_are_one_line(tmp_path, capsys, depth, needle):
    term = '{ kind = "constant", value = 0.0 }'
    for _ in range(depth):
        term = f'{{ kind = "sum", terms = [{term}] }}'
    path = tmp_path / "deep.toml"
    path.write_text(UNIT + f"reference = {term}\n")
    assert len(path.read_text()) < 10_000
    err = _refused(capsys, ["run", str(path), "--out", str(tmp_path / "o")], needle)
    assert depth > 10 or "expected sum signals nested at most 8 deep" in err


@pytest.mark.parametrize("kind", ["device", "fifo", "directory", "huge"])
def test_only_regular_files_of_a_sane_size_are_read(tmp_path, kind):
    if kind == "device":
        path = "/dev/zero"
    elif kind == "fifo":
        path = str(tmp_path / "pipe.toml")
        os.mkfifo(path)
    elif kind == "directory":
        path = str(tmp_path)
    else:
        path = str(tmp_path / "huge.toml")
        with open(path, "w") as f:
            f.write(UNIT + "# " + "x" * (2 << 20) + "\n")
    # a child process with a timeout: reading a FIFO or /dev/zero must neither block nor fill the memory
    proc = subprocess.run([sys.executable, "-m", "hydrosim.cli", "run", path, "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1
    assert ("expected a regular file" in proc.stderr) if kind != "huge" else ("at most 1048576 bytes" in proc.stderr)


def test_a_huge_disturbance_diverges_at_its_sample_and_keeps_the_trace(tmp_path, capsys):
    path = tmp_path / "unit.toml"
    path.write_text(UNIT + 'disturbance = { kind = "step", amplitude = 1e300, time = 2.0 }\n')
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--no-record"]) == 1
    err = capsys.readouterr().err
    assert "diverged at t = 2 s (joint link)" in err and "Traceback" not in err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "diverged" and metrics["samples"] == 2000
    assert len(read_parquet(out / "trace.parquet")["t"]) == 2000
