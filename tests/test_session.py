"""The step API (hydrosim.session): driven with a bundled law's commands, a run is bit-identical to the
scenario run with that law; bad commands are clear errors and leave the session usable; close writes the
run directory as `hydrosim run` does."""

from __future__ import annotations

import json
import math

import mujoco
import numpy as np
import pytest
from tests_support import ROOT

import hydrosim
from controllers.base import Controller
from controllers.smc import SMCSPO
from hydrosim.core import timer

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


# -- the thin boundary: k samples per call, commands as arrays (hydrosim.core.stepping) -----------------------------
class _Schedule(Controller):
    """A Python law (run by Run.advance one sample at a time, not by the compiled boundary): at sample s it
    returns ``law(s, y, ref)`` recomputed every ``k``-th sample and held in between."""

    name = "schedule"
    signal_names = ()

    def __init__(self, law, k, dt):
        super().__init__()
        self.law, self.k, self.dt, self.s, self.u = law, k, dt, 0, 0.0

    def reset(self, t0, y0, y_dot0=0.0):
        self.s, self.u = 0, 0.0

    def update(self, t, y, xd, xd_dot, xd_ddot, y_dot=0.0):
        if self.s % self.k == 0:
            self.u = self.law(self.s, y, xd)
        self.s += 1
        return self.u


def _faulty_elbow(duration=0.4):
    """The hydraulic elbow with fault windows (their edges stop the compiled boundary: Python switches them)."""
    return hydrosim.load(HYDRAULIC, {"duration": duration, "joints.elbow.faults": [
        {"kind": "payload", "start": 0.1, "end": 0.25, "value": 30.0},
        {"kind": "sensor_bias", "start": 0.05, "end": 0.3, "value": 0.01}]})


def _same_columns(session_trace, reference):
    assert session_trace.status == reference.status
    np.testing.assert_array_equal(session_trace.t, reference.t)
    for name, values in session_trace.columns.items():
        np.testing.assert_array_equal(values, reference.columns[name], err_msg=name)
    np.testing.assert_array_equal(session_trace.body_pos, reference.body_pos)


@pytest.mark.parametrize("k", [1, 7, 1000])
def test_k_held_samples_per_call_are_bit_identical_to_a_law_holding_its_command(k):
    sc = _faulty_elbow()
    dt = sc.joint("elbow").control_dt

    def law(s, y, ref):
        return 4e4 * (ref - y)

    reference = hydrosim.Simulation(sc, {"elbow": _Schedule(law, k, dt)}).run()
    calls = 0
    with hydrosim.open(sc, external=["elbow"]) as s:
        obs = s.reset()
        while not obs.done:
            o = obs.joints["elbow"]
            obs = s.step(np.array([law(0, o.y, o.ref)]), k=k)
            calls += 1
    _same_columns(s.trace, reference)
    assert calls == -(-round(sc.duration / dt) // k)  # k samples per call, the last call cut at the end


def test_the_thin_one_sample_path_is_bit_identical_and_observes_what_the_run_holds():
    """``step(u)`` with a float64 array of (joints,) and no k runs the thin path (typed entry, no dispatch):
    across fault edges its trace is the Python law's, and every Observation it builds equals the one the
    run's own measurement gives (``observe()``), field for field."""
    sc = _faulty_elbow(0.35)
    dt = sc.joint("elbow").control_dt

    def law(s, y, ref):
        return 4e4 * (ref - y)

    reference = hydrosim.Simulation(sc, {"elbow": _Schedule(law, 1, dt)}).run()
    steps = 0
    with hydrosim.open(sc, external=["elbow"]) as s:
        obs = s.reset()
        while not obs.done:
            o = obs.joints["elbow"]
            obs = s.step(np.array([law(0, o.y, o.ref)]))
            steps += 1
            if not obs.done:
                assert obs == s.observe() and type(obs.joints["elbow"]) is hydrosim.observations.JointObservation
                assert s.applied_row == steps - 1
    _same_columns(s.trace, reference)
    assert steps == round(sc.duration / dt)


def test_bad_arrays_on_the_thin_path_raise_as_always_and_change_nothing():
    sc = _smcspo_scenario(0.05)
    with hydrosim.open(sc, external=["elbow"], command="spool") as s:
        obs = s.reset()
        for bad, says in ((np.array([math.nan]), "elbow: expected a finite spool command, got nan"),
                          (np.array([-math.inf]), "elbow: expected a finite spool command, got -inf"),
                          (np.array([1.0000001]), r"elbow: expected a spool command in \[-1, 1\]")):
            with pytest.raises(ValueError, match=says):
                s.step(bad)
        assert s.run.k == 0 and s.signals() == {}
        after = s.step(np.array([1.0]))  # the range's end is a valid command
        assert after.t == pytest.approx(obs.t + sc.joint("elbow").control_dt)


def test_a_command_array_that_is_not_contiguous_steps_as_its_copy_does():
    """The thin path's compiled call reads a C-contiguous array; a strided view (here a column of a (2, 2)
    array: its second element sits two places on) takes the ordinary path and commands the same as its copy."""
    sc = hydrosim.load("three_joint_demo", {"duration": 0.1})
    traces = []
    for contiguous in (True, False):
        with hydrosim.open(sc, external=["shoulder", "elbow"]) as s:
            obs = s.reset()
            assert s.run.holdable  # no Python law: a contiguous float64 array of (joints,) takes the thin path
            while not obs.done:
                m = np.array([[150.0 + obs.t, -7.0], [40.0 * obs.t - 3.0, 11.0]])  # rows: the joints' commands
                u = m[:, 0]
                assert u.flags.c_contiguous is False
                obs = s.step(u.copy() if contiguous else u)
        traces.append(s.trace)
    _same_columns(traces[1], traces[0])
    for name, commands in (("shoulder", (150.0, 150.1)), ("elbow", (-3.0, 1.0))):  # the first column's values
        u = traces[0].columns[f"{name}/u"]
        assert commands[0] <= u.min() and u.max() <= commands[1]


def test_the_thin_path_runs_with_mujocos_timer_off_and_puts_it_back(monkeypatch):
    """MuJoCo's stage timers add up only while its timer callback is installed: through thin steps the
    session's MjData.timer gains no duration, the callback is back after every step, and with
    $HYDROSIM_MUJOCO_TIMER set (read at the run's first step) it stays on."""
    installed = timer.timer_callback()
    if installed is None:
        pytest.skip("these MuJoCo bindings install no mjcb_time")
    sc = _smcspo_scenario(0.05)
    for keep in (False, True):
        if keep:
            monkeypatch.setenv(timer.KEEP_ENV, "1")
        with hydrosim.open(sc, external=["elbow"]) as s:
            s.reset()
            step_timer = s.simulation.data.timer[mujoco.mjtTimer.mjTIMER_STEP]
            before = float(step_timer.duration)
            for _ in range(10):
                s.step(np.zeros(1))
                assert timer.timer_callback() == installed
            assert (float(step_timer.duration) > before) is keep


def test_an_array_of_k_commands_gives_row_s_at_the_s_th_sample_and_a_mapping_can_be_held():
    sc = _faulty_elbow(0.2)
    dt = sc.joint("elbow").control_dt
    n = round(sc.duration / dt)
    u = 2e3 * np.sin(np.arange(n) * 0.05)
    reference = hydrosim.Simulation(sc, {"elbow": _Schedule(lambda s, y, ref: float(u[s]), 1, dt)}).run()
    with hydrosim.open(sc, external=["elbow"]) as s:
        s.reset()
        for i in range(0, n, 30):
            obs = s.step(u[i: i + 30, None])  # (k, joints): k from the rows
    assert obs.done
    _same_columns(s.trace, reference)
    held = hydrosim.Simulation(sc, {"elbow": _Schedule(lambda s, y, ref: 150.0, 1, dt)}).run()
    with hydrosim.open(sc, external=["elbow"]) as s:
        s.reset()
        while not s.step({"elbow": 150.0}, k=50).done:
            pass
    _same_columns(s.trace, held)


def test_spool_commands_as_an_array_equal_them_as_a_mapping():
    sc = _smcspo_scenario(0.1)
    traces = []
    for form in (lambda x: {"elbow": x}, lambda x: np.array([x])):
        with hydrosim.open(sc, external=["elbow"], command="spool") as s:
            obs = s.reset()
            while not obs.done:
                o = obs.joints["elbow"]
                obs = s.step(form(float(np.clip(3.0 * (o.ref - o.y), -1, 1))))
        traces.append(s.trace)
    _same_columns(*traces)


def test_bad_k_and_bad_arrays_are_clear_errors_and_change_nothing():
    sc = _smcspo_scenario(0.05)
    with hydrosim.open(sc, external=["elbow"], command="spool") as s:
        obs = s.reset()
        for bad, k, err, says in (
                (np.array([0.1]), 0, ValueError, "k: expected a whole number of samples >= 1, got 0"),
                (np.array([0.1]), True, ValueError, "k: expected a whole number"),
                (np.array([0.1]), 2.0, ValueError, "k: expected a whole number"),
                (np.array([[0.1], [0.2]]), 3, ValueError, r"commands: expected 3 rows \(k\), got 2"),
                (np.array([math.inf]), None, ValueError, "elbow: expected a finite spool command, got inf"),
                (np.array([[0.1], [math.nan]]), None, ValueError, "elbow: expected a finite spool command, got nan"),
                (np.array([1.5]), None, ValueError, r"elbow: expected a spool command in \[-1, 1\]"),
                (np.array(["a"]), None, TypeError, "commands: expected an array of numbers"),
                ({"elbow": 0.1, "wrist": 0.0}, 2, KeyError, "not external joints: wrist")):
            with pytest.raises(err, match=says):
                s.step(bad, k=k)
        assert s.run.k == 0 and s.signals() == {}  # nothing was applied
        after = s.step(np.array([0.1]), k=3)
        assert after.t == pytest.approx(obs.t + 3 * sc.joint("elbow").control_dt)


def test_a_linear_policy_run_in_the_compiled_loop_equals_the_same_law_in_python():
    sc = _faulty_elbow(0.3)
    dt = sc.joint("elbow").control_dt
    gain = np.array([[-4e4, -300.0, 4e4, 300.0, 0.0]])  # u = 40 + 4e4 (ref - y) + 300 (ref_d - y_dot), N m
    offset = np.array([40.0])

    class Linear(_Schedule):
        def update(self, t, y, xd, xd_dot, xd_ddot, y_dot=0.0):
            u = offset[0]  # the compiled loop's order: offset, then z's five terms one after the other
            for g, z in zip(gain[0].tolist(), (y, y_dot, xd, xd_dot, xd_ddot), strict=True):
                u += g * z
            return u

    reference = hydrosim.Simulation(sc, {"elbow": Linear(None, 1, dt)}).run()
    with hydrosim.open(sc, external=["elbow"]) as s:
        s.reset()
        obs = s.step_policy(gain, k=25, offset=offset)
        assert obs.t == pytest.approx(25 * dt) and not obs.done
        while not obs.done:
            obs = s.step_policy(gain, k=100, offset=offset)
        with pytest.raises(RuntimeError, match="the run has ended"):
            s.step_policy(gain, k=1)
    _same_columns(s.trace, reference)
    with hydrosim.open(sc, external=["elbow"]) as s:
        s.reset()
        for bad, says in ((np.zeros((1, 4)), r"gain: expected shape \(1, 5\)"),
                          (np.full((1, 5), np.nan), "gain, offset: expected finite numbers")):
            with pytest.raises(ValueError, match=says):
                s.step_policy(bad, k=3)
        assert s.run.k == 0
    with hydrosim.open(sc, external=["elbow"], command="spool") as s:
        s.reset()
        with pytest.raises(ValueError, match="only with command='torque'"):
            s.step_policy(gain, k=3)
