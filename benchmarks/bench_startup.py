"""Start-up and compile costs of the command line: what a user waits for before and around a simulation.

    python benchmarks/bench_startup.py --repeats 5 --out docs/performance/startup.json [--suite]

Each command is a real ``hydrosim`` process (``python -m hydrosim.cli``), repeated and interleaved; the medians of
wall and CPU time (user + sys of the child) are reported with the machine's load average, since wall time on a
shared machine says more about the neighbours than about hydrosim. Measured:

- ``--version``, ``list`` and a bad input (an unknown gain in a bundled scenario): exit before any simulation;
- ``run three_joint_demo --no-record`` with a warm cache: the run's own wall time (``simulated in``), the
  writing of its run directory (timed apart, in a fresh process) and the rest of the command;
- the first compile: ``python -m hydrosim.precompile`` on an empty cache directory (once);
- an edit of a comment in ``hydrosim/cli.py`` (in a copy of the package), then the same run: nothing recompiles;
- with ``--suite``: ``pytest -q -m "not slow"`` (``make check``) and ``pytest -q`` (``make test``), once each;
  without it, the suite's figures already in ``--out`` are kept (``suite_command`` says which run measured them).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _timed(cmd: list[str], env: dict | None = None, cwd: Path | None = None) -> tuple[float, float, str]:
    """Wall and CPU (user + sys of the child) seconds of one process, and its stdout."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    out = subprocess.run(cmd, env={**os.environ, **(env or {})}, cwd=cwd or ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, out.stdout + out.stderr


def _median(rows: list[tuple[float, float]]) -> dict:
    return {"wall_s": round(statistics.median(r[0] for r in rows), 3),
            "cpu_s": round(statistics.median(r[1] for r in rows), 3)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", type=Path)
    ap.add_argument("--suite", action="store_true", help="also time the quick suite and the whole suite (minutes)")
    args = ap.parse_args()
    py = [sys.executable, "-m", "hydrosim.cli"]
    out_dir = Path(tempfile.mkdtemp(prefix="hydrosim-bench-startup-"))
    commands = {
        "version": py + ["--version"],
        "list": py + ["list"],
        "bad_input": py + ["run", "elbow_step", "--set", "joints.elbow.gains.kpp=4"],
        "run_demo_no_record": py + ["run", "three_joint_demo", "--no-record", "--force", "--out", str(out_dir / "d")],
    }
    subprocess.run(commands["run_demo_no_record"], cwd=ROOT, capture_output=True)  # a warm cache
    loads = [os.getloadavg()[0]]
    rows: dict[str, list] = {k: [] for k in commands}
    sim_s: list[float] = []
    for _ in range(args.repeats):
        for name, cmd in commands.items():
            wall, cpu, text = _timed(cmd)
            rows[name].append((wall, cpu))
            if name == "run_demo_no_record":
                sim_s.append(float(re.search(r"simulated in ([0-9.]+) s", text).group(1)))
        loads.append(os.getloadavg()[0])
    result = {"command": " ".join(["python benchmarks/bench_startup.py"] + sys.argv[1:]),
              "repeats": args.repeats, "load_average": [round(x, 2) for x in loads],
              "machine": f"{os.cpu_count()} cores", "commands": {k: _median(v) for k, v in rows.items()}}
    demo = result["commands"]["run_demo_no_record"]
    demo["simulation_wall_s"] = round(statistics.median(sim_s), 3)
    # writing the run directory as the command does it, in a fresh process (pyarrow.parquet imported cold)
    code = ("import time, tempfile, hydrosim; from hydrosim.outputs.rundir import write_run; "
            "r = hydrosim.run_scenario(hydrosim.load('three_joint_demo'), record=False); t0 = time.perf_counter(); "
            "write_run(tempfile.mkdtemp() + '/d', r.scenario, r.trace, r.metrics, record=False); "
            "print(time.perf_counter() - t0)")
    writes = [float(_timed([sys.executable, "-c", code])[2].split()[-1]) for _ in range(args.repeats)]
    demo["writing_wall_s"] = round(statistics.median(writes), 3)
    demo["outside_simulation_wall_s"] = round(demo["wall_s"] - demo["simulation_wall_s"], 3)
    demo["outside_simulation_and_writing_wall_s"] = round(demo["outside_simulation_wall_s"] - demo["writing_wall_s"], 3)

    # the first compile, on an empty cache
    cold = out_dir / "cold-cache"
    wall, cpu, _ = _timed([sys.executable, "-m", "hydrosim.precompile"], env={"HYDROSIM_CACHE_DIR": str(cold)})
    result["first_compile"] = {"wall_s": round(wall, 1), "cpu_s": round(cpu, 1)}

    # an edited comment in the command line of a copy of the package, then the demo: what recompiles
    copy = out_dir / "copy"
    for pkg in ("controllers", "hydrosim", "models", "scenarios"):
        shutil.copytree(ROOT / pkg, copy / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    env = {"PYTHONPATH": str(copy), "HYDROSIM_CACHE_DIR": str(out_dir / "edit-cache")}
    run = [sys.executable, "-m", "hydrosim.cli", "run", "three_joint_demo", "--no-record", "--force", "--out",
           str(out_dir / "e")]
    _timed(run, env=env, cwd=copy)  # compiles once into this cache
    cli = copy / "hydrosim" / "cli.py"
    cli.write_text(cli.read_text() + "\n# an edited comment\n")
    wall, cpu, text = _timed(run, env=env, cwd=copy)
    result["edit_cli_comment_then_run"] = {"wall_s": round(wall, 2), "cpu_s": round(cpu, 2),
                                           "compiled": "compiling the pipeline" in text}
    if args.suite:
        for name, cmd in (("make_check", ["-m", "not slow"]), ("make_test", [])):
            wall, cpu, text = _timed([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *cmd])
            summary = [line for line in text.splitlines() if re.search(r"\d+ (passed|failed)", line)][-1]
            counts = {k: int(v) for v, k in re.findall(r"(\d+) (passed|failed|errors?|skipped)", summary)}
            result[name] = {"wall_s": round(wall, 1), "cpu_s": round(cpu, 1),
                            "load_average": round(os.getloadavg()[0], 2),
                            "tests": sum(v for k, v in counts.items() if k != "skipped"), **counts}
    elif args.out is not None and args.out.exists():  # the suite's figures of an earlier --suite run are kept
        before = json.loads(args.out.read_text())
        kept = {k: before[k] for k in ("make_check", "make_test") if k in before}
        if kept:
            result.update(kept)
            result["suite_command"] = before.get("suite_command", before.get("command", ""))
    shutil.rmtree(out_dir, ignore_errors=True)
    text = json.dumps(result, indent=2) + "\n"
    if args.out:
        args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
