"""What writing the outputs (trace.parquet, recording.rrd) adds to a run, measured side by side (not a test).

    python benchmarks/bench_outputs.py [--repeats 9] [--scenario PATH ...]

Per scenario, interleaved ``--repeats`` times, medians of wall times:

In one warm process (imports and JIT caches done), ``hydrosim.run_scenario``:
- ``bare``: no output directory (the simulation and the metrics);
- ``helper``: ``out=DIR``, the default: rows streamed to the writer's helper process during the run
  (:mod:`hydrosim.writer`);
- ``inline``: ``out=DIR`` with ``HYDROSIM_WRITER=inline``: everything written after the run, in-process.

The whole command line, a fresh process each time (what a user waits for):
- ``cli bare``: ``hydrosim run`` with the output writer replaced by one that writes nothing;
- ``cli``: ``hydrosim run SCENARIO --out DIR`` as shipped;
- ``cli inline``: the same with ``HYDROSIM_WRITER=inline``.

"added" is (x - bare) / bare. Target (issue 6): at most 10 %.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import hydrosim  # noqa: E402
from hydrosim import writer  # noqa: E402

DEFAULT = ["scenarios/three_joint_demo.toml", "scenarios/elbow_hydraulic_sine.toml", "benchmarks/spo_torque.toml"]

# `hydrosim run` exactly, but with a RunWriter that writes nothing: the command line's own cost
_NULL_CLI = """
import sys
from pathlib import Path
import hydrosim.api

class NullWriter:
    streaming = False
    def __init__(self, run_dir, *, record=True):
        self.run_dir = Path(run_dir)
    def send(self, rows):
        pass
    def finish(self, scenario, trace, metrics):
        return self.run_dir
    def abort(self):
        pass

hydrosim.api.RunWriter = NullWriter
from hydrosim.cli import main
sys.exit(main(sys.argv[1:]))
"""


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def _process(args: list[str], env: dict | None = None) -> float:
    t0 = time.perf_counter()
    subprocess.run(args, check=True, capture_output=True, env=env)
    return time.perf_counter() - t0


def _inline_run(sc, out) -> None:
    os.environ[writer.ENV] = "inline"
    try:
        hydrosim.run_scenario(sc, out=out)
    finally:
        del os.environ[writer.ENV]


_FINISH: list[tuple[float, dict]] = []  # per helper run: (time in RunWriter.finish, the helper's timings)


def _timed_finish(real):
    def finish(self, *args):
        t0 = time.perf_counter()
        out = real(self, *args)
        _FINISH.append((time.perf_counter() - t0, dict(self.helper_timings)))
        return out

    return finish


def _measure(sc, path: str, repeats: int, cli: bool, exe: str, inline_env: dict) -> str:
    """One scenario's line of the table."""
    for warm in (lambda: hydrosim.run_scenario(sc, out=tempfile.mkdtemp() + "/warm"),
                 lambda: _inline_run(sc, tempfile.mkdtemp() + "/warm")):
        warm()  # imports, JIT caches, the helper's first run
    times: dict[str, list[float]] = {k: [] for k in ("bare", "helper", "inline", "cli0", "cli", "clii")}
    run = ["run", str(ROOT / path), "--out"]
    finish: list[tuple[float, dict]] = []
    for _ in range(repeats):
        times["bare"].append(_timed(lambda: hydrosim.run_scenario(sc)))
        _FINISH.clear()
        times["helper"].append(_timed(lambda: hydrosim.run_scenario(sc, out=tempfile.mkdtemp() + "/run")))
        finish.extend(_FINISH)
        times["inline"].append(_timed(lambda: _inline_run(sc, tempfile.mkdtemp() + "/run")))
        if cli:
            times["cli0"].append(_process([sys.executable, "-c", _NULL_CLI, *run, tempfile.mkdtemp() + "/r"]))
            times["cli"].append(_process([exe, *run, tempfile.mkdtemp() + "/r"]))
            times["clii"].append(_process([exe, *run, tempfile.mkdtemp() + "/r"], env=inline_env))
    med = {k: statistics.median(v) for k, v in times.items() if v}

    def cell(key: str, base: str) -> str:
        return f"{med[key]:6.3f} {100 * (med[key] - med[base]) / med[base]:+5.0f}%"

    line = f"{sc.name:22s} {med['bare']:6.3f} {cell('helper', 'bare')} {cell('inline', 'bare')}"
    if cli:
        line += f" {med['cli0']:9.3f} {cell('cli', 'cli0')} {cell('clii', 'cli0')}"
    waits = [f for f, _ in finish]
    closes = [h.get("close_log_s", 0.0) + h.get("close_files_s", 0.0) for _, h in finish if h]
    if waits:
        line += (f"\n{'':22s} helper runs: {1e3 * statistics.median(waits):.1f} ms in finish (the helper's close: "
                 f"{1e3 * statistics.median(closes) if closes else float('nan'):.1f} ms), the rest of the added time "
                 f"during the run (handing the chunks over, and sharing the machine with the helper)")
    return line


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=9)
    p.add_argument("--scenario", action="append")
    p.add_argument("--no-cli", action="store_true", help="only the in-process measures")
    args = p.parse_args(argv)
    exe = str(Path(sys.executable).with_name("hydrosim"))
    inline_env = dict(os.environ, **{writer.ENV: "inline"})
    writer.RunWriter.finish = _timed_finish(writer.RunWriter.finish)
    writer.prestart()
    print(f"{args.repeats} interleaved repeats; medians (s); added = (x - bare) / bare")
    head = f"{'scenario':22s} {'bare':>6s} {'helper':>13s} {'inline':>13s}"
    if not args.no_cli:
        head += f" {'cli bare':>9s} {'cli':>13s} {'cli inline':>13s}"
    print(head)
    for path in args.scenario or DEFAULT:
        print(_measure(hydrosim.load(ROOT / path), path, args.repeats, not args.no_cli, exe, inline_env), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
