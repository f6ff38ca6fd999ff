"""Batched worlds (hydrosim.core.batch), the compiled-model cache (hydrosim.core.model_cache) and MuJoCo's timer
callback switched off in the loop (hydrosim.core.timer): every world's trace is bit-identical to its single run,
a cached model runs like a freshly compiled one, the timer is off in the loop, back after, and changes no bit."""

from __future__ import annotations

import os
import signal

import numpy as np
import pytest
from tests_support import ConstantTorque, NoGains, RaisingController

import hydrosim
from controllers.base import Controller
from hydrosim.core import model_cache, timer
from hydrosim.core.batch import Batch
from hydrosim.core.simulation import Simulation

UNIT = {"name": "unit", "duration": 0.6, "physics_dt": 1e-3, "seed": 3,
        "plant": {"model": "mass_damper", "J": 2.0, "B": 0.5},
        "joints": {"link": {"controller": "smc", "gains": {"J": 2.0, "B": 0.5, "c": 10.0, "K": 5.0, "eps_c": 0.5},
                            "reference": {"kind": "sine", "amplitude": 0.3, "omega": 4.0},
                            "sensor": {"noise_sd": 1e-4}}}}


def assert_same_trace(a, b, what=""):
    assert (a.status, a.message) == (b.status, b.message), what
    np.testing.assert_array_equal(a.t, b.t, err_msg=what)
    np.testing.assert_array_equal(a.body_pos, b.body_pos, err_msg=what)
    np.testing.assert_array_equal(a.body_quat, b.body_quat, err_msg=what)
    assert list(a.columns) == list(b.columns), what
    for name, values in a.columns.items():
        np.testing.assert_array_equal(values, b.columns[name], err_msg=f"{what}: {name}")
    assert a.events == b.events, what


def elbow_worlds():
    """Hydraulic-elbow worlds that differ in what a sweep varies: gains, seed, valve and plant parameters,
    faults (one of them writes the model: a payload), initial state, the duration."""
    sc = hydrosim.load("elbow_hydraulic_sine", {"duration": 0.4, "joints.elbow.sensor": {"noise_sd": 1e-4}})
    return [sc,
            sc.replace({"seed": 11}),
            sc.replace({"joints.elbow.gains.lam": 25.0}),
            sc.replace({"joints.elbow.actuator": {"kind": "servo_valve", "supply_pressure": 180e5}}),
            sc.replace({"joints.elbow.faults": [{"kind": "payload", "start": 0.1, "value": 40.0}]}),
            sc.replace({"joints.elbow.faults": [{"kind": "sensor_dropout", "start": 0.05, "value": 0.3}]}),
            sc.replace({"joints.elbow.initial.q": 0.2, "duration": 0.3}),
            sc.replace({"plant.gravity": False})]


def test_every_world_of_a_batch_is_bit_identical_to_its_single_run():
    worlds = elbow_worlds() + [hydrosim.from_dict(UNIT), hydrosim.from_dict({**UNIT, "seed": 4})]
    singles = [Simulation(sc).run() for sc in worlds]
    batch = Batch(worlds, threads=2)
    traces = batch.run()
    assert len(traces) == len(worlds)
    for i, (tr, ref) in enumerate(zip(traces, singles, strict=True)):
        assert tr.status == "complete", tr.message
        assert_same_trace(tr, ref, f"world {i}")
    # the variations did change the runs (else the test would prove nothing)
    q = [tr.col("elbow", "q") for tr in traces[:6]]
    assert all(not np.array_equal(q[0], other) for other in q[1:])
    # worlds whose faults leave the model alone share one model; the payload world has its own
    models = [s.model for s in batch.simulations[:8]]
    assert models[0] is models[1] is models[2] is models[3] is models[5]
    assert models[4] is not models[0]
    assert batch.simulations[0].data is not batch.simulations[1].data
    # one thread gives the same traces
    for tr, ref in zip(Batch(worlds[:3] + worlds[-2:], threads=1).run(), singles[:3] + singles[-2:], strict=True):
        assert_same_trace(tr, ref)


def test_a_batch_runs_python_controllers_and_reports_a_failure_per_world():
    sc = hydrosim.load("elbow_step", {"duration": 0.3})
    ref = Simulation(sc, {"elbow": ConstantTorque(2000.0)}).run()
    single_bad = Simulation(sc, {"elbow": RaisingController(at=0.1)}).run()
    assert single_bad.status == "failed" and 0 < len(single_bad.t) < len(ref.t)
    traces = Batch([sc, sc, sc], [{"elbow": ConstantTorque(2000.0)}, {"elbow": RaisingController(at=0.1)}, None],
                   threads=2).run()
    assert_same_trace(traces[0], ref)
    assert_same_trace(traces[1], single_bad)
    assert_same_trace(traces[2], Simulation(sc).run())


def test_batch_arguments_are_checked():
    sc = hydrosim.from_dict(UNIT)
    with pytest.raises(ValueError, match="at least one"):
        Batch([])
    with pytest.raises(TypeError, match=r"scenarios\[1\]"):
        Batch([sc, "unit"])
    with pytest.raises(ValueError, match="one entry per world"):
        Batch([sc, sc], [None])
    with pytest.raises(ValueError, match="threads"):
        Batch([sc], threads=0)


def test_a_repeated_simulation_copies_the_cached_model_and_runs_like_a_fresh_compile():
    sc = hydrosim.load("elbow_hydraulic_sine", {"duration": 0.3})
    Simulation(sc)
    before = dict(model_cache.stats)
    a, b = Simulation(sc), Simulation(sc.replace({"seed": 5, "joints.elbow.gains.lam": 22.0}))
    assert model_cache.stats["compiled"] == before["compiled"]  # a copy, not a compile
    assert model_cache.stats["copied"] == before["copied"] + 2
    assert a.model is not b.model
    fresh = Simulation(sc, model=model_cache.compile_model(sc))
    assert_same_trace(a.run(), fresh.run())
    # a fault that writes the model changes its run's copy only
    payload = sc.replace({"joints.elbow.faults": [{"kind": "payload", "start": 0.0, "value": 50.0}]})
    sim = Simulation(payload)
    sim.run()
    assert Simulation(sc).model.body_mass[sim.model.body("link3").id] != sim.model.body_mass[sim.model.body("link3").id]
    assert_same_trace(Simulation(sc).run(), fresh.run())


def test_the_model_files_hash_sees_every_change_of_the_folder(tmp_path, monkeypatch):
    """The model key's hash of the MJCF files is kept per process (the folder listed again only when its stat
    changes): an edit, a new file and a removed one each change it; a non-MJCF file and an unchanged folder do
    not; a folder changed just now is listed every call (its stamp may lag a change in the same clock tick)."""
    import hashlib

    def by_content():  # the hash computed from scratch, as the folder is now
        h = hashlib.sha256()
        for p in sorted(tmp_path.glob("*.xml")):
            h.update(p.name.encode())
            h.update(hashlib.sha256(p.read_bytes()).hexdigest().encode())
        return h.hexdigest()

    def settle():  # the folder's and files' stamps 10 s in the past (as a model folder not touched lately)
        for p in [*tmp_path.iterdir(), tmp_path]:
            st = p.stat()
            os.utime(p, ns=(st.st_atime_ns, st.st_mtime_ns - 10_000_000_000))

    xml = tmp_path / "scene.xml"
    xml.write_text("<mujoco/>")
    (tmp_path / "arm.xml").write_text("<mujoco><worldbody/></mujoco>")
    settle()
    first = model_cache._files_hash(xml)
    assert first == by_content() == model_cache._files_hash(xml)
    seen = {first}
    for change in (lambda: (tmp_path / "arm.xml").write_text("<mujoco><worldbody><body/></worldbody></mujoco>"),
                   lambda: (tmp_path / "extra.xml").write_text("<mujoco/>"),
                   lambda: (tmp_path / "arm.xml").unlink()):
        change()
        now = model_cache._files_hash(xml)  # the folder changed just now: listed again
        assert now == by_content() and now not in seen
        settle()
        assert model_cache._files_hash(xml) == now == model_cache._files_hash(xml)  # settled: kept
        seen.add(now)
    (tmp_path / "notes.txt").write_text("not a model")
    settle()
    assert model_cache._files_hash(xml) == by_content()
    scans = []
    real = os.scandir
    monkeypatch.setattr(model_cache.os, "scandir", lambda *a: scans.append(a) or real(*a))
    model_cache._files_hash(xml)
    assert scans == []  # an unchanged, settled folder is not listed again


def test_the_model_key_is_what_determines_the_model():
    sc = hydrosim.load("elbow_hydraulic_sine")
    key = model_cache.model_key(sc)
    assert model_cache.model_key(sc.replace({"seed": 9, "joints.elbow.gains.lam": 21.0})) == key
    assert model_cache.model_key(sc.replace({"joints.elbow.actuator": {"kind": "servo_valve",
                                                                       "supply_pressure": 150e5}})) == key
    assert model_cache.model_key(sc.replace({"physics_dt": 5e-4})) != key
    assert model_cache.model_key(sc.replace({"integrator": "rk4"})) != key
    assert model_cache.model_key(sc.replace({"plant.gravity": False})) != key
    assert model_cache.model_key(sc.replace({"joints.elbow.actuator": {"kind": "torque"}})) != key
    # and what the key leaves out does not change the model: the valve's parameters are the pipeline's
    m1 = model_cache.compile_model(sc)
    m2 = model_cache.compile_model(sc.replace({"joints.elbow.actuator": {"kind": "servo_valve",
                                                                         "supply_pressure": 150e5}}))
    for name in ("actuator_gainprm", "actuator_biasprm", "tendon_range", "body_mass", "opt.timestep"):
        obj1, obj2 = (m1, m2) if "." not in name else (m1.opt, m2.opt)
        attr = name.split(".")[-1]
        np.testing.assert_array_equal(getattr(obj1, attr), getattr(obj2, attr))


class _TimerProbe(Controller):
    """Holds 0 N m and notes MuJoCo's timer callback at each of its samples (inside the loop)."""

    name = "timer_probe"
    signal_names = ()

    def __init__(self):
        super().__init__()
        self.seen = set()

    def reset(self, t0, y0, y_dot0=0.0):
        pass

    def update(self, t, y, xd, xd_dot, xd_ddot, y_dot=0.0):
        self.seen.add(timer.timer_callback())
        return 0.0


def test_the_timer_callback_is_off_in_the_loop_restored_after_and_changes_no_bit(monkeypatch):
    installed = timer.timer_callback()
    if installed is None:
        pytest.skip("these MuJoCo bindings install no mjcb_time")
    sc = hydrosim.load("elbow_hydraulic_sine", {"duration": 0.3})
    probe = _TimerProbe()
    Simulation(sc, {"base": probe}).run()
    assert probe.seen == {None}
    assert timer.timer_callback() == installed
    off = Simulation(sc).run()
    monkeypatch.setenv(timer.KEEP_ENV, "1")
    probe = _TimerProbe()
    Simulation(sc, {"base": probe}).run()
    assert probe.seen == {installed}
    assert_same_trace(Simulation(sc).run(), off)
    monkeypatch.delenv(timer.KEEP_ENV)
    # nested and concurrent uses restore it once, at the last exit
    with timer.timer_off():
        with timer.timer_off():
            assert timer.timer_callback() is None
        assert timer.timer_callback() is None
    assert timer.timer_callback() == installed


class _SignalAt(Controller):
    """0 N m; sends this process SIGINT once, at its first sample at or after ``at`` s (a Ctrl-C mid-batch)."""

    name = "signal_at"
    signal_names = ()

    def __init__(self, at):
        super().__init__()
        self.at, self.sent = at, False

    def reset(self, t0, y0, y_dot0=0.0):
        pass

    def update(self, t, y, xd, xd_dot, xd_ddot, y_dot=0.0):
        if t >= self.at and not self.sent:
            self.sent = True
            os.kill(os.getpid(), signal.SIGINT)
        return 0.0


def test_ctrl_c_stops_every_world_of_a_batch_and_keeps_their_rows(python_sigint):
    long = hydrosim.from_dict({**UNIT, "duration": 30.0})
    worlds = [long.replace({"duration": 0.2})] + [long.replace({"seed": i}) for i in range(1, 6)]
    batch = Batch(worlds, [{"link": _SignalAt(0.05)}] + [None] * 5, threads=2)
    traces = batch.run()
    assert isinstance(batch.interrupt, KeyboardInterrupt)
    # the signalling world ran to its end (a world with a Python law reports progress only every 5,000 rows); its
    # trace is kept even when the signal lands in the caller between a world's submit and its bookkeeping
    assert traces[0].status == "complete" and len(traces[0].t) == 200, (traces[0].message, [len(t.t) for t in traces])
    full = round(30.0 / 1e-3)
    assert all(t.status == "partial" and len(t.t) < full for t in traces[1:])
    assert len(traces[-1].t) == 0  # not started: not run
    for tr, sc in zip(traces[1:], worlds[1:], strict=True):
        n = len(tr.t)
        assert n % 5000 == 0  # a running world stops between segments of rows (how many ran is the machine's)
        if n:  # the rows kept are the single run's, exactly
            np.testing.assert_array_equal(tr.col("link", "u"), Simulation(sc).run().col("link", "u")[:n])


def test_the_step_api_over_worlds_gives_each_world_its_own_sessions_trace():
    sc = hydrosim.load("elbow_hydraulic_sine", {"duration": 0.2})

    def policy(o):
        j = o.joints["elbow"]
        return {"elbow": 4e4 * (j.ref - j.y)}

    alone = []
    for seed in (0, 1, 2):
        with hydrosim.open(sc, ["elbow"]) as s:
            o = s.reset(seed=seed)
            while not o.done:
                o = s.step(policy(o))
        alone.append(s.trace)
    with hydrosim.open(sc, ["elbow"], worlds=3) as b:
        obs = b.reset(seed=[0, 1, 2])
        with pytest.raises(ValueError, match="one entry per world"):
            b.step([policy(obs[0])])
        t_before = [o.t for o in obs]
        with pytest.raises(ValueError, match="finite"):
            b.step([policy(obs[0]), {"elbow": float("nan")}, policy(obs[2])])
        after = [o.t for o in b.step([policy(o) for o in obs])]
        assert after == pytest.approx([t + 1e-3 for t in t_before], abs=1e-12)  # the bad call stepped no world
        b.reset(seed=1, world=1)
        b.reset(world=0, seed=0)
        b.reset(world=2, seed=2)
        obs = [b.reset(world=i, seed=i) for i in range(3)]
        while not all(o.done for o in obs):
            obs = b.step([policy(o) if not o.done else {} for o in obs])
        traces = b.close()
    for tr, ref in zip(traces, alone, strict=True):
        assert_same_trace(tr, ref)
    with pytest.raises(ValueError, match="worlds"):
        hydrosim.open(sc, ["elbow"], worlds=0)


def _array_worlds():
    """Four hydraulic-elbow worlds for the array form: seeds, gains, a world with fault windows (edges stop the
    compiled boundary) and a shorter one (it ends first, the others go on)."""
    sc = hydrosim.load("elbow_hydraulic_sine", {"duration": 0.25})
    return [sc.replace({"seed": 0}), sc.replace({"seed": 1, "joints.elbow.gains.lam": 22.0}),
            sc.replace({"seed": 2, "joints.elbow.faults": [
                {"kind": "payload", "start": 0.05, "end": 0.15, "value": 30.0},
                {"kind": "sensor_bias", "start": 0.02, "end": 0.2, "value": 0.01}]}),
            sc.replace({"seed": 3, "duration": 0.1})]


@pytest.mark.parametrize("k, threads", [(1, 1), (9, 1), (1, 2), (9, 3)])
def test_the_array_form_steps_every_world_in_one_call_as_its_lone_session(k, threads):
    # threads > 1: the worlds' shares (here 2+2, and 1+2+1) stepped at once on helper threads give each world
    # exactly its lone session's run, fault edges, a skipped world and an early end included
    worlds = _array_worlds()

    def gain(ref, y):
        return 4e4 * (ref - y)

    alone, rows_alone = [], []  # rows: each world's applied row after each of its calls (-1: none yet)
    for i, sc in enumerate(worlds):  # world 1 stays where it is every third call (skip)
        with hydrosim.open(sc, ["elbow"]) as s:
            o, call, rows = s.reset(), 0, [-1]
            while not o.done:
                if not (i == 1 and call % 3 == 0):
                    j = o.joints["elbow"]
                    o = s.step({"elbow": gain(j.ref, j.y)}, k=k)
                    rows.append(s.applied_row)
                call += 1
        alone.append(s.trace)
        rows_alone.append(rows)
    rows_batch = [[] for _ in worlds]
    with hydrosim.open(worlds, ["elbow"], threads=threads) as b:
        b.reset()
        obs, call = b.arrays(), 0
        assert b.threads == threads and obs.applied.dtype == np.int64 and obs.applied.shape == (4,)
        for i in range(4):
            rows_batch[i].append(int(obs.applied[i]))
        while not obs.done.all():
            before = b.observations()  # the per-world objects say what the arrays say
            for i, o in enumerate(before):
                assert o.done == obs.done[i]
                if not o.done:
                    assert o.t == obs.t[i]
                    assert tuple(obs.obs[i, 0]) == tuple(getattr(o.joints["elbow"], f) for f in
                                                         ("y", "y_dot", "ref", "ref_d", "ref_dd"))
            skip = np.array([False, call % 3 == 0, False, False])
            went = ~(skip | obs.done)
            obs = b.step(gain(obs.obs[:, :, 2], obs.obs[:, :, 0]), k=k, skip=skip, arrays=True)
            for i in np.flatnonzero(went):  # the row each world applied its commands at, as its lone session's
                rows_batch[i].append(int(obs.applied[i]))
            call += 1
        assert rows_batch == rows_alone
        assert list(obs.status) == ["complete"] * 4
        models = [s.run.sim.model for s in b.sessions]
        # one compiled model read by the worlds of its key; the payload fault's world writes its own copy
        assert models[0] is models[1] is models[3] and models[2] is not models[0]
        traces = b.close()
    for i, (tr, ref) in enumerate(zip(traces, alone, strict=True)):
        assert_same_trace(tr, ref, f"world {i}")


def test_threads_are_checked_and_their_helpers_end_with_the_batch():
    import threading

    sc = hydrosim.load("elbow_hydraulic_sine", {"duration": 0.02})
    for bad in (0, -1, 1.5, True, "2"):
        with pytest.raises(ValueError, match="threads: expected a whole number >= 1"):
            hydrosim.open(sc, ["elbow"], worlds=2, threads=bad)
    with pytest.raises(ValueError, match="threads: only a batch of worlds"):
        hydrosim.open(sc, ["elbow"], threads=2)
    before = threading.active_count()
    b = hydrosim.open(sc, ["elbow"], worlds=3, threads=8)
    assert b.threads == 3  # at most one thread per world
    b.reset()
    b.step(np.zeros((3, 1)), arrays=True)
    helpers = [t for t in threading.enumerate() if t.name.startswith("hydrosim-worlds-")]
    assert len(helpers) == 2 and threading.active_count() == before + 2
    b.close()
    for t in helpers:
        t.join(timeout=10)
        assert not t.is_alive()


def test_a_helper_raises_an_interrupt_only_once_its_call_has_finished(python_sigint):
    # a Ctrl-C reaching the caller while a helper thread steps its share of the worlds: join() waits for the
    # share to finish (no world left half-stepped), then raises it; the helper's own errors reach the caller
    import threading

    from hydrosim.core.threads import Helper

    main, finished = threading.main_thread().ident, []
    helper = Helper("hydrosim-test-helper")
    helper.start(lambda: (signal.pthread_kill(main, signal.SIGINT), finished.append(True)))
    with pytest.raises(KeyboardInterrupt):
        try:
            helper.join()
        except KeyboardInterrupt:
            assert finished == [True]
            raise

    def fails():
        raise RuntimeError("in the helper")

    helper.start(fails)
    with pytest.raises(RuntimeError, match="in the helper"):
        helper.join()
    helper.close()


def test_commands_in_any_memory_order_give_the_same_worlds():
    """The array form calls the compiled boundary's typed entry (C arrays): commands in Fortran order, or a
    strided view, as a vector env's column reordering makes them, must step the worlds exactly as C arrays do."""
    sc = hydrosim.load("three_joint_demo", {"duration": 0.05})
    external = ["base", "shoulder", "elbow"]
    traces = []
    for form in (np.ascontiguousarray, np.asfortranarray, lambda a: np.repeat(a, 2, axis=1)[:, ::2]):
        with hydrosim.open([sc.replace({"seed": s}) for s in range(3)], external) as b:
            b.reset()
            obs, step = b.arrays(), 0
            while not obs.done.all():
                u = np.outer([1.0, -2.0, 3.0], [300.0, -200.0, 100.0]) * np.sin(0.1 * step) + 1e3 * obs.obs[:, :, 2]
                commands = form(u)
                obs, step = b.step(commands, arrays=True), step + 1
            traces.append(b.close())
    assert not np.asfortranarray(np.ones((3, 3)))[:, None, :].flags.c_contiguous  # the case is what it says
    for other in traces[1:]:
        for a, ref in zip(other, traces[0], strict=True):
            assert_same_trace(a, ref)


def test_the_array_steps_observation_equals_the_dataclass_made_the_ordinary_way():
    import dataclasses

    from hydrosim.observations import BatchObservation

    with hydrosim.open(_array_worlds()[:2], ["elbow"]) as b:
        b.reset()
        got = b.step(np.zeros((2, 1)), arrays=True)
    fields = {f.name: getattr(got, f.name) for f in dataclasses.fields(BatchObservation)}
    again = BatchObservation(**fields)
    assert type(got) is BatchObservation and dataclasses.asdict(got).keys() == dataclasses.asdict(again).keys()
    for name, value in fields.items():
        np.testing.assert_array_equal(getattr(again, name), value)
    with pytest.raises(dataclasses.FrozenInstanceError):
        got.t = None


def test_spool_commands_over_worlds_in_one_call_are_each_lone_sessions():
    """The one-sample array call checks and converts every world's spool commands in one compiled pass
    (stepping.prepare): each world's trace is its lone session's, stepped with a mapping of floats."""
    worlds = _array_worlds()

    def spool(ref, y):
        return np.clip(40.0 * (ref - y), -1.0, 1.0)

    alone = []
    for sc in worlds:
        with hydrosim.open(sc, ["elbow"], command="spool") as s:
            o = s.reset()
            while not o.done:
                j = o.joints["elbow"]
                o = s.step({"elbow": float(spool(j.ref, j.y))})
        alone.append(s.trace)
    with hydrosim.open(worlds, ["elbow"], command="spool") as b:
        b.reset()
        obs = b.arrays()
        while not obs.done.all():
            obs = b.step(spool(obs.obs[:, :, 2], obs.obs[:, :, 0]), arrays=True)
        traces = b.close()
    for i, (tr, ref) in enumerate(zip(traces, alone, strict=True)):
        assert_same_trace(tr, ref, f"world {i}")


def test_the_array_form_checks_every_world_before_it_steps_any():
    worlds = _array_worlds()[:3]
    with hydrosim.open(worlds, ["elbow"], command="spool") as b:
        b.reset()
        t0 = b.arrays().t.copy()
        for bad, kw, err, says in (
                (np.zeros((2, 1)), {}, ValueError, r"commands: expected shape \(3, 1\) or \(3, k, 1\)"),
                (np.array([[0.1], [np.nan], [0.0]]), {}, ValueError, "world 1: elbow: expected a finite spool command"),
                (np.array([[0.1], [0.0], [2.0]]), {}, ValueError,
                 r"world 2: elbow: expected a spool command in \[-1, 1\]"),
                (np.zeros((3, 2, 1)), {"k": 3}, ValueError, r"expected 3 samples \(k\) on axis 1, got 2"),
                (np.zeros((3, 1)), {"k": 0}, ValueError, "k: expected a whole number of samples >= 1"),
                (np.zeros((3, 1)), {"skip": [True]}, ValueError, "skip: expected 3 booleans"),
                (np.zeros((3, 1), dtype=object), {}, TypeError, "commands: expected an array of numbers")):
            with pytest.raises(err, match=says):
                b.step(bad, **kw)
        np.testing.assert_array_equal(b.arrays().t, t0)  # no world moved
        # a bad value in a skipped world is not looked at; the others move one sample
        after = b.step(np.array([[0.1], [np.nan], [0.0]]), skip=np.array([False, True, False]), arrays=True)
        np.testing.assert_allclose(after.t - t0, [1e-3, 0.0, 1e-3], rtol=0, atol=1e-12)


def test_a_linear_policy_over_worlds_equals_each_lone_sessions_policy():
    worlds = _array_worlds()
    gains = np.array([[[-g, -300.0, g, 300.0, 0.0]] for g in (3e4, 4e4, 5e4, 4e4)])
    alone = []
    for sc, g in zip(worlds, gains, strict=True):
        with hydrosim.open(sc, ["elbow"]) as s:
            o = s.reset()
            while not o.done:
                o = s.step_policy(g, k=20)
        alone.append(s.trace)
    with hydrosim.open(worlds, ["elbow"]) as b:
        b.reset()
        obs = b.arrays()
        while not obs.done.all():
            obs = b.step_policy(gains, k=20, arrays=True)
        with pytest.raises(ValueError, match="one for all worlds or one per world"):
            b.step_policy(gains[:2], k=1)
        traces = b.close()
    for i, (tr, ref) in enumerate(zip(traces, alone, strict=True)):
        assert_same_trace(tr, ref, f"world {i}")


class ZeroLaw(Controller):
    """A Python law (not compiled: the pipeline calls it from Python at its samples), 0 N m."""

    name = "zero_law"
    Gains = NoGains

    def __init__(self, gains=None, dt=0.0):
        super().__init__()

    def reset(self, t0, y0, y_dot0=0.0):
        pass

    def update(self, t, y, xd, xd_dot, xd_ddot, y_dot=0.0):
        return 0.0


def test_a_world_with_a_python_law_gives_fresh_arrays_every_step():
    """A world whose other joint runs a Python law is stepped by its Session (Python runs at its samples), not
    by the compiled boundary: its arrays must still be its current observation after every call (not the one
    of an earlier arrays() call), and its applied row its Session's."""
    base = hydrosim.load("three_joint_demo", {"duration": 0.03})
    slow = hydrosim.load("three_joint_demo", {"duration": 0.03, "joints.shoulder.controller":
                                              "test_batch:ZeroLaw", "joints.shoulder.gains": {}},
                         allow_code=True)
    with hydrosim.open([slow, base], ["elbow"]) as b:
        b.reset()
        obs, step = b.arrays(), 0
        while not obs.done.all():
            u = np.array([[200.0 * np.sin(0.3 * step)], [-100.0]])
            obs, step = b.step(u, arrays=True), step + 1
            for i, o in enumerate(b.observations()):
                assert obs.done[i] == o.done
                if not o.done:
                    assert obs.t[i] == o.t and obs.applied[i] == b.sessions[i].applied_row
                    assert tuple(obs.obs[i, 0]) == tuple(getattr(o.joints["elbow"], f) for f in
                                                         ("y", "y_dot", "ref", "ref_d", "ref_dd"))
        assert step >= 20 and b.sessions[0].run.prog.python_joints and not b.sessions[1].run.prog.python_joints
