"""The Gymnasium environments: the native vector env against single envs in one process, and ``reset`` (not a test).

    python benchmarks/bench_envs.py [--repeats 5] [--out docs/performance/envs.json]

On ``hydrosim/ElbowTracking-v0`` (its default variations; the elbow at 1 kHz): world-steps per second of one
single env (``env.step`` of a ``gym.make`` env, wrappers included), of the native vector env
(``gym.make_vec(..., vectorization_mode="vector_entry_point")``) at N = 8 and N = 64, and of Gymnasium's
``SyncVectorEnv`` of 8 single envs; actions drawn uniformly in [-0.2, 0.2] beforehand. Each repeat measures
every loop once (interleaved), the figures are medians, and the 1-minute load average is read next to each
loop's figure. ``reset`` of a built env: the median of 30 seeded resets, of the default env (a new episode
scenario drawn: parsed, a new Simulation) and of the -Deterministic- env (the built run started again).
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


def vector(n: int, steps: int = STEPS // 4) -> float:
    venv = gym.make_vec(envs.ELBOW_TRACKING, n, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    acts = _actions((n, 1))[:steps]
    t0 = time.perf_counter()
    for a in acts:
        venv.step(a)
    rate = n * steps / (time.perf_counter() - t0)
    venv.close()
    return rate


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


def reset_ms(env_id: str, n: int = 30) -> float:
    env = gym.make(env_id)
    env.reset(seed=0)  # built
    times = []
    for seed in range(1, n + 1):
        t0 = time.perf_counter()
        env.reset(seed=seed)
        times.append(time.perf_counter() - t0)
    env.close()
    return statistics.median(times) * 1e3


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--out")
    args = p.parse_args(argv)
    loops = {"single_env": single, "vector_8": lambda: vector(8), "vector_64": lambda: vector(64),
             "sync_vector_8": lambda: sync(8)}
    for f in loops.values():  # warm: the compiled pipeline, the model cache
        f()
    rates: dict[str, list[float]] = {k: [] for k in loops}
    loads: dict[str, list[float]] = {k: [] for k in loops}
    resets: dict[str, list[float]] = {"default": [], "deterministic": []}
    for _ in range(args.repeats):
        for k, f in loops.items():
            rates[k].append(f())
            loads[k].append(os.getloadavg()[0])
        resets["default"].append(reset_ms(envs.ELBOW_TRACKING))
        resets["deterministic"].append(reset_ms(envs.ELBOW_TRACKING_DETERMINISTIC))
    med = {k: statistics.median(v) for k, v in rates.items()}
    res = {
        "env": envs.ELBOW_TRACKING, "repeats": args.repeats, "cpus": os.cpu_count(),
        "world_steps_per_s": {k: round(v) for k, v in med.items()},
        "load_avg_1m": {k: round(statistics.median(v), 2) for k, v in loads.items()},
        "vector_64_over_single": round(med["vector_64"] / med["single_env"], 2),
        "target_world_steps_per_s": 100_000,
        "reset_ms": {k: round(statistics.median(v), 2) for k, v in resets.items()},
        "target_reset_ms": 2.0,
    }
    print(json.dumps(res, indent=2))
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
