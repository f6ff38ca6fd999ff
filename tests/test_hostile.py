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


# ------------------------------------------------------------------ valve parameters judged by what they imply
HYD_SINE = str(ROOT / "scenarios" / "elbow_hydraulic_sine.toml")
FIG16 = str(ROOT / "scenarios" / "paper" / "fig16_hydraulic_sine_lam20.toml")


@pytest.mark.parametrize("sets, needles", [
    # sub-steps a run implies: bounded at load with the figure (1e9 sub-steps would never end; 1e27 would
    # overflow the compiled counter and leave the valves frozen)
    (["joints.elbow.actuator.max_substep=1e-9"], ["joints.elbow.actuator.max_substep: expected at most 2e8 "
                                                  "hydraulic sub-steps over the run, got 5e+08"]),
    (["joints.elbow.actuator.max_substep=1e-30"], ["joints.elbow.actuator.max_substep: expected at most 2e8",
                                                   "got 5e+29"]),
    (["duration=100", "joints.elbow.actuator.bulk_modulus=1e12"],
     ["joints.elbow.actuator.bulk_modulus: expected at most 2e8 hydraulic sub-steps"]),
    (["joints.elbow.actuator.bulk_modulus=1e15"], ["joints.elbow.actuator.bulk_modulus: expected <= 1e+12 Pa"]),
    (["joints.elbow.actuator.bulk_modulus=1e30"], ["joints.elbow.actuator.bulk_modulus: expected <= 1e+12 Pa"]),
    (["joints.elbow.actuator.dead_volume_a=1e-12"], ["joints.elbow.actuator.dead_volume_a: expected >= min_volume"]),
    (["joints.elbow.actuator.bleed=1e-2"], ["joints.elbow.actuator.bleed: expected at most 2e8 hydraulic sub-steps"]),
])
def test_valve_parameters_bounded_at_load(tmp_path, capsys, sets, needles):
    out = tmp_path / "run"
    argv = ["run", HYD_SINE, "--out", str(out), "--no-record", "--set", "duration=0.5"]
    for s in sets:
        argv += ["--set", s]
    _refused(capsys, argv, *needles)
    assert not out.exists()


POWER_UNIT = str(ROOT / "scenarios" / "circuit" / "elbow_hydraulic_sine_power_unit.toml")


@pytest.mark.parametrize("value, figure", [("1e-12", "got 6e+11"), ("1e-30", "got 6e+29")])
def test_a_power_units_substeps_are_bounded_at_load(tmp_path, capsys, value, figure):
    """On a power unit every valve and the circuit step at the finest sub-step: the circuit's own max_substep
    counts (1e-12 s made a 0.2 s run of 6e11 sub-steps that ignored SIGTERM)."""
    out = tmp_path / "run"
    _refused(capsys, ["run", POWER_UNIT, "--out", str(out), "--no-record", "--set", "duration=0.2",
                      "--set", f"hydraulics.max_substep={value}"],
             "hydraulics.max_substep: expected at most 2e8 hydraulic sub-steps over the run", figure,
             "for the circuit and each of 2 valve(s)")
    assert not out.exists()


@pytest.mark.parametrize("scenario, sets, needles", [
    (HYD_SINE, ["joints.elbow.actuator.internal_leakage=1e-3"],
     ["joints.elbow.actuator.internal_leakage: expected valve parameters with a holding equilibrium"]),
    (HYD_SINE, ["joints.elbow.actuator.bleed=1e-2"],
     ["joints.elbow.actuator.bleed: expected valve parameters with a holding equilibrium"]),
    (HYD_SINE, ["joints.elbow.actuator.bleed=1e-3", "joints.elbow.actuator.internal_leakage=1e-3"],
     ["joints.elbow.actuator: expected valve parameters with a holding equilibrium",
      "given: internal_leakage = 0.001, bleed = 0.001"]),
    (HYD_SINE, ["joints.elbow.actuator.dead_band=0.999"],
     ["joints.elbow.actuator.dead_band: expected a dead band that leaves the holding spool position inside the "
      "spool range", "= 1.062 > spool_limit 1"]),
    (FIG16, ["joints.elbow.initial.qd=3.0"],
     ["joints.elbow.initial.qd: expected an initial velocity the cylinder can hold"]),
])
def test_no_holding_equilibrium_is_exit_2_naming_the_key(tmp_path, capsys, scenario, sets, needles):
    out = tmp_path / "run"
    argv = ["run", scenario, "--out", str(out), "--no-record", "--set", "duration=0.002"]  # short: the sub-step bound
    for s in sets:                                                                          # passes, the start fails
        argv += ["--set", s]
    err = _refused(capsys, argv, *needles)
    assert err.startswith(f"error: {scenario}: ")
    assert not out.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.slow  # seconds of a real process or many runs: make test, not make check
@pytest.mark.parametrize("scenario, duration, key", [
    (HYD_SINE, 1.5, "joints.elbow.actuator.max_substep"),
    (POWER_UNIT, 0.5, "hydraulics.max_substep"),  # every valve and the circuit at the circuit's sub-step
], ids=["valve", "power-unit"])
def test_many_substeps_per_row_still_stop_on_a_signal(tmp_path, scenario, duration, key):
    """1e5 sub-steps a physics step (a valve's or the power unit's max_substep = 1e-8 s): the loop's segments
    shrink, so SIGTERM stops it within a segment, not after 5,000 rows (minutes) of it."""
    import signal

    proc = subprocess.Popen([sys.executable, "-m", "hydrosim.cli", "run", scenario, "--out", str(tmp_path / "run"),
                             "--no-record", "--progress", "--set", f"duration={duration}", "--set", f"{key}=1e-8"],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    seen = []
    for line in proc.stderr:
        seen.append(line)
        if line.startswith("simulated ") and not line.startswith("simulated 0.0 "):
            break
    proc.send_signal(signal.SIGTERM)
    _, rest = proc.communicate(timeout=120)
    err = "".join(seen) + rest
    assert proc.returncode == 128 + signal.SIGTERM, err
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["status"] == "partial" and 0 < metrics["samples"] < duration * 1000, err


def test_the_default_valves_take_three_substeps_a_millisecond():
    """The figure docs/hydraulics.md gives ("Valve parameters bounded by what they imply")."""
    from hydrosim.core.hydraulics import ValveCylinderParams, substep_count

    assert substep_count(ValveCylinderParams.elbow(), 1e-3) == 3
    assert substep_count(ValveCylinderParams.shoulder(), 1e-3) == 3
    n = substep_count(ValveCylinderParams.elbow(max_substep=1e-30), 1e-3)  # a Python int: no overflow
    assert isinstance(n, int) and 0.99e27 < n < 1.01e27
