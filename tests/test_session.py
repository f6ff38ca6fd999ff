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


@pytest.mark.parametrize("external, says", [
    (["elbo"], "external: 'elbo': expected a joint of elbow_step: base, shoulder, elbow"),
    ("elbow", "external: 'elbow': expected a list of joint names, not a string (e.g. ['elbow'])"),
    ([], "external: []: expected at least one joint of elbow_step"),
    (["elbow", "elbow"], "external: ['elbow', 'elbow']: expected each joint once"),
    ([1], "external: 1: expected a joint of elbow_step"),
    (None, "external: None: expected a list of joint names of elbow_step"),
])
def test_unknown_or_mistyped_joints_are_one_line_naming_the_argument(external, says):
    with pytest.raises(hydrosim.InputError) as err:
        hydrosim.open("elbow_step", external=external)
    assert str(err.value).startswith(says) and "\n" not in str(err.value)


def test_a_command_kind_that_is_not_torque_or_spool_is_refused():
    with pytest.raises(hydrosim.InputError, match=r"^command: 'torq': expected 'torque' or 'spool'$"):
        hydrosim.open("elbow_step", external=["elbow"], command="torq")


def test_seeds_must_be_integers_and_an_integer_seed_is_used():
    sc = hydrosim.load("elbow_step", {"duration": 0.01})
    with hydrosim.open(sc, external=["elbow"]) as s:
        for bad in (1.5, 1.0, True, False, -1, "1", np.float64(2.0), [1]):
            with pytest.raises(hydrosim.InputError, match=r"^seed: .*: expected an integer >= 0 \(or None\)$"):
                s.reset(seed=bad)
            assert s.scenario.seed == sc.seed  # nothing changed
        s.reset(seed=np.int64(7))
        assert s.scenario.seed == 7
        s.reset(seed=3)
        assert s.scenario.seed == 3


def test_spool_commands_out_of_their_range_are_refused_and_the_session_stays_usable():
    sc = _smcspo_scenario(0.01)
    with hydrosim.open(sc, external=["elbow"], command="spool") as s:
        assert s.command_range("elbow") == (-1.0, 1.0)
        obs = s.reset()
        for bad, err in ((1e308, r"\[-1, 1\].*got 1e\+308"), (-1.5, r"got -1\.5"), (math.inf, "finite"),
                         (math.nan, "finite")):
            with pytest.raises(ValueError, match=err):
                s.step({"elbow": bad})
        assert s.step({"elbow": 1.0}).t > obs.t  # the end of the range is in it
    with hydrosim.open(sc, external=["elbow"]) as s:  # torques: any finite number (the valve saturates)
        assert s.command_range("elbow") == (-math.inf, math.inf)
        s.reset()
        with pytest.raises(ValueError, match="finite"):
            s.step({"elbow": -math.inf})
        s.step({"elbow": 1e308})
        assert s.trace is None


def test_a_session_stepped_from_four_threads_is_serialised():
    import threading

    sc = hydrosim.load("elbow_step", {"duration": 0.2})
    samples = round(0.2 / 0.002)
    applied: list[float] = []
    errors: list[BaseException] = []
    with hydrosim.open(sc, external=["elbow"]) as s:
        s.reset()
        start = threading.Barrier(4)

        def stepper(i: int) -> None:
            start.wait()
            for j in range(samples + 1):  # bounded: a thread cannot step more often than there are samples
                value = 1000.0 * i + j  # N m, each call's own (within the 17700 N m limit)
                try:
                    s.step({"elbow": value})
                except RuntimeError as exc:  # the run has ended: the only error allowed
                    if "the run has ended" not in str(exc):
                        errors.append(exc)
                    return
                except BaseException as exc:  # an internal error of a race
                    errors.append(exc)
                    return
                applied.append(value)

        threads = [threading.Thread(target=stepper, args=(i,)) for i in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(120)
        assert not any(t.is_alive() for t in threads)
    assert not errors, errors
    assert len(applied) == samples  # one successful step per sample, no more
    u = s.trace.col("elbow", "u")[::2]  # the command of each sample (2 physics steps a sample)
    assert sorted(u) == sorted(applied)  # every successful step's command was applied, once
