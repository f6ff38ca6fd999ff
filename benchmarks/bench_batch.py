"""Batched worlds, the compiled-model cache and MuJoCo's timer callback, measured side by side (not a test).

    python benchmarks/bench_batch.py [--repeats 5] [--out docs/performance/batch.json]

What is measured (medians of interleaved repeats, in one process; the machine is shared: read ratios, and the
load printed beside them):

- ``timer``: bare ``mj_step`` of the hydraulic elbow's model (``elbow_hydraulic_sine``), MuJoCo's ``mjcb_time``
  left installed against switched off (:mod:`hydrosim.core.timer`), and a whole 8 s run of the scenario
  (``Simulation.run``) with the timer left on (``HYDROSIM_MUJOCO_TIMER=1``) against off (the default now);
  the run against bare ``mj_step`` with the timer off (the target: at most 1.8x), measured in alternating pairs
  from the same initial state (benchmarks/paired.py: the median per-pair ratio, its quartiles, the load).
- ``simulation``: ``Simulation(scenario)`` of a scenario built before (the cached model copied) against
  ``MjSpec.compile`` of its model, ms of wall time (and of this process's CPU time, which a loaded machine
  inflates less).
- ``cases``: 64 one-second closed-loop runs of the hydraulic elbow (different seeds and lam): as main ran them
  until this change (a compile per run, the timer on), one by one now, as one :class:`~hydrosim.core.batch.Batch`
  on one thread and on two; each a whole run (arrays, loop, trace; no metrics, no files).
- ``batch``: N = 64 worlds of the hydraulic elbow (1 s each): world-samples per second (a sample = one 1 ms row
  of one world) on one thread and on two, and their ratio; with the CPU the rest of the machine used meanwhile
  (``others``, CPUs) and the time the hypervisor took (``steal``, CPUs): 2 threads reach 2x only where both
  are near 0.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import mujoco

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_sweep import machine_busy_s, process_cpu_s  # noqa: E402
from paired import cpu, paired_run_over_bare  # noqa: E402

import hydrosim  # noqa: E402
from hydrosim.core import model_cache, timer  # noqa: E402
from hydrosim.core.batch import Batch  # noqa: E402
from hydrosim.core.simulation import Simulation  # noqa: E402

SCENARIO = "elbow_hydraulic_sine"
N_WORLDS = 64


def _bare(model, n: int, off: bool) -> float:
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    if off:
        with timer.timer_off():
            t0 = time.perf_counter()
            mujoco.mj_step(model, data, n)
            return n / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    mujoco.mj_step(model, data, n)
    return n / (time.perf_counter() - t0)


def _run(sc, keep_timer: bool = False, compile_each: bool = False) -> float:
    if keep_timer:
        os.environ[timer.KEEP_ENV] = "1"
    try:
        t0 = time.perf_counter()
        sim = Simulation(sc, model=model_cache.compile_model(sc) if compile_each else None)
        trace = sim.run()
        wall = time.perf_counter() - t0
    finally:
        os.environ.pop(timer.KEEP_ENV, None)
    assert trace.status == "complete", trace.message
    return wall


def _worlds(n: int, duration: float = 1.0):
    base = hydrosim.load(SCENARIO, {"duration": duration})
    return [base.replace({"seed": i, "joints.elbow.gains.lam": 25.0 + 10.0 * (i % 8) / 7}) for i in range(n)]


def _load() -> tuple[float, float]:
    return machine_busy_s()


def timer_figures(repeats: int) -> dict:
    sc = hydrosim.load(SCENARIO)
    n = round(sc.duration / sc.physics_dt)
    model = model_cache.build_model(sc)
    _run(sc), _run(sc, keep_timer=True)
    on, off, run_on, run_off = [], [], [], []
    for _ in range(repeats):
        on.append(_bare(model, n, False))
        off.append(_bare(model, n, True))
        run_on.append(n / _run(sc, keep_timer=True))
        run_off.append(n / _run(sc))
    m = {k: statistics.median(v) for k, v in (("bare_on", on), ("bare_off", off), ("run_on", run_on),
                                               ("run_off", run_off))}
    # the run against bare: alternating pairs, the median per-pair ratio (benchmarks/paired.py)
    pair = paired_run_over_bare(sc, max(21, 4 * repeats))
    return {"scenario": SCENARIO, "bare_timer_on_steps_per_s": round(m["bare_on"]),
            "bare_timer_off_steps_per_s": round(m["bare_off"]), "bare_speedup": round(m["bare_off"] / m["bare_on"], 3),
            "run_timer_on_steps_per_s": round(m["run_on"]), "run_timer_off_steps_per_s": round(m["run_off"]),
            "run_speedup": round(m["run_off"] / m["run_on"], 3),
            "run_over_bare_timer_off": pair["ratio"], "run_over_bare_quartiles": pair["ratio_quartiles"],
            "run_over_bare_pairs": pair["pairs"], "run_over_bare_load": pair["load"],
            "real_time_factor": pair["real_time_factor"]}


def simulation_figures(repeats: int) -> dict:
    sc = hydrosim.load(SCENARIO)
    Simulation(sc)
    build, cpu, comp = [], [], []
    for _ in range(max(repeats, 5) * 4):
        t0, c0 = time.perf_counter(), time.process_time()
        Simulation(sc)
        build.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        t0 = time.perf_counter()
        model_cache.compile_model(sc)
        comp.append(time.perf_counter() - t0)
    return {"scenario": SCENARIO, "simulation_ms": round(statistics.median(build) * 1e3, 2),
            "simulation_cpu_ms": round(statistics.median(cpu) * 1e3, 2),
            "compile_ms": round(statistics.median(comp) * 1e3, 2)}


def cases_figures(repeats: int) -> dict:
    worlds = _worlds(N_WORLDS)
    Batch(worlds[:4]).run()

    def as_main():
        t0 = time.perf_counter()
        for sc in worlds:
            _run(sc, keep_timer=True, compile_each=True)
        return time.perf_counter() - t0

    def one_by_one():
        t0 = time.perf_counter()
        for sc in worlds:
            _run(sc)
        return time.perf_counter() - t0

    def batch(threads):
        t0 = time.perf_counter()
        traces = Batch(worlds, threads=threads).run()
        wall = time.perf_counter() - t0
        assert all(t.status == "complete" for t in traces)
        return wall

    ways = {"as_main": as_main, "one_by_one": one_by_one, "batch_1_thread": lambda: batch(1),
            "batch_2_threads": lambda: batch(2)}
    walls = {k: [] for k in ways}
    busy0 = (*_load(), process_cpu_s(os.getpid()))
    t_all = time.perf_counter()
    for _ in range(repeats):
        for k, f in ways.items():
            walls[k].append(f())
    med = {k: statistics.median(v) for k, v in walls.items()}
    return {"cases": N_WORLDS, "duration_s": 1.0, "wall_s": {k: round(v, 4) for k, v in med.items()},
            "speedup_over_main": {k: round(med["as_main"] / v, 2) for k, v in med.items()},
            **_others(busy0, time.perf_counter() - t_all)}


def _others(start, wall: float) -> dict:
    """The CPUs the rest of the machine used, and the hypervisor took, over ``wall`` s since ``start``."""
    busy, steal = _load()
    me = process_cpu_s(os.getpid()) - start[2]
    return {"others_cpus": round(max(0.0, busy - start[0] - me) / wall, 2),
            "steal_cpus": round((steal - start[1]) / wall, 2)}


def batch_figures(repeats: int) -> dict:
    worlds = _worlds(N_WORLDS)
    batches = {1: Batch(worlds, threads=1), 2: Batch(worlds, threads=2)}
    rows = sum(round(sc.duration / sc.physics_dt) for sc in worlds)
    batches[2].run()
    rates: dict[int, list[float]] = {1: [], 2: []}
    others: dict[int, list[float]] = {1: [], 2: []}
    steal: dict[int, list[float]] = {1: [], 2: []}
    for _ in range(repeats):
        for threads, b in batches.items():
            (busy0, steal0), cpu0 = machine_busy_s(), process_cpu_s(os.getpid())
            t0 = time.perf_counter()
            b.run()
            wall = time.perf_counter() - t0
            (busy1, steal1), cpu1 = machine_busy_s(), process_cpu_s(os.getpid())
            rates[threads].append(rows / wall)
            others[threads].append(max(0.0, (busy1 - busy0) - (cpu1 - cpu0)) / wall)
            steal[threads].append((steal1 - steal0) / wall)
    m1, m2 = statistics.median(rates[1]), statistics.median(rates[2])
    return {"worlds": N_WORLDS, "duration_s": 1.0,
            "world_samples_per_s": {"1_thread": round(m1), "2_threads": round(m2)}, "ratio_2_over_1": round(m2 / m1, 3),
            "others_cpus": {k: round(statistics.median(v), 2) for k, v in others.items()},
            "steal_cpus": {k: round(statistics.median(v), 2) for k, v in steal.items()}}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--out")
    args = p.parse_args(argv)
    res = {"machine": f"{platform.machine()} ({cpu()}), {platform.python_version()}, mujoco {mujoco.__version__}, "
                      f"{os.cpu_count()} CPUs", "repeats": args.repeats}
    res["timer"] = timer_figures(args.repeats)
    print(json.dumps(res["timer"]))
    res["simulation"] = simulation_figures(args.repeats)
    print(json.dumps(res["simulation"]))
    res["cases"] = cases_figures(args.repeats)
    print(json.dumps(res["cases"]))
    res["batch"] = batch_figures(args.repeats)
    print(json.dumps(res["batch"]))
    load = os.getloadavg()
    res["load_average"] = [round(x, 2) for x in load]
    print(f"load average at the end: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(res, indent=2) + "\n")
        print(f"written: {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
