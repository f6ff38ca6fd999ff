"""Cost of the scenario layer: ``Scenario.replace`` and ``load`` (not a test).

    python benchmarks/bench_scenario.py [--calls 20] [--scenario scenarios/elbow_step.toml ...]

For each scenario: one warm-up call (it parses the model file once: hydrosim.core.plants.model_info caches it per
model folder), then ``--calls`` timed calls of ``replace()`` with one override, and as many of ``load()``; the
medians are printed in ms. The issue's target for ``replace`` is under 5 ms. Also the first, cold call
(imports and the model parse) and a cached model_info call.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hydrosim.core import plants  # noqa: E402
from hydrosim.core.scenario import load  # noqa: E402

DEFAULT = ["scenarios/elbow_step.toml", "scenarios/three_joint_demo.toml"]


def median_ms(fn, calls: int) -> float:
    times = []
    for _ in range(calls):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e3


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--calls", type=int, default=20)
    p.add_argument("--scenario", action="append", help=f"scenario file (repeatable; default {', '.join(DEFAULT)})")
    args = p.parse_args(argv)
    for name in args.scenario or DEFAULT:
        path = Path(name) if Path(name).is_file() else ROOT / name
        plants.clear_model_info_cache()
        t0 = time.perf_counter()
        sc = load(path)
        first_ms = (time.perf_counter() - t0) * 1e3
        t0 = time.perf_counter()
        sc.plant.info()
        cached_ms = (time.perf_counter() - t0) * 1e3
        sc.replace({"duration": sc.duration})  # warm-up
        rep = median_ms(lambda sc=sc: sc.replace({"duration": sc.duration / 2}), args.calls)
        lod = median_ms(lambda path=path: load(path), args.calls)
        print(f"{name}: replace median {rep:.2f} ms, load median {lod:.2f} ms over {args.calls} calls "
              f"(first load, cold: imports and the model parse {first_ms:.1f} ms; "
              f"a cached model_info {cached_ms * 1e3:.0f} us)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
