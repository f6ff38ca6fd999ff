"""The same scenario and seed give a bit-identical trace in another process (both loop paths)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from tests_support import ROOT

import hydrosim
from hydrosim.outputs.rundir import read_parquet

pytestmark = pytest.mark.slow  # make check leaves this module out; make test runs it

NOISY = {"duration": 1.0, "joints.elbow.sensor.noise_sd": 2e-3, "joints.elbow.sensor.quantization": 1e-4,
         "joints.base.sensor.noise_sd": 1e-3}


@pytest.mark.parametrize("path", ["scenarios/elbow_hydraulic_sine.toml", "benchmarks/spo_torque.toml"])
def test_bit_identical_trace_in_another_process(path, tmp_path):
    out = tmp_path / "run"
    sets = [arg for k, v in NOISY.items() for arg in ("--set", f"{k}={v}")]
    subprocess.run([sys.executable, "-m", "hydrosim.cli", "run", str(ROOT / path), "--out", str(out),
                    "--no-record", *sets], check=True, capture_output=True)
    theirs = read_parquet(out / "trace.parquet")
    ours = hydrosim.run(hydrosim.load(ROOT / path, NOISY))
    np.testing.assert_array_equal(theirs["t"], ours.t)
    for name, col in ours.columns.items():
        np.testing.assert_array_equal(theirs[name], col, err_msg=name)
