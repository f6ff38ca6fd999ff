"""benchmarks/paired.py: "bare" starts from the run's own initial state, and the pairs report what they measured."""

from __future__ import annotations

import sys
from pathlib import Path

import mujoco
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import paired  # noqa: E402

import hydrosim  # noqa: E402
from hydrosim.core.simulation import Simulation  # noqa: E402


def test_bare_starts_where_the_run_starts():
    sc = hydrosim.load("elbow_hydraulic_sine", {"duration": 0.05})
    sim = Simulation(sc)
    d = paired.initial_data(sim)
    trace = sim.run()
    # the trace's first row is the state the run started from: the same q and qd, bit for bit
    for j in sc.joints:
        jnt = sim.model.joint(j.name)
        assert d.qpos[int(jnt.qposadr[0])] == trace.col(j.name, "q")[0] == j.initial_q
        assert d.qvel[int(jnt.dofadr[0])] == trace.col(j.name, "qd")[0]
    assert not np.any(d.ctrl)


def test_pairs_give_a_median_ratio_of_the_measured_walls():
    sc = hydrosim.load("elbow_hydraulic_sine", {"duration": 0.05})
    r = paired.paired_run_over_bare(sc, 5)
    assert r["pairs"] == 5
    lo, hi = r["ratio_quartiles"]
    assert 0.0 < lo <= r["ratio"] <= hi
    # both sides were timed (which is faster is the benchmark's to measure, not a test's: a loaded machine's
    # two speed regimes can swap a pair's order)
    assert r["loop_us_per_step"] > 0.0 and r["bare_us_per_step"] > 0.0
    assert r["real_time_factor"] == round(sc.physics_dt * 1e6 / r["loop_us_per_step"], 1)
    assert len(r["load"]) == 2 and min(r["load"]) >= 0.0
    assert mujoco.get_mjcb_time() is None  # the timer context restored what the bindings report
