"""The fast path (compiled sample loop) gives the same trace as the plain Python path."""

from __future__ import annotations

import numpy as np
import pytest
from tests_support import ELBOW_STEP, ROOT, ConstantTorque

import hydrosim
from hydrosim import fastloop
from hydrosim.simulation import Simulation

pytestmark = pytest.mark.skipif(not fastloop.AVAILABLE, reason="numba is not installed")

TORQUE_ARM = {"joints.shoulder.actuator": {"kind": "torque"},
              "joints.shoulder.gains": {"kp": 3.0e5, "ki": 3.0e5, "kd": 3.0e4, "tf": 0.005},
              "joints.base.actuator": {"kind": "servo_motor", "limit": 500.0}}


def _same(a, b):
    assert a.columns.keys() == b.columns.keys()
    for name in a.columns:
        np.testing.assert_array_equal(a.columns[name], b.columns[name], err_msg=name)
    np.testing.assert_array_equal(a.body_pos, b.body_pos)
    np.testing.assert_array_equal(a.body_quat, b.body_quat)
    assert (a.status, a.message) == (b.status, b.message)


@pytest.mark.parametrize("path, over", [
    (ROOT / "benchmarks" / "spo_torque.toml", {"duration": 2.0}),
    (ELBOW_STEP, {**TORQUE_ARM, "duration": 1.0, "joints.base.control_dt": 0.004,
                  "joints.elbow.sensor.noise_sd": 1e-3, "joints.elbow.sensor.quantization": 1e-4,
                  "joints.elbow.disturbance": {"kind": "sine", "amplitude": 100.0, "omega": 3.0}}),
    (ROOT / "scenarios" / "paper_smc_vs_pdsmc.toml", {"duration": 0.5}),
    (ROOT / "scenarios" / "paper_spo_step.toml", {"duration": 0.5, "joints.link.controller": "pdsmcspo",
                                                  "joints.link.gains.kd": 0.5}),
])
def test_fast_and_plain_paths_give_the_same_trace(path, over):
    sc = hydrosim.load(path, over)
    fast, plain = Simulation(sc), Simulation(sc)
    a, b = fast.run(), plain.run(fast=False)
    assert fast.used_fast_path and not plain.used_fast_path
    _same(a, b)
    # the controller objects end in the same state either way
    for j in sc.joint_names:
        assert dict(fast.controllers[j].signals) == dict(plain.controllers[j].signals)


def test_fast_path_reports_a_non_finite_torque():
    sc = hydrosim.load(ROOT / "scenarios" / "paper_spo_step.toml", {"duration": 0.2,
                                                                    "joints.link.gains.J": 1e308,
                                                                    "joints.link.gains.B": 1e308})
    fast, plain = Simulation(sc), Simulation(sc)
    a, b = fast.run(), plain.run(fast=False)
    assert a.status == b.status == "failed" and len(a) == len(b)
    assert "link" in a.message


def test_fast_path_only_where_it_applies():
    # a valve-driven joint, an observer, or a controller object of the user's: the plain path
    assert not Simulation(hydrosim.load(ELBOW_STEP)).fast_path_available()  # shoulder on its valve
    sc = hydrosim.load(ELBOW_STEP, TORQUE_ARM)
    assert Simulation(sc).fast_path_available()
    assert not Simulation(sc, {"elbow": ConstantTorque(1.0)}).fast_path_available()
