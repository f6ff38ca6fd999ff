"""The simulation loop: no MuJoCo callback, sample instants, zero-order hold, determinism, failures."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
from tests_support import ELBOW_STEP

import hydrosim
from controllers.base import Controller
from controllers.pid import PID, PIDGains
from hydrosim.core.simulation import Simulation
from hydrosim.errors import InputError


def mass_damper(**over):
    doc = {
        "name": "md", "duration": 1.0, "physics_dt": 1e-3, "seed": 0,
        "plant": {"model": "mass_damper", "J": 2.0, "B": 3.0},
        "joints": {"link": {"controller": "hold", "control_dt": 1e-3}},
    }
    for key, value in over.items():
        node = doc
        parts = key.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value
    return hydrosim.from_dict(doc)


class Recorder(Controller):
    """Records every update call; returns a constant torque."""

    name = "recorder"
    signal_names = ("calls",)

    def __init__(self, u=0.0):
        super().__init__()
        self.u = u
        self.calls: list[tuple[float, float]] = []

    def reset(self, t0, y0, y_dot0=0.0):
        self.calls.clear()

    def update(self, t, y, xd, xd_dot, xd_ddot, y_dot=0.0):
        self.calls.append((t, y))
        self.publish(calls=float(len(self.calls)))
        return self.u


class Raises(Recorder):
    def update(self, t, y, xd, xd_dot, xd_ddot, y_dot=0.0):
        if t >= 0.25:
            raise ZeroDivisionError("boom")
        return 0.0


class ReturnsNaN(Recorder):
    def update(self, t, y, xd, xd_dot, xd_ddot, y_dot=0.0):
        return math.nan if t >= 0.1 else 0.0


def test_no_mujoco_callback_is_used_and_an_installed_one_is_refused():
    # the pipeline applies its commands between mj_step1 and mj_step2: MuJoCo's process-global control
    # callback stays free during a run, and a run refuses to start while someone else's is installed
    sc = hydrosim.load(ELBOW_STEP, {"duration": 0.05})
    seen = []

    class Spy(Recorder):
        def update(self, *a, **k):
            seen.append(mujoco.get_mjcb_control())
            return 0.0

    sim = Simulation(sc, {"elbow": Spy()})
    sim.run()
    assert len(seen) == round(0.05 / sc.joint("elbow").control_dt) and all(cb is None for cb in seen)
    mujoco.set_mjcb_control(lambda m, d: None)
    try:
        with pytest.raises(RuntimeError, match="control callback is installed"):
            sim.run()
    finally:
        mujoco.set_mjcb_control(None)


def test_a_controller_object_must_run_at_its_joints_control_period():
    sc = mass_damper(**{"joints.link.control_dt": 2e-3})
    with pytest.raises(InputError, match=r"controllers\.link\.dt: expected the joint's control_dt \(0.002 s\)"):
        Simulation(sc, {"link": PID(PIDGains(kp=1.0), 1e-3)})
    assert Simulation(sc, {"link": PID(PIDGains(kp=1.0), 2e-3)}).run().status == "complete"


@pytest.mark.parametrize("ctrl, status, cause", [(Raises(), "failed", "ZeroDivisionError"),
                                                 (ReturnsNaN(), "failed", "nan")])
def test_failing_controller_stops_run(ctrl, status, cause):
    trace = Simulation(mass_damper(), {"link": ctrl}).run()
    assert trace.status == status
    assert "link" in trace.message and cause in trace.message
    # stops at the failing sample: the rows before it are kept, none after
    t_fail = 0.25 if isinstance(ctrl, Raises) else 0.1
    assert trace.t[-1] < t_fail <= trace.t[-1] + 1.5e-3
    assert f"t = {t_fail:.6g} s" in trace.message


def test_diverging_state_is_reported(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warning to MUJOCO_LOG.TXT in the working directory
    # a huge torque on a 1 kg m^2 rotor: the state overflows, MuJoCo warns, the run stops as diverged
    trace = Simulation(mass_damper(**{"plant.J": 1.0, "plant.B": 0.0}), {"link": Recorder(u=1e300)}).run()
    assert trace.status == "diverged"
    assert "link" in trace.message
    assert len(trace) < 1000


@pytest.mark.parametrize("integrator", ["euler", "rk4", "implicitfast"])
def test_controller_updates_once_per_period_whatever_the_integrator(integrator):
    # control period 5 physics steps; RK4 calls the control callback 4 times per step
    sc = mass_damper(integrator=integrator, **{"joints.link.control_dt": 5e-3, "duration": 0.5})
    rec = Recorder(u=1.0)
    trace = Simulation(sc, {"link": rec}).run()
    times = np.array([c[0] for c in rec.calls])
    assert len(times) == 100
    np.testing.assert_allclose(times, np.arange(100) * 5e-3, atol=1e-12)
    # the position seen at each update is the state at the sample instant
    assert len(trace) == 100  # one row per base sample (here the only period)
    np.testing.assert_array_equal(np.array([c[1] for c in rec.calls]), trace.col("link", "q"))


def test_zero_order_hold_between_samples():
    # two joints at different periods: base every 4 steps, elbow every step; base's u is held
    sc = hydrosim.load(ELBOW_STEP, {"duration": 0.4, "joints.base.control_dt": 0.004,
                                    "joints.elbow.control_dt": 0.001})
    trace = hydrosim.run(sc)
    assert np.allclose(np.diff(trace.t), 1e-3)
    u = trace.col("base", "u").reshape(-1, 4)
    assert np.all(u == u[:, :1])
    y = trace.col("base", "y").reshape(-1, 4)
    assert np.all(y == y[:, :1])


def test_mass_damper_matches_analytic_response():
    # J th'' + B th' = u + D with u = 2 N m (torque actuator) and D = 1 N m (disturbance), from rest
    sc = mass_damper(**{"physics_dt": 1e-4, "joints.link.control_dt": 1e-4,
                        "joints.link.disturbance": {"kind": "constant", "value": 1.0}})
    trace = Simulation(sc, {"link": Recorder(u=2.0)}).run()
    J, B, F = 2.0, 3.0, 3.0
    t = trace.t
    w = F / B * (1 - np.exp(-B * t / J))
    th = F / B * (t - J / B * (1 - np.exp(-B * t / J)))
    np.testing.assert_allclose(trace.col("link", "qd"), w, atol=2e-4 * F / B)
    np.testing.assert_allclose(trace.col("link", "q"), th, atol=2e-4 * F / B)
    np.testing.assert_array_equal(trace.col("link", "applied"), 2.0)
    np.testing.assert_array_equal(trace.col("link", "disturbance"), 1.0)


def test_time_varying_disturbance_is_applied():
    # a free rotor (B = 0) under D = A sin(w t): th' = A/(J w) (1 - cos w t)
    sc = mass_damper(**{"plant.B": 0.0, "physics_dt": 1e-4, "joints.link.control_dt": 1e-4,
                        "joints.link.disturbance": {"kind": "sine", "amplitude": 4.0, "omega": 6.0}})
    trace = hydrosim.run(sc)
    expected = 4.0 / (2.0 * 6.0) * (1 - np.cos(6.0 * trace.t))
    np.testing.assert_allclose(trace.col("link", "qd"), expected, atol=2e-3 * expected.max())


def test_torque_limit_clips_applied_torque():
    sc = mass_damper(**{"joints.link.actuator": {"kind": "torque", "limit": 0.5}})
    trace = Simulation(sc, {"link": Recorder(u=2.0)}).run()
    np.testing.assert_array_equal(trace.col("link", "u"), 2.0)
    np.testing.assert_array_equal(trace.col("link", "applied"), 0.5)


def test_pid_elbow_step_settles():
    trace = hydrosim.run(hydrosim.load(ELBOW_STEP))
    e = trace.col("elbow", "error")
    t = trace.t
    assert trace.status == "complete"
    # inside the 2 % band (6 mrad) of the 0.3 rad step from t = 1.0 s to the end, and 1 mrad at the end
    assert np.max(np.abs(e[t >= 1.0])) < 0.02 * 0.3
    assert np.max(np.abs(e[t >= 2.5])) < 1e-3


def test_same_seed_gives_bit_identical_trace():
    over = {"duration": 0.5, "joints.elbow.sensor.noise_sd": 1e-3, "joints.elbow.sensor.quantization": 1e-4}
    a = hydrosim.run(hydrosim.load(ELBOW_STEP, over))
    b = hydrosim.run(hydrosim.load(ELBOW_STEP, over))
    c = hydrosim.run(hydrosim.load(ELBOW_STEP, {**over, "seed": 7}))
    assert a.columns.keys() == b.columns.keys()
    for name in a.columns:
        assert np.array_equal(a.columns[name], b.columns[name]), name
    assert not np.array_equal(a.col("elbow", "y"), c.col("elbow", "y"))
    # quantization: the measurement is a multiple of the step, the noise has the requested sd
    y = a.col("elbow", "y")
    np.testing.assert_allclose(y / 1e-4, np.round(y / 1e-4), atol=1e-6)
    assert 0.7e-3 < np.std(y - a.col("elbow", "q")) < 1.3e-3


def test_on_chunk_receives_all_rows_in_order():
    sc = hydrosim.load(ELBOW_STEP, {"duration": 1.2})
    chunks = []
    trace = Simulation(sc).run(on_chunk=chunks.append, chunk_s=0.5)
    assert [len(c) for c in chunks] == [500, 500, 200]
    np.testing.assert_array_equal(np.concatenate([c.t for c in chunks]), trace.t)
    np.testing.assert_array_equal(np.concatenate([c.col("elbow", "q") for c in chunks]), trace.col("elbow", "q"))


def test_trace_has_poses_of_moving_bodies():
    trace = hydrosim.run(hydrosim.load(ELBOW_STEP, {"duration": 0.5}))
    assert trace.body_names == ("turret", "boom", "link3")
    assert trace.body_pos.shape == (len(trace), 3, 3)
    np.testing.assert_allclose(np.linalg.norm(trace.body_quat, axis=2), 1.0, atol=1e-9)
    assert {g.body for g in trace.geometry} >= {"turret", "boom", "link3"}


def test_chunks_are_exactly_the_final_traces_rows():
    """Streamed rows (a live viewer or sink) equal the final trace bit for bit: a row's applied torque
    and acceleration are complete when its chunk is handed out."""
    from tests_support import sent_rows_match

    root = Path(__file__).resolve().parents[1]
    sc = hydrosim.load(root / "benchmarks" / "spo_torque.toml", {"duration": 1.2})  # one control rate
    sim = Simulation(sc)
    chunks = []
    trace = sim.run(on_chunk=chunks.append, chunk_s=0.25)
    assert [len(c) for c in chunks] == [250, 250, 250, 250, 200]
    assert sent_rows_match(chunks, trace)
    assert np.all(np.concatenate([c.col("elbow", "applied") for c in chunks])[1:] != 0.0)


def test_divergence_is_reported_at_the_sample_where_it_happened():
    # a disturbance step of 1e300 N m at t = 2 s: the state is fine until then; MuJoCo then resets its state
    # (time included), so the time and the rows come from the pipeline: every row before t = 2 s is kept
    sc = mass_damper(**{"duration": 3.0, "joints.link.disturbance": {"kind": "step", "amplitude": 1e300,
                                                                      "time": 2.0}})
    trace = Simulation(sc).run()
    assert trace.status == "diverged"
    assert "t = 2 s" in trace.message and "link" in trace.message
    assert len(trace) == 2000 and trace.t[-1] == pytest.approx(1.999)
    assert np.all(np.isfinite(trace.col("link", "q")))


def test_a_one_sample_computational_delay_applies_each_command_one_sample_late():
    # a constant-gain law on the unit plant: with the delay, the applied torque of row k is the command of
    # row k - 1 (0 N m first), and the run differs; without it, applied = command (torque actuator)
    base = mass_damper(**{"joints.link.controller": "pid", "joints.link.gains": {"kp": 50.0, "kd": 5.0},
                          "joints.link.reference": {"kind": "step", "amplitude": 0.5, "time": 0.0}})
    plain = Simulation(base).run()
    late = Simulation(base.replace({"joints.link.computation_delay": 1})).run()
    np.testing.assert_array_equal(plain.col("link", "applied"), plain.col("link", "u"))
    assert late.col("link", "applied")[0] == 0.0
    np.testing.assert_array_equal(late.col("link", "applied")[1:], late.col("link", "u")[:-1])
    assert not np.array_equal(plain.col("link", "q"), late.col("link", "q"))
