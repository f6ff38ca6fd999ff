"""The bundled scenarios and scenario scripts, run headless end to end."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import hydrosim

pytestmark = pytest.mark.slow  # make check leaves this module out; make test runs it

ROOT = Path(__file__).resolve().parents[1]
BUNDLED = sorted(p for p in (ROOT / "scenarios").rglob("*.toml") if "sweeps" not in p.parts)  # sweep files apart


@pytest.mark.parametrize("path", BUNDLED, ids=lambda p: p.stem)
def test_bundled_scenarios_load(path):
    sc = hydrosim.load(path)
    assert sc.duration > 0 and sc.joints


def test_three_joint_demo_moves_every_joint_with_its_own_controller():
    result = hydrosim.run_scenario(ROOT / "scenarios" / "three_joint_demo.toml")
    tr = result.trace
    assert tr.status == "complete"
    assert tr.controllers == {"base": "pid", "shoulder": "pid", "elbow": "pdsmcspo"}
    for joint in ("base", "shoulder", "elbow"):
        assert np.ptp(tr.col(joint, "q")) > 0.2, joint  # every joint travels more than 0.2 rad
    # base tracks its 0.4 rad sine within 0.05 rad, the elbow its 0.4 rad sine within 30 mrad, the
    # shoulder ends within 5 mrad of its 0.3 rad raise
    assert result.metrics["joints"]["base"]["max_abs_error"] < 0.05
    assert result.metrics["joints"]["elbow"]["max_abs_error"] < 0.03
    assert abs(tr.col("shoulder", "error")[-1]) < 5e-3


def test_gain_study_script_runs_headless(tmp_path):
    proc = subprocess.run([sys.executable, str(ROOT / "scenarios" / "elbow_gain_study.py"), "--out",
                           str(tmp_path), "--no-record"], capture_output=True, text=True, cwd=tmp_path,
                          env={"PATH": "/usr/bin:/bin", "HOME": str(tmp_path)}, timeout=300)
    assert proc.returncode == 0, proc.stderr
    metrics = {case: json.loads((tmp_path / case / "metrics.json").read_text())["joints"]["elbow"]
               for case in ("soft", "nominal", "stiff")}
    # stiffer PD gains settle faster with less overshoot
    assert metrics["stiff"]["settling_time_s"] < metrics["nominal"]["settling_time_s"] < \
        metrics["soft"]["settling_time_s"]
    assert metrics["stiff"]["overshoot_pct"] < metrics["nominal"]["overshoot_pct"] < metrics["soft"]["overshoot_pct"]
    assert "nominal" in proc.stdout


def test_api_takes_controller_names_and_objects():
    from tests_support import ConstantTorque

    result = hydrosim.run_scenario(ROOT / "scenarios" / "elbow_step.toml", overrides={"duration": 0.2},
                                   controllers={"base": "hold", "elbow": ConstantTorque(100.0)})
    assert result.trace.controllers["base"] == "hold"
    assert result.trace.controllers["elbow"] == "constant_torque"
    np.testing.assert_array_equal(result.trace.col("elbow", "u"), 100.0)
    assert result.run_dir is None
    with pytest.raises(KeyError):
        hydrosim.run_scenario(ROOT / "scenarios" / "elbow_step.toml", controllers={"wrist": ConstantTorque()})


def test_gym_policies_script_prints_the_returns_and_the_law_beats_random(tmp_path):
    pytest.importorskip("gymnasium")
    proc = subprocess.run([sys.executable, str(ROOT / "scenarios" / "gym_policies.py"), "--duration", "1"],
                          capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    returns = {line.split(":")[0]: float(line.split("(")[1].split(",")[0]) for line in proc.stdout.splitlines()}
    assert set(returns) == {"random", "smcspo"}
    assert returns["random"] < 0 and returns["smcspo"] > returns["random"] / 100  # |return| 100x smaller
