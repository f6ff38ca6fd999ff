"""The Gymnasium environments: the native vector env against single envs in one process, and ``reset`` (not a test).

    python benchmarks/bench_envs.py [--repeats 5] [--out docs/performance/envs.json]

On ``hydrosim/ElbowTracking-v0`` (its default variations; the elbow at 1 kHz): world-steps per second of one
single env (``env.step`` of a ``gym.make`` env, wrappers included), of the native vector env
(``gym.make_vec(..., vectorization_mode="vector_entry_point")``) at N = 8 and N = 64, and of Gymnasium's
``SyncVectorEnv`` of 8 single envs; actions drawn uniformly in [-0.2, 0.2] beforehand. Each repeat measures
every loop once (interleaved), the figures are medians, and the 1-minute load average is read next to each
loop's figure. For the vector env, the same loop also splits each step into its one ``BatchSession.step``
and the env's own Python around it (observation, reward, ends, info), per world-step. ``reset`` of a built
env: the median of 30 seeded resets, of the default env (a new episode scenario drawn: its changed tables
validated, a new Simulation on the task's shared model) and of the -Deterministic- env (the built run started
again), for ElbowTracking-v0 and ThreeJoint-v0; and the default elbow reset's phases (medians of 30, in the same
process): the draw and the episode's scenario derived from the task's (``Scenario.replace``), then the built
Session reset onto it (``Session.reset(scenario=)``: the Simulation on the shared model in the kept MuJoCo data,
actuators bound, the pipeline's arrays re-filled, the references over the episode, the valves' equilibria).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import hydrosim.envs as envs  # noqa: E402

STEPS = 2000  # per world, per measurement (an episode is 8000: no reset inside a measurement)


def _actions(shape) -> np.ndarray:
    return np.random.default_rng(0).uniform(-0.2, 0.2, (STEPS, *shape)).astype(np.float32)


def single() -> float:
    env = gym.make(envs.ELBOW_TRACKING)
    env.reset(seed=0)
    acts = _actions((1,))
    t0 = time.perf_counter()
    for a in acts:
        env.step(a)
    rate = STEPS / (time.perf_counter() - t0)
    env.close()
    return rate


OWN: dict[int, list[float]] = {}  # N -> per measurement, the env's own seconds per world-step (step - batch step)
BATCH: dict[int, list[float]] = {}  # N -> per measurement, BatchSession.step's seconds per world-step


def vector(n: int, steps: int = STEPS // 4, threads: int = 1) -> float:
    """World-steps per second of the native vector env of n worlds (its worlds' shares stepped on ``threads``
    threads); beside it, with one thread, in the same loop, the time in its one ``BatchSession.step`` per step and
    the env's own (the rest: observation, reward, ends, info)."""
    venv = gym.make_vec(envs.ELBOW_TRACKING, n, vectorization_mode="vector_entry_point", threads=threads)
    venv.reset(seed=0)
    batch = venv.unwrapped.batch
    step, spent = batch.step, [0.0]

    def timed(*args, **kwargs):
        t = time.perf_counter()
        out = step(*args, **kwargs)
        spent[0] += time.perf_counter() - t
        return out

    batch.step = timed  # an instance attribute: this env's batch only
    acts = _actions((n, 1))[:steps]
    t0 = time.perf_counter()
    for a in acts:
        venv.step(a)
    whole = time.perf_counter() - t0
    if threads == 1:
        OWN.setdefault(n, []).append((whole - spent[0]) / (n * steps))
        BATCH.setdefault(n, []).append(spent[0] / (n * steps))
    venv.close()
    return n * steps / whole


def sync(n: int, steps: int = STEPS // 4) -> float:
    venv = gym.make_vec(envs.ELBOW_TRACKING, n, vectorization_mode="sync")
    venv.reset(seed=0)
    acts = _actions((n, 1))[:steps]
    t0 = time.perf_counter()
    for a in acts:
        venv.step(a)
    rate = n * steps / (time.perf_counter() - t0)
    venv.close()
    return rate


CPU_MS: dict[str, list[float]] = {}  # env id -> per measurement, the median reset's CPU time (thread_time), ms


def reset_ms(env_id: str, n: int = 30) -> float:
    """The median wall time of n seeded resets of a built env, ms; beside it (CPU_MS) the median CPU time of this
    thread in them (what a neighbour on the shared cores does not add)."""
    env = gym.make(env_id)
    env.reset(seed=0)  # built
    times, cpu = [], []
    for seed in range(1, n + 1):
        t0, c0 = time.perf_counter(), time.thread_time()
        env.reset(seed=seed)
        times.append(time.perf_counter() - t0)
        cpu.append(time.thread_time() - c0)
    env.close()
    CPU_MS.setdefault(env_id, []).append(statistics.median(cpu) * 1e3)
    return statistics.median(times) * 1e3


def reset_phases(n: int = 30) -> dict[str, float]:
    """The default env's reset in its two phases, ms (medians of n seeded episodes), through the env's own path:
    the episode's scenario drawn and validated, then the built Session reset onto it (``Session.reset(scenario=)``:
    the Simulation on the shared model and the kept MuJoCo data, the run started)."""
    env = gym.make(envs.ELBOW_TRACKING)
    env.reset(seed=0)
    task, session = env.unwrapped.task, env.unwrapped.session
    times: dict[str, list[float]] = {"scenario": [], "start": []}
    for seed in range(1, n + 1):
        t0 = time.perf_counter()
        scenario = task.scenario(np.random.default_rng(seed))
        t1 = time.perf_counter()
        session.reset(scenario=scenario)
        t2 = time.perf_counter()
        times["scenario"].append(t1 - t0)
        times["start"].append(t2 - t1)
    env.close()
    return {k: statistics.median(v) * 1e3 for k, v in times.items()}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--out")
    args = p.parse_args(argv)
    loops = {"single_env": single, "vector_8": lambda: vector(8), "vector_64": lambda: vector(64),
             "vector_64_threads_2": lambda: vector(64, threads=2), "sync_vector_8": lambda: sync(8)}
    for f in loops.values():  # warm: the compiled pipeline, the model cache
        f()
    OWN.clear()
    BATCH.clear()
    CPU_MS.clear()
    rates: dict[str, list[float]] = {k: [] for k in loops}
    loads: dict[str, list[float]] = {k: [] for k in loops}
    resets: dict[str, list[float]] = {"default": [], "deterministic": [], "three_joint": [],
                                      "three_joint_deterministic": []}
    phases: dict[str, list[float]] = {}
    for _ in range(args.repeats):
        for k, f in loops.items():
            rates[k].append(f())
            loads[k].append(os.getloadavg()[0])
        resets["default"].append(reset_ms(envs.ELBOW_TRACKING))
        resets["deterministic"].append(reset_ms(envs.ELBOW_TRACKING_DETERMINISTIC))
        resets["three_joint"].append(reset_ms(envs.THREE_JOINT))
        resets["three_joint_deterministic"].append(reset_ms(envs.THREE_JOINT_DETERMINISTIC))
        for k, v in reset_phases().items():
            phases.setdefault(k, []).append(v)
    med = {k: statistics.median(v) for k, v in rates.items()}
    res = {
        "env": envs.ELBOW_TRACKING, "repeats": args.repeats, "cpus": os.cpu_count(),
        "world_steps_per_s": {k: round(v) for k, v in med.items()},
        "load_avg_1m": {k: round(statistics.median(v), 2) for k, v in loads.items()},
        "vector_64_over_single": round(med["vector_64"] / med["single_env"], 2),
        # the vector env's step split (same loop): its one BatchSession.step, and the env's own Python around it
        "us_per_world_step": {f"vector_{n}": {"batch_step": round(statistics.median(BATCH[n]) * 1e6, 2),
                                              "env_own": round(statistics.median(OWN[n]) * 1e6, 2)}
                              for n in sorted(OWN)},
        "target_world_steps_per_s": 100_000,
        "reset_ms": {k: round(statistics.median(v), 2) for k, v in resets.items()},
        "reset_cpu_ms": {k: round(statistics.median(CPU_MS[i]), 2) for k, i in (
            ("default", envs.ELBOW_TRACKING), ("deterministic", envs.ELBOW_TRACKING_DETERMINISTIC),
            ("three_joint", envs.THREE_JOINT), ("three_joint_deterministic", envs.THREE_JOINT_DETERMINISTIC))},
        "reset_phases_ms": {k: round(statistics.median(v), 2) for k, v in phases.items()},
        "target_reset_ms": 2.0,
    }
    print(json.dumps(res, indent=2))
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
