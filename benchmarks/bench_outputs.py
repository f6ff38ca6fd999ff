"""What writing recording.rrd adds to a run, in process, measured side by side (not a test).

    python benchmarks/bench_outputs.py [--repeats 9] [--scenario PATH ...] [--cli] [--json FILE]

Per scenario, in one warm process (imports and JIT caches done), interleaved ``--repeats`` times, medians of
wall times (s) of :func:`hydrosim.run_scenario`:

- ``no_rec``: ``out=DIR, record=False`` (the run, trace.parquet, metrics.json, scenario.toml);
- ``rec``: ``out=DIR`` (the same and recording.rrd); ``overhead_pct`` = 100 (rec - no_rec) / no_rec;
- ``rrd``: :func:`hydrosim.outputs.recording.write_recording` of the run's trace alone.

Sizes (deterministic): recording.rrd and trace.parquet of the run directory and their ratio. With ``--cli``,
also the whole command line in a fresh process (``hydrosim run``, with and without ``--no-record``), whose
difference is mostly Rerun's import. The JSON file holds every number printed (docs cite it, never by hand).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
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

DEFAULT = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "scenarios").glob("*.toml")) + sorted(
    str(p.relative_to(ROOT)) for p in (ROOT / "scenarios" / "faults").glob("*.toml"))


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def _process(args: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(args, check=True, capture_output=True, cwd=ROOT)  # -m hydrosim.cli: this tree's code
    return time.perf_counter() - t0


def measure(path: str, repeats: int, cli: bool) -> dict:
    sc = hydrosim.load(ROOT / path)
    warm = Path(tempfile.mkdtemp()) / "warm"
    trace = hydrosim.run_scenario(sc, out=warm).trace  # imports, JIT caches
    times: dict[str, list[float]] = {k: [] for k in ("no_rec", "rec", "rrd", "cli", "cli_no_rec")}
    exe = [sys.executable, "-m", "hydrosim.cli", "run", str(ROOT / path), "--out"]
    for _ in range(repeats):
        times["no_rec"].append(_timed(lambda: hydrosim.run_scenario(sc, out=tempfile.mkdtemp() + "/r",
                                                                     record=False)))
        times["rec"].append(_timed(lambda: hydrosim.run_scenario(sc, out=tempfile.mkdtemp() + "/r")))
        times["rrd"].append(_timed(lambda: write_recording(tempfile.mkdtemp() + "/recording.rrd", trace)))
        if cli:
            times["cli"].append(_process([*exe, tempfile.mkdtemp() + "/r"]))
            times["cli_no_rec"].append(_process([*exe, tempfile.mkdtemp() + "/r", "--no-record"]))
    med = {k: statistics.median(v) for k, v in times.items() if v}
    rrd, parquet = (warm / "recording.rrd").stat().st_size, (warm / "trace.parquet").stat().st_size
    out = {"scenario": path, "rows": len(trace), "median_s": med,
           "overhead_pct": 100.0 * (med["rec"] - med["no_rec"]) / med["no_rec"],
           "recording_bytes": rrd, "parquet_bytes": parquet, "size_ratio": rrd / parquet}
    if cli:
        out["cli_overhead_pct"] = 100.0 * (med["cli"] - med["cli_no_rec"]) / med["cli_no_rec"]
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=9)
    p.add_argument("--scenario", action="append")
    p.add_argument("--cli", action="store_true", help="also the command line, a fresh process each time")
    p.add_argument("--json", default=str(ROOT / "docs" / "performance" / "outputs.json"))
    args = p.parse_args(argv)
    print(f"{args.repeats} interleaved repeats; medians (s); overhead = (rec - no_rec) / no_rec")
    print(f"{'scenario':42s} {'rows':>6s} {'no_rec':>7s} {'rec':>7s} {'rrd':>7s} {'overhead':>8s} {'rrd/parquet':>11s}")
    rows = []
    for path in args.scenario or DEFAULT:
        r = measure(path, args.repeats, args.cli)
        m = r["median_s"]
        line = (f"{path:42s} {r['rows']:6d} {m['no_rec']:7.3f} {m['rec']:7.3f} {m['rrd']:7.3f} "
                f"{r['overhead_pct']:+7.0f}% {r['size_ratio']:11.2f}")
        if args.cli:
            line += f"  cli {m['cli']:.2f} s vs {m['cli_no_rec']:.2f} s ({r['cli_overhead_pct']:+.0f}%)"
        print(line, flush=True)
        rows.append(r)
    doc = {"command": "python benchmarks/bench_outputs.py " + " ".join(argv if argv is not None else sys.argv[1:]),
           "repeats": args.repeats, "machine": {"cpus": os.cpu_count(), "python": platform.python_version()},
           "scenarios": rows,
           "max_overhead_pct": max(r["overhead_pct"] for r in rows),
           "max_size_ratio": max(r["size_ratio"] for r in rows)}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    print(f"max overhead {doc['max_overhead_pct']:+.0f}%, max rrd/parquet {doc['max_size_ratio']:.2f}; "
          f"written {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
