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


# What a run and a validation case are computed from, as digests: a trace with smooth steps (powers) and one with
# sines and a chirp (the references), Monte Carlo draws of a log-uniform (exp), the fixed pump's case (ROS2's
# solves). Printed as JSON by a process whose numpy and OpenBLAS may pick other code for this CPU.
_DIGESTS = """
import hashlib, json, numpy as np, hydrosim
from hydrosim.core.distributions import Distribution
from hydrosim.validation.cases import PUMP_CASE
from hydrosim.validation.validate import run_case

def md5(*arrays):
    h = hashlib.md5()
    for a in arrays:
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    return h.hexdigest()

out = {}
for name, over in (("elbow_hydraulic_sine", {"duration": 1.5}),  # its first smooth step starts at 1 s
                   ("three_joint_demo", {"duration": 0.5, "joints.elbow.reference": {"kind": "chirp",
                    "amplitude": 0.2, "omega0": 1.0, "omega1": 9.0, "duration": 0.4, "time": 0.05}})):
    tr = hydrosim.run(hydrosim.load(name, over))
    out[name] = md5(tr.t, *(tr.columns[k] for k in sorted(tr.columns)))
out["log_uniform"] = md5(Distribution("log_uniform", 1e-3, 4.0).draw(np.random.default_rng(5), 64))
run = run_case(PUMP_CASE)
out["fixed_pump"] = md5(run["time"], *(run["signals"][k] for k in sorted(run["signals"])))
print(json.dumps(out))
"""


def _digests(env: dict) -> dict:
    import json
    import os

    proc = subprocess.run([sys.executable, "-c", _DIGESTS], capture_output=True, text=True, timeout=900, cwd=ROOT,
                          env={**os.environ, **env})
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.splitlines()[-1])


def test_the_same_bits_whatever_code_numpy_and_openblas_pick_for_this_cpu():
    """numpy picks SIMD code by CPU (AVX-512 routines for exp, pow, log where there is AVX-512) and OpenBLAS its
    kernels: both changed the last bits of traces and of a validation case between two machines. With every
    numpy dispatch target above its baseline switched off and OpenBLAS on its generic kernels (what a CPU
    without them runs), the digests are the same as with what this CPU gets (docs/design.md, "The same bits on
    every machine"). On a CPU with no such targets the two processes run the same code."""
    from numpy._core import _multiarray_umath as um

    extra = [f for f in um.__cpu_dispatch__ if um.__cpu_features__.get(f) and f not in um.__cpu_baseline__]
    limited = {"NPY_DISABLE_CPU_FEATURES": " ".join(extra), "OPENBLAS_CORETYPE": "Prescott"}
    assert _digests(limited) == _digests({})
