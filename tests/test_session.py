"""The step API (hydrosim.session): driven with a bundled law's commands, a run is bit-identical to the
scenario run with that law; bad commands are clear errors and leave the session usable; close writes the
run directory as `hydrosim run` does."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from tests_support import ROOT

import hydrosim
from controllers.smc import SMCSPO

HYDRAULIC = ROOT / "scenarios" / "elbow_hydraulic_sine.toml"


def _smcspo_scenario(duration=2.0):
    return hydrosim.load(HYDRAULIC, {"duration": duration}, {"elbow": "smcspo"})


def test_stepping_with_smcspo_commands_is_bit_identical_to_the_scenario_run():
    sc = _smcspo_scenario()
    reference = hydrosim.run(sc)
    j = sc.joint("elbow")
    law = SMCSPO(j.gains, j.control_dt)
    law.reset(0.0, j.initial_q, j.initial_qd)
    steps = 0
    with hydrosim.open(sc, external=["elbow"]) as s:
        obs = s.reset()
        while not obs.done:
            o = obs.joints["elbow"]
            obs = s.step({"elbow": law.update(obs.t, o.y, o.ref, o.ref_d, o.ref_dd, o.y_dot)})
            steps += 1
    trace = s.trace
    assert obs.status == trace.status == reference.status == "complete"
    assert steps == round(sc.duration / j.control_dt)
    assert trace.controllers["elbow"] == "external"
    own = {f"elbow/{n}" for n in SMCSPO.signal_names}
    assert set(reference.columns) - set(trace.columns) == own  # the law's signals are the driver's own
    for name, col in trace.columns.items():
        np.testing.assert_array_equal(col, reference.columns[name], err_msg=name)
    np.testing.assert_array_equal(trace.body_pos, reference.body_pos)


def test_bad_commands_are_clear_errors_and_the_session_stays_usable():
    sc = _smcspo_scenario(0.05)
    with hydrosim.open(sc, external=["elbow"]) as s:
        obs = s.reset()
        t0 = obs.t
        for bad, err in (({"elbow": math.nan}, ValueError), ({"shoulder": 1.0}, KeyError), ({}, KeyError),
                         ({"elbow": "1"}, TypeError), ([1.0, 2.0], ValueError)):
            with pytest.raises(err):
                s.step(bad)
        obs2 = s.step({"elbow": 0.0})  # still usable: the bad calls changed nothing
        assert obs2.t > t0 and not obs2.done
        while not obs2.done:
            obs2 = s.step([0.0])  # a sequence in the order of obs.due
        with pytest.raises(RuntimeError, match="the run has ended"):
            s.step({"elbow": 0.0})
        again = s.reset()
        assert again.t == 0.0 and not again.done


def test_close_writes_the_run_directory_as_hydrosim_run_does(tmp_path):
    sc = _smcspo_scenario(0.2)
    with hydrosim.open(sc, external=["elbow"], out=tmp_path / "run", record=False) as s:
        obs = s.reset()
        while not obs.done:
            obs = s.step({"elbow": 0.0})
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["status"] == "complete" and metrics["samples"] == 200
    assert (tmp_path / "run" / "trace.parquet").is_file()


def test_a_valve_joint_takes_its_spool_command():
    sc = _smcspo_scenario(0.1)
    with hydrosim.open(sc, external=["elbow"], command="spool") as s:
        obs = s.reset()
        while not obs.done:
            obs = s.step({"elbow": 0.3})
    spool_cmd = s.trace.col("elbow", "spool_cmd")
    np.testing.assert_allclose(spool_cmd, 0.3, rtol=0, atol=1e-12)  # x0 + u/g, to rounding
