"""Paired measurement of a closed-loop run against bare MuJoCo (shared by bench_closed_loop and bench_batch).

The machine's CPUs switch between speed regimes (a neighbour on the sibling hardware thread: the same ``mj_step``
loop runs 1.4 us/step for a while, then 2.8 us/step), so a ratio of two figures measured seconds apart can be off
by 2x. Here the two are measured in short alternating chunks (one whole run, tens of ms, then the same number of
bare steps, the order swapped every pair) and the figure is the median of the per-pair ratios.

"Bare" is ``mujoco.mj_step(model, data, n)`` (one C call, MuJoCo's own loop) on the run's own compiled model,
from the run's own initial state (the scenario's keyframe, then its joints' initial q and qd, as
:class:`~hydrosim.core.simulation.Simulation` resets them), ``ctrl`` left at 0, MuJoCo's timer callback off (as it
is in the loop: :mod:`hydrosim.core.timer`), restored to that state before every chunk: the same model doing the
same number of steps from the same start, without anything hydrosim adds.
"""

from __future__ import annotations

import os
import platform
import statistics
import time
from pathlib import Path

import mujoco

from hydrosim.core.simulation import Simulation
from hydrosim.core.timer import timer_off


def cpu() -> str:
    """The CPU's model name (Linux: /proc/cpuinfo) and whether it has AVX-512: the benchmarks' figures are of
    one machine, and the ratio to bare MuJoCo moves with the CPU (MuJoCo's share of a step is not the valves')."""
    name = platform.processor() or platform.machine()
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return name
    for line in text.splitlines():
        if line.startswith("model name"):
            name = line.split(":", 1)[1].strip()
            break
    flags = next((line for line in text.splitlines() if line.startswith("flags")), "")
    return f"{name}, {'with' if ' avx512f' in flags else 'without'} AVX-512"


def initial_data(sim: Simulation) -> mujoco.MjData:
    """A fresh MjData of ``sim``'s model at the scenario's initial state (keyframe, joints' q and qd)."""
    m, sc = sim.model, sim.scenario
    d = mujoco.MjData(m)
    if sc.plant.keyframe is not None and m.nkey > 0:
        mujoco.mj_resetDataKeyframe(m, d, m.key(sc.plant.keyframe).id)
    for j in sc.joints:
        jnt = m.joint(j.name)
        d.qpos[int(jnt.qposadr[0])] = j.initial_q
        d.qvel[int(jnt.dofadr[0])] = j.initial_qd
    mujoco.mj_forward(m, d)
    return d


def paired_run_over_bare(scenario, pairs: int, controllers=None) -> dict:
    """Whole ``Simulation.run`` against bare ``mj_step`` of the same steps, paired (see the module's text).

    Returns the median per-pair ratio (run wall / bare wall), its quartiles, the medians of each side in us per
    physics step, the real-time factor and the load (1-minute load average before and after)."""
    sim = Simulation(scenario, dict(controllers) if controllers else None)
    n = round(scenario.duration / scenario.physics_dt)
    start = initial_data(sim)
    bare = mujoco.MjData(sim.model)
    load0 = os.getloadavg()[0]

    def run() -> float:
        t0 = time.perf_counter()
        trace = sim.run()
        wall = time.perf_counter() - t0
        assert trace.status == "complete", trace.message
        return wall

    def bare_run() -> float:
        mujoco.mj_copyData(bare, sim.model, start)
        with timer_off():
            t0 = time.perf_counter()
            mujoco.mj_step(sim.model, bare, n)
            return time.perf_counter() - t0

    run(), bare_run()  # warm
    ratios, runs, bares = [], [], []
    for p in range(pairs):
        if p % 2:
            b = bare_run()
            r = run()
        else:
            r = run()
            b = bare_run()
        ratios.append(r / b)
        runs.append(r)
        bares.append(b)
    q = statistics.quantiles(ratios, n=4) if pairs >= 4 else [min(ratios), 0.0, max(ratios)]
    run_us = statistics.median(runs) / n * 1e6
    return {"pairs": pairs, "ratio": round(statistics.median(ratios), 3),
            "ratio_quartiles": [round(q[0], 3), round(q[2], 3)],
            "loop_us_per_step": round(run_us, 3), "bare_us_per_step": round(statistics.median(bares) / n * 1e6, 3),
            "loop_steps_per_s": round(1e6 / run_us), "real_time_factor": round(scenario.physics_dt * 1e6 / run_us, 1),
            "load": [round(load0, 2), round(os.getloadavg()[0], 2)]}
