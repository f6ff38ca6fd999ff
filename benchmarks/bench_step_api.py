"""The step API and the Gymnasium environment against the scenario run (not a test).

    python benchmarks/bench_step_api.py [--repeats 5] [--out docs/performance/step_api.json]

On the hydraulic elbow (``elbow_hydraulic_sine``, elbow at 1 kHz, 4 s): samples per second of the elbow in a
plain scenario run (the compiled law), in a Session stepped from Python with zero commands, and in the
``hydrosim/ElbowTracking-v0`` environment with zero actions, and 64 worlds of ``hydrosim.open(..., worlds=64)``
(0.5 s each; per world-sample); the step forms of the thin boundary too (an array per call, ``k=100``
samples per call, the batch's (64, 1) array with array observations); medians of interleaved repeats, the
1-minute load next to them. The Python step boundary's cost is the difference per sample. Then the 64
worlds' compiled boundary as one loop against two threads (why the batch uses one loop). Last (``paired``), the
boundary at k = 1 against k = 100 of the same session, in alternating short chunks (the figure the issue's
targets are read against: 5 us one world, 1 us per world-sample at 64).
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


def session_array_run() -> float:
    """As :func:`session_run`, the command given as an array (straight into the pipeline's arrays)."""
    with hydrosim.open("elbow_hydraulic_sine", ["elbow"], overrides=OVER) as s:
        obs = s.reset()
        zero = np.zeros(1)
        n, t0 = 0, time.perf_counter()
        while not obs.done:
            obs = s.step(zero)
            n += 1
        return n / (time.perf_counter() - t0)


K = 100


def session_k_run() -> float:
    """As :func:`session_array_run`, ``step(zero, k=100)``: the command held over 100 samples per call."""
    with hydrosim.open("elbow_hydraulic_sine", ["elbow"], overrides=OVER) as s:
        obs = s.reset()
        zero = np.zeros(1)
        n, t0 = 0, time.perf_counter()
        while not obs.done:
            obs = s.step(zero, k=K)
            n += K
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


def batch_session_array_run() -> float:
    """As :func:`batch_session_run`, one (64, 1) array of commands per step and the observations as arrays."""
    with hydrosim.open("elbow_hydraulic_sine", ["elbow"], overrides=OVER_WORLDS, worlds=N_WORLDS) as b:
        b.reset(seed=range(N_WORLDS))
        obs = b.arrays()
        zero = np.zeros((N_WORLDS, 1))
        n, t0 = 0, time.perf_counter()
        while not obs.done.all():
            obs = b.step(zero, arrays=True)
            n += N_WORLDS
        return n / (time.perf_counter() - t0)


def loop_or_threads(k: int, repeats: int = 30) -> dict[str, float]:
    """The compiled boundary over 64 worlds, ``k`` samples per call: one loop over the worlds on the calling
    thread against the worlds split over two threads (32 each, nogil); world-samples per second, medians of
    interleaved calls, and their ratio (two threads / one loop)."""
    from concurrent.futures import ThreadPoolExecutor

    from hydrosim.core import stepping

    with hydrosim.open("elbow_hydraulic_sine", ["elbow"], overrides={"duration": 60.0}, worlds=N_WORLDS) as b:
        b.reset(seed=range(N_WORLDS))
        worlds = [s.run.world(b.columns) for s in b.sessions]
        half = N_WORLDS // 2
        one = (stepping.world_list(worlds), stepping.buffers(N_WORLDS, 1))
        two = [(stepping.world_list(worlds[:half]), stepping.buffers(half, 1)),
               (stepping.world_list(worlds[half:]), stepping.buffers(half, 1))]

        def call(lst, bufs, n):
            stepping.hold(lst, np.zeros((n, 1, 1)), np.zeros(n, np.int64), np.full(n, k, np.int64), *bufs,
                          stepping.NO_POLICY)

        with ThreadPoolExecutor(2) as pool:
            a, c = [], []
            for _ in range(repeats):
                t0 = time.perf_counter()
                call(*one, N_WORLDS)
                a.append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                for f in [pool.submit(call, lst, bufs, half) for lst, bufs in two]:
                    f.result()
                c.append(time.perf_counter() - t0)
    ra, rc = N_WORLDS * k / statistics.median(a), N_WORLDS * k / statistics.median(c)
    return {"k": k, "one_loop": round(ra), "two_threads": round(rc), "ratio": round(rc / ra, 2), "load_1min": load()}


def _chunk(f, n: int) -> tuple[float, float]:
    """Wall time and this thread's CPU time of n calls, s (the CPU time leaves out the time the loaded machine
    ran other processes instead)."""
    t0, c0 = time.perf_counter(), time.thread_time()
    for _ in range(n):
        f()
    return time.perf_counter() - t0, time.thread_time() - c0


def _raw_entry(runs, columns):
    """The compiled boundary called straight, as the step API calls it, on these runs (their own session's worlds,
    not the ones measured through the API): ``call(count)`` advances every world ``count`` samples (0: the call
    alone), MuJoCo's timer off as the API has it."""
    from hydrosim.core import stepping
    from hydrosim.core.timer import timer_off

    n_w, n_e = len(runs), len(columns)
    fixed = (stepping.world_list([r.world(columns) for r in runs]), np.zeros((n_w, 1, n_e)),
             np.zeros(n_w, dtype=np.int64))
    bufs, counts = stepping.buffers(n_w, n_e), {c: np.full(n_w, c, dtype=np.int64) for c in (0, 1)}
    ep = stepping.entry(*fixed, counts[1], *bufs, stepping.NO_POLICY)
    timer = timer_off()

    def call(count: int) -> None:
        with timer:
            ep(*fixed, counts[count], *bufs, stepping.NO_POLICY)

    return call


def _pair_figures(api1: list, comp1: list, call0: list, api100: list) -> dict:
    """Per (world-)sample, us, medians over the pairs (wall time; ``cpu_``: this thread's CPU time): the API's
    call at k = 1 and at k = 100; the compiled work of one sample done one sample per call (the raw entry's call
    of one sample less its call of none); the boundary: the API's k = 1 less that compiled work, pair by pair
    (what the API adds in Python and in the call: the issue's "Python boundary"); and the k = 1 less k = 100
    difference (the boundary plus what one sample per call costs the compiled loop itself in caches)."""
    out = {}
    for col, tag in ((0, ""), (1, "cpu_")):
        a, c, z, b = ([p[col] for p in x] for x in (api1, comp1, call0, api100))
        med = statistics.median
        out.update({f"{tag}k1_us": round(1e6 * med(a), 2), f"{tag}k100_us": round(1e6 * med(b), 2),
                    f"{tag}compiled_k1_us": round(1e6 * med([x - y for x, y in zip(c, z, strict=True)]), 2),
                    f"{tag}call_us": round(1e6 * med(z), 2),
                    f"{tag}boundary_us": round(1e6 * med([x - (y - w) for x, y, w in zip(a, c, z, strict=True)]), 2),
                    f"{tag}k1_less_k100_us": round(1e6 * med([x - y for x, y in zip(a, b, strict=True)]), 2)})
    return out


def paired_boundary(pairs: int = 40) -> dict:
    """The boundary per (world-)sample measured in rounds (the machine's two speed regimes, benchmarks/README):
    one world's ``step(u)`` (one sample a call, the thin path) and 64 worlds' ``step(U, arrays=True)``, each
    beside the compiled boundary called straight on a twin session's worlds (one sample a call, and no sample:
    the call alone) and beside the API at k = 100; alternating chunks of about 20-40 ms. Runs long enough that no
    chunk reaches an end (one world 600 s; the 64 worlds 5 s each, an episode's length: a world's trace arrays,
    and so the rows' spread in memory, grow with its duration)."""
    out = {}
    with hydrosim.open("elbow_hydraulic_sine", ["elbow"], overrides={"duration": 600.0}) as s, \
            hydrosim.open("elbow_hydraulic_sine", ["elbow"], overrides={"duration": 600.0}) as twin:
        s.reset()
        twin.reset()
        raw = _raw_entry([twin.run], twin.columns)
        u = np.zeros(1)
        for _ in range(500):
            s.step(u)
            raw(1)
        a, c, z, b = [], [], [], []
        for _ in range(pairs):
            a.append(tuple(v / 2000 for v in _chunk(lambda: s.step(u), 2000)))
            c.append(tuple(v / 2000 for v in _chunk(lambda: raw(1), 2000)))
            z.append(tuple(v / 2000 for v in _chunk(lambda: raw(0), 2000)))
            b.append(tuple(v / (20 * K) for v in _chunk(lambda: s.step(u, k=K), 20)))
        out["one_world"] = _pair_figures(a, c, z, b)
    with hydrosim.open("elbow_hydraulic_sine", ["elbow"], overrides={"duration": 5.0}, worlds=N_WORLDS) as bs, \
            hydrosim.open("elbow_hydraulic_sine", ["elbow"], overrides={"duration": 5.0}, worlds=N_WORLDS) as tw:
        bs.reset(seed=range(N_WORLDS))
        tw.reset(seed=range(N_WORLDS))
        raw = _raw_entry([x.run for x in tw.sessions], tw.columns)
        u1, u100 = np.zeros((N_WORLDS, 1)), np.zeros((N_WORLDS, K, 1))
        for _ in range(20):
            bs.step(u1, arrays=True)
            raw(1)
        a, c, z, b = [], [], [], []
        for _ in range(pairs // 2):  # 40 + 40 + 1 calls: 20 + 40 + 1 + 100 samples of 5 s (no world ends)
            a.append(tuple(v / (40 * N_WORLDS) for v in _chunk(lambda: bs.step(u1, arrays=True), 40)))
            c.append(tuple(v / (40 * N_WORLDS) for v in _chunk(lambda: raw(1), 40)))
            z.append(tuple(v / (40 * N_WORLDS) for v in _chunk(lambda: raw(0), 40)))
            b.append(tuple(v / (K * N_WORLDS) for v in _chunk(lambda: bs.step(u100, arrays=True), 1)))
        rate = round(1 / statistics.median(p[0] for p in a))
        out["worlds_64"] = {**_pair_figures(a, c, z, b), "world_samples_per_s_k1": rate}
    out["load_1min"] = load()
    return out


def load() -> float:
    return round(os.getloadavg()[0], 2)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--out")
    args = p.parse_args(argv)
    runs = {"scenario_run": scenario_run, "session": session_run, "session_array": session_array_run,
            "session_k100": session_k_run, "gym_env": env_run, "batch_session_64": batch_session_run,
            "batch_session_64_array": batch_session_array_run}
    for f in runs.values():
        f()  # warm
    rates = {k: [] for k in runs}
    loads = [load()]
    for _ in range(args.repeats):
        for k, f in runs.items():
            rates[k].append(f())
        loads.append(load())
    med = {k: statistics.median(v) for k, v in rates.items()}
    # boundary: the time per (world-)sample over the compiled scenario run's
    ref = {k: "scenario_run" for k in ("session", "session_array", "session_k100", "gym_env", "batch_session_64",
                                       "batch_session_64_array")}
    res = {"samples_per_s": {k: round(v) for k, v in med.items()},
           "step_boundary_us": {k: round(1e6 / med[k] - 1e6 / med[r], 2) for k, r in ref.items()},
           "repeats": args.repeats, "load_1min": loads, "cpus": os.cpu_count(),
           "loop_or_threads": [loop_or_threads(k) for k in (1, 10)], "paired": paired_boundary()}
    print(json.dumps(res, indent=2))
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
