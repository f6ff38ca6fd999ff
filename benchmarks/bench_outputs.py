"""What writing the outputs adds to a run, measured side by side in one run (not a test).

    python benchmarks/bench_outputs.py [--repeats 5]

For each scenario, interleaved ``--repeats`` times: (a) the simulation alone (``Simulation.run``), (b) the
same run through ``hydrosim.run_scenario`` writing trace.parquet, metrics.json and recording.rrd, and (c) the
whole command line ``hydrosim run SCENARIO`` against (c0) a process that only loads and simulates
(``python -c 'run(load(...))'``: the difference includes importing Rerun and pyarrow). Medians and the
ratios (b - a)/a and c/c0 - 1 are printed.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import hydrosim  # noqa: E402
from hydrosim.simulation import Simulation  # noqa: E402

DEFAULT = ["scenarios/three_joint_demo.toml", "scenarios/elbow_hydraulic_sine.toml", "benchmarks/spo_torque.toml"]


def _process(args: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(args, check=True, capture_output=True)
    return time.perf_counter() - t0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--scenario", action="append")
    args = p.parse_args(argv)
    exe = str(Path(sys.executable).with_name("hydrosim"))
    print(f"{args.repeats} interleaved repeats; medians (s)")
    print(f"{'scenario':22s} {'sim':>7s} {'sim+outputs':>12s} {'added':>7s} {'cli sim':>8s} {'cli run':>8s} "
          f"{'added':>7s}")
    for path in args.scenario or DEFAULT:
        sc = hydrosim.load(ROOT / path)
        hydrosim.run_scenario(sc, out=tempfile.mkdtemp() + "/warm")  # imports, JIT caches
        sim, full, cli0, cli = [], [], [], []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            Simulation(sc).run()
            sim.append(time.perf_counter() - t0)
            out = Path(tempfile.mkdtemp()) / "run"
            t0 = time.perf_counter()
            hydrosim.run_scenario(sc, out=out)
            full.append(time.perf_counter() - t0)
            code = f"import hydrosim; hydrosim.run(hydrosim.load({str(ROOT / path)!r}))"
            cli0.append(_process([sys.executable, "-c", code]))
            cli.append(_process([exe, "run", str(ROOT / path), "--out", str(Path(tempfile.mkdtemp()) / "run")]))
        a, b = statistics.median(sim), statistics.median(full)
        c0, c = statistics.median(cli0), statistics.median(cli)
        print(f"{sc.name:22s} {a:7.3f} {b:12.3f} {100 * (b - a) / a:6.0f}% {c0:8.2f} {c:8.2f} "
              f"{100 * (c - c0) / c0:6.0f}%")
    return 0


if __name__ == "__main__":
    sys.exit(main())
