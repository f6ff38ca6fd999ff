"""What writing a run directory costs, in process after the run, measured side by side (not a test).

    python benchmarks/bench_outputs.py [--repeats 9] [--scenario PATH ...] [--no-cli]

Per scenario, interleaved ``--repeats`` times, medians of wall times (s).

The whole command line, a fresh process each time (what a user waits for):
- ``cli``: ``hydrosim run SCENARIO --out DIR`` as shipped (trace.parquet, metrics.json, scenario.toml and
  recording.rrd);
- ``cli no-rec``: the same with ``--no-record`` (no recording.rrd, and Rerun is not imported);
  ``rec share`` = (cli - cli no-rec) / cli: the part of the command that is the recording (Rerun's import
  included).

In one warm process (imports and JIT caches done), :func:`hydrosim.run_scenario`:
- ``bare``: no output directory (the simulation and the metrics);
- ``no-rec``: ``out=DIR, record=False``;
- ``out``: ``out=DIR``; "added" is (x - bare) / bare;
- ``rrd``: :func:`hydrosim.outputs.recording.write_recording` of the run's trace alone, and its share of ``out``.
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
from hydrosim.outputs.recording import write_recording  # noqa: E402

DEFAULT = ["scenarios/three_joint_demo.toml", "scenarios/elbow_hydraulic_sine.toml", "benchmarks/spo_torque.toml"]


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def _process(args: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(args, check=True, capture_output=True, cwd=ROOT)  # -m hydrosim.cli: this tree's code
    return time.perf_counter() - t0


def _measure(sc, path: str, repeats: int, cli: bool, exe: list[str]) -> str:
    """One scenario's line of the table."""
    trace = hydrosim.run_scenario(sc, out=tempfile.mkdtemp() + "/warm").trace  # imports, JIT caches
    times: dict[str, list[float]] = {k: [] for k in ("cli", "clin", "bare", "norec", "out", "rrd")}
    run = ["run", str(ROOT / path), "--out"]
    for _ in range(repeats):
        if cli:
            times["cli"].append(_process([*exe, *run, tempfile.mkdtemp() + "/r"]))
            times["clin"].append(_process([*exe, *run, tempfile.mkdtemp() + "/r", "--no-record"]))
        times["bare"].append(_timed(lambda: hydrosim.run_scenario(sc)))
        times["norec"].append(_timed(lambda: hydrosim.run_scenario(sc, out=tempfile.mkdtemp() + "/r", record=False)))
        times["out"].append(_timed(lambda: hydrosim.run_scenario(sc, out=tempfile.mkdtemp() + "/r")))
        times["rrd"].append(_timed(lambda: write_recording(tempfile.mkdtemp() + "/recording.rrd", trace)))
    med = {k: statistics.median(v) for k, v in times.items() if v}

    def added(key: str, base: str) -> str:
        return f"{med[key]:6.3f} {100 * (med[key] - med[base]) / med[base]:+5.0f}%"

    line = ""
    if cli:
        line += f"{med['cli']:6.3f} {med['clin']:11.3f} {100 * (med['cli'] - med['clin']) / med['cli']:8.0f}%  "
    line += (f"{med['bare']:6.3f} {added('norec', 'bare')} {added('out', 'bare')} "
             f"{med['rrd']:6.3f} {100 * med['rrd'] / med['out']:4.0f}%")
    return f"{sc.name:22s} {line}"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=9)
    p.add_argument("--scenario", action="append")
    p.add_argument("--no-cli", action="store_true", help="only the in-process measures")
    args = p.parse_args(argv)
    exe = [sys.executable, "-m", "hydrosim.cli"]
    print(f"{args.repeats} interleaved repeats; medians (s); added = (x - bare) / bare")
    head = f"{'scenario':22s} "
    if not args.no_cli:
        head += f"{'cli':>6s} {'cli no-rec':>11s} {'rec share':>9s}  "
    head += f"{'bare':>6s} {'no-rec':>13s} {'out':>13s} {'rrd':>6s} {'of out':>5s}"
    print(head)
    for path in args.scenario or DEFAULT:
        print(_measure(hydrosim.load(ROOT / path), path, args.repeats, not args.no_cli, exe), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
