"""The step API and the Gymnasium environment against the scenario run (not a test).

    python benchmarks/bench_step_api.py [--repeats 5] [--out docs/performance/step_api.json]

On the hydraulic elbow (``elbow_hydraulic_sine``, elbow at 1 kHz, 4 s): samples per second of the elbow in a
plain scenario run (the compiled law), in a Session stepped from Python with zero commands, and in the
``hydrosim/ElbowTracking-v0`` environment with zero actions, and 64 worlds of ``hydrosim.open(..., worlds=64)``
(0.5 s each; per world-sample); medians of interleaved repeats. The Python step boundary's cost is the
difference per sample.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

import hydrosim  # noqa: E402

OVER = {"duration": 4.0}


def scenario_run() -> float:
    sc = hydrosim.load("elbow_hydraulic_sine", OVER)
    sim = hydrosim.Simulation(sc)
    t0 = time.perf_counter()
    sim.run()
    return round(sc.duration / sc.joint("elbow").control_dt) / (time.perf_counter() - t0)


def session_run() -> float:
    with hydrosim.open("elbow_hydraulic_sine", ["elbow"], overrides=OVER) as s:
        obs = s.reset()
        n, t0 = 0, time.perf_counter()
        while not obs.done:
            obs = s.step({"elbow": 0.0})
            n += 1
        return n / (time.perf_counter() - t0)


def env_run() -> float:
    import hydrosim.envs as envs

    env = envs.HydrosimEnv("elbow_hydraulic_sine", ["elbow"], overrides=OVER)
    env.reset(seed=0)
    a = np.zeros(1, dtype=np.float32)
    n, done, t0 = 0, False, time.perf_counter()
    while not done:
        _, _, term, trunc, _ = env.step(a)
        n, done = n + 1, term or trunc
    rate = n / (time.perf_counter() - t0)
    env.close()
    return rate


N_WORLDS = 64
OVER_WORLDS = {"duration": 0.5}


def batch_session_run() -> float:
    """World-samples per second of ``hydrosim.open(..., worlds=64)`` stepped with zero commands."""
    with hydrosim.open("elbow_hydraulic_sine", ["elbow"], overrides=OVER_WORLDS, worlds=N_WORLDS) as b:
        obs = b.reset(seed=range(N_WORLDS))
        zero = [{"elbow": 0.0}] * N_WORLDS
        n, t0 = 0, time.perf_counter()
        while not all(o.done for o in obs):
            obs = b.step(zero)
            n += N_WORLDS
        return n / (time.perf_counter() - t0)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--out")
    args = p.parse_args(argv)
    runs = {"scenario_run": scenario_run, "session": session_run, "gym_env": env_run,
            "batch_session_64": batch_session_run}
    for f in runs.values():
        f()  # warm
    rates = {k: [] for k in runs}
    for _ in range(args.repeats):
        for k, f in runs.items():
            rates[k].append(f())
    med = {k: statistics.median(v) for k, v in rates.items()}
    res = {"samples_per_s": {k: round(v) for k, v in med.items()},
           "step_boundary_us": {k: round(1e6 / med[k] - 1e6 / med["scenario_run"], 2)
                                for k in ("session", "gym_env", "batch_session_64")}}
    print(json.dumps(res, indent=2))
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
