"""Ctrl-C and SIGTERM during a real `hydrosim run` process: partial outputs, complete files, 130 / 143."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import pytest
from tests_support import ROOT, rerun_cli

from hydrosim.outputs.rundir import read_parquet


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_mid_run_writes_partial_outputs(sig, code, tmp_path):
    out = tmp_path / "run"
    # the hydraulic elbow for 600 s of simulated time: minutes of wall time, stopped after about 3 s
    scenario = ROOT / "scenarios" / "elbow_hydraulic_sine.toml"
    proc = subprocess.Popen([sys.executable, "-m", "hydrosim.cli", "run", str(scenario), "--out", str(out),
                             "--set", "duration=600.0"], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    time.sleep(3.0)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == code, stderr
    assert f"interrupted by {signal.Signals(sig).name}" in stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "partial"
    assert 0 < metrics["samples"] < 600_000
    cols = read_parquet(out / "trace.parquet")
    assert len(cols["t"]) == metrics["samples"]
    verify = subprocess.run([rerun_cli(), "rrd", "verify", str(out / "recording.rrd")], capture_output=True,
                            text=True)
    assert verify.returncode == 0, verify.stderr
    assert [p.name for p in tmp_path.iterdir()] == ["run"]  # no temporary directory left behind
