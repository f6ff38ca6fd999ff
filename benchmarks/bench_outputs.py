"""What writing recording.rrd adds to a run, measured side by side (not a test).

    python benchmarks/bench_outputs.py [--repeats 7] [--scenario PATH ...] [--cli] [--json FILE]
    python benchmarks/bench_outputs.py --writers [--repeats 7] [--scenario PATH ...]   # forked vs fresh writer

Per scenario, in one warm process (imports and JIT caches done), interleaved ``--repeats`` times, medians of
wall times (s) of :func:`hydrosim.run_scenario`:

- ``no_rec``: ``out=DIR, record=False`` (the run, trace.parquet, metrics.json, scenario.toml);
- ``rec``: ``out=DIR`` (the same and recording.rrd); ``overhead_pct`` = 100 (rec - no_rec) / no_rec;
- ``rrd``: :func:`hydrosim.outputs.recording.write_recording` of the run's trace alone.

Sizes (deterministic): recording.rrd and trace.parquet of the run directory and their ratio. With ``--cli``,
also the whole command line in a fresh process (``hydrosim run``, with and without ``--no-record``) for every
scenario (``cli_overhead_pct`` from the medians, ``cli_pair_overhead_pct`` the median of the repeats' ratios, the
CPU time with the writer's, the load; target <= +15 % each); always for the README's demo (``cli`` in the JSON
file: target <= +15 %), with the CPU time of the command and its children and the medians of its phases
(benchmarks/cli_phases.py, interleaved repeats of their own).

``per_value`` (the demo's trace): the in-process cost per logged value of
:func:`hydrosim.outputs.recording.writing.write_here` against Rerun's own ``send_columns`` of the same arrays
(``rr.Scalars.columns``, ``rr.Transform3D.columns`` and ``rr.LineStrips3D.columns`` of exactly the series,
poses and cylinders the recording logs,
captured through :func:`hydrosim.outputs.recording.series.log_trace`), each a whole file (stream, save,
disconnect), side by side in this process, in CPU seconds of the process (all its threads). The cost per value
is the slope between the whole trace and its first quarter: what each further logged value costs, the fixed
parts (the stored layout, properties, events, opening the file) cancelling; those are reported too
(``fixed_s``), and the ratio of the whole files (``whole_ratio``). Target: slope ratio <= 1.5.
The JSON file holds every number printed (docs cite it, never by hand).

``--writers``: only, per scenario (default :data:`WRITERS_DEFAULT`), the whole ``hydrosim run`` without the
recording, with it as it is written (the writer forked from the command, hydrosim/outputs/recording/forking.py)
and with the writer a fresh interpreter (the command with ``fork_writer`` made to refuse), interleaved, written
to docs/performance/writers.json.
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
import uuid
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(1, str(ROOT / "benchmarks"))

import hydrosim  # noqa: E402
from hydrosim.outputs.recording import write_recording  # noqa: E402

DEMO = "scenarios/three_joint_demo.toml"
#: the whole command with a recording at most this much over ``--no-record`` (issue 27)
CLI_TARGET_PCT = 15.0

DEFAULT = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "scenarios").glob("*.toml")) + sorted(
    str(p.relative_to(ROOT)) for p in (ROOT / "scenarios" / "faults").glob("*.toml"))


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def _cpu(fn) -> float:
    """CPU time of this process over ``fn`` (every thread: Rerun encodes and writes in its own), robust to the
    load of a shared machine, which wall time is not."""
    t0 = time.process_time()
    fn()
    return time.process_time() - t0


def _process(args: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(args, check=True, capture_output=True, cwd=ROOT)  # -m hydrosim.cli: this tree's code
    return time.perf_counter() - t0


def measure(path: str, repeats: int, cli: bool) -> dict:
    """One scenario in process (and with ``cli``, its whole command: ``cli_*``; the two kinds of command run one
    after the other in each repeat, in alternating order, so that both meet the same regimes of the machine)."""
    sc = hydrosim.load(ROOT / path)
    warm = Path(tempfile.mkdtemp()) / "warm"
    trace = hydrosim.run_scenario(sc, out=warm).trace  # imports, JIT caches
    times: dict[str, list[float]] = {k: [] for k in ("no_rec", "rec", "rrd", "cli", "cli_no_rec")}
    cpu: dict[str, list[float]] = {"cli": [], "cli_no_rec": []}
    loads = []
    exe = [sys.executable, "-m", "hydrosim.cli", "run", str(ROOT / path), "--out"]
    if cli:
        _process([*exe, tempfile.mkdtemp() + "/r"])  # warm caches (this scenario's compiled dispatch)
    for i in range(repeats):
        times["no_rec"].append(_timed(lambda: hydrosim.run_scenario(sc, out=tempfile.mkdtemp() + "/r",
                                                                     record=False)))
        times["rec"].append(_timed(lambda: hydrosim.run_scenario(sc, out=tempfile.mkdtemp() + "/r")))
        times["rrd"].append(_timed(lambda: write_recording(tempfile.mkdtemp() + "/recording.rrd", trace)))
        if cli:
            loads.append(os.getloadavg()[0])
            for kind in (("cli", "cli_no_rec") if i % 2 == 0 else ("cli_no_rec", "cli")):
                extra = ["--no-record"] if kind == "cli_no_rec" else []
                wall, used, _ = _command_cpu([*exe, tempfile.mkdtemp() + "/r", *extra])
                times[kind].append(wall)
                cpu[kind].append(used)
    med = {k: statistics.median(v) for k, v in times.items() if v}
    rrd, parquet = (warm / "recording.rrd").stat().st_size, (warm / "trace.parquet").stat().st_size
    out = {"scenario": path, "rows": len(trace), "median_s": med,
           "overhead_pct": 100.0 * (med["rec"] - med["no_rec"]) / med["no_rec"],
           "recording_bytes": rrd, "parquet_bytes": parquet, "size_ratio": rrd / parquet}
    if cli:
        out["cli_overhead_pct"] = 100.0 * (med["cli"] - med["cli_no_rec"]) / med["cli_no_rec"]
        # the median of the repeats' own ratios: robust to the machine changing speed between repeats
        out["cli_pair_overhead_pct"] = 100.0 * (statistics.median(
            a / b for a, b in zip(times["cli"], times["cli_no_rec"], strict=True)) - 1.0)
        out["cli_cpu_s"] = {"rec": statistics.median(cpu["cli"]), "no_rec": statistics.median(cpu["cli_no_rec"])}
        out["cli_load_avg_1m"] = {"min": min(loads), "median": statistics.median(loads), "max": max(loads)}
    return out


class _Spy:
    """A stand-in RecordingStream that keeps the temporal arrays a recording logs: (entity, times, values)."""

    def __init__(self) -> None:
        self.scalars: list = []
        self.poses: list = []
        self.strips: list = []

    def log(self, *args, **kwargs) -> None:
        pass

    def send_columns(self, path, indexes, columns) -> None:
        import pyarrow.compute as pc

        times = np.asarray(indexes[0].times)
        cols = list(columns)
        names = [str(c.component_descriptor().component) for c in cols]
        if names == ["Scalars:scalars"]:
            flat = pc.list_flatten(cols[0].as_arrow_array()).to_numpy(zero_copy_only=False)
            self.scalars.append((path, times, flat.reshape(len(times), -1)))
        elif "Transform3D:translation" in names:
            arrays = {n: pc.list_flatten(pc.list_flatten(c.as_arrow_array())).to_numpy(zero_copy_only=False)
                      for n, c in zip(names, cols, strict=True)}
            self.poses.append((path, times, arrays["Transform3D:translation"].reshape(-1, 3),
                               arrays["Transform3D:quaternion"].reshape(-1, 4)))
        elif names == ["LineStrips3D:strips"]:
            flat = pc.list_flatten(pc.list_flatten(pc.list_flatten(cols[0].as_arrow_array())))
            self.strips.append((path, times, flat.to_numpy(zero_copy_only=False).reshape(len(times), -1, 2, 3)))


def _values(spy: _Spy) -> int:
    return (sum(v.size for _, _, v in spy.scalars) + sum(t.size + q.size for _, _, t, q in spy.poses)
            + sum(v.size for _, _, v in spy.strips))


def _rerun_own(path: str, spy: _Spy) -> None:
    import rerun as rr

    from hydrosim.outputs.recording.writing import release_streams

    rec = rr.RecordingStream("bench", recording_id=str(uuid.uuid4()))
    rec.save(path)
    for entity, times, values in spy.scalars:
        rec.send_columns(entity, indexes=[rr.TimeColumn("sim_time", duration=times)],
                         columns=rr.Scalars.columns(scalars=values))
    for entity, times, trans, quat in spy.poses:
        rec.send_columns(entity, indexes=[rr.TimeColumn("sim_time", duration=times)],
                         columns=rr.Transform3D.columns(translation=trans, quaternion=quat))
    for entity, times, strips in spy.strips:
        m, k = strips.shape[:2]
        rec.send_columns(entity, indexes=[rr.TimeColumn("sim_time", duration=times)],
                         columns=rr.LineStrips3D.columns(strips=list(strips.reshape(m * k, 2, 3))).partition([k] * m))
    rec.disconnect()
    rec = None
    release_streams()


def per_value(repeats: int) -> dict:
    """The in-process cost per logged value of write_here against Rerun's send_columns of the same arrays."""
    from hydrosim.outputs.recording.context import run_context
    from hydrosim.outputs.recording.series import log_trace
    from hydrosim.outputs.recording.writing import write_here

    r = hydrosim.run_scenario(hydrosim.load(ROOT / DEMO))
    ctx = run_context(r.scenario)
    cases = {"quarter": r.trace.rows(0, len(r.trace) // 4), "whole": r.trace}
    spies, times = {}, {f"{k}_{w}": [] for k in cases for w in ("ours", "rerun")}
    for key, tr in cases.items():
        spies[key] = _Spy()
        log_trace(spies[key], tr, context=ctx)
        write_here(tempfile.mkdtemp() + "/w.rrd", tr, scenarios=ctx)  # warm
    for _ in range(repeats):
        for key, tr in cases.items():
            d = tempfile.mkdtemp()
            times[f"{key}_ours"].append(_cpu(lambda d=d, tr=tr: write_here(d + "/ours.rrd", tr, scenarios=ctx)))
            times[f"{key}_rerun"].append(_cpu(lambda d=d, key=key: _rerun_own(d + "/rerun.rrd", spies[key])))
    med = {k: statistics.median(v) for k, v in times.items()}
    n = {k: _values(s) for k, s in spies.items()}
    dv = n["whole"] - n["quarter"]
    slope = {w: (med[f"whole_{w}"] - med[f"quarter_{w}"]) / dv for w in ("ours", "rerun")}
    return {"scenario": DEMO, "values": n, "median_s": med,
            "ns_per_value": {w: 1e9 * v for w, v in slope.items()}, "ratio": slope["ours"] / slope["rerun"],
            "fixed_s": {w: med[f"quarter_{w}"] - slope[w] * n["quarter"] for w in ("ours", "rerun")},
            "whole_ratio": med["whole_ours"] / med["whole_rerun"]}


def _command_cpu(args: list[str]) -> tuple[float, float, str]:
    """(wall s, CPU s of the command and the children it waited for, e.g. the recording's writer, stderr)."""
    import resource

    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(args, check=True, capture_output=True, cwd=ROOT, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime), proc.stderr


def cli_cost(path: str, repeats: int) -> dict:
    """The whole command, with and without ``--no-record``, interleaved; then the same through
    benchmarks/cli_phases.py (interleaved again): the medians of each phase, of the wall time and of the CPU time
    of the command with its children (the recording's writer)."""
    from cli_phases import PHASES, durations

    exe = [sys.executable, "-m", "hydrosim.cli", "run", str(ROOT / path), "--force", "--out"]
    probe = [sys.executable, str(ROOT / "benchmarks" / "cli_phases.py"), "run", str(ROOT / path), "--force", "--out"]
    _process([*exe, tempfile.mkdtemp() + "/r"])  # warm caches
    kinds = {"rec": [], "no_rec": ["--no-record"]}
    times: dict[str, list[float]] = {k: [] for k in kinds}
    cpu: dict[str, list[float]] = {k: [] for k in kinds}
    phases: dict[str, dict[str, list[float]]] = {k: {name: [] for name, _, _ in PHASES} for k in kinds}
    loads = []
    for _ in range(repeats):
        loads.append(os.getloadavg()[0])
        for kind, extra in kinds.items():
            wall, used, _ = _command_cpu([*exe, tempfile.mkdtemp() + "/r", *extra])
            times[kind].append(wall)
            cpu[kind].append(used)
    for _ in range(repeats):
        for kind, extra in kinds.items():
            wall, _, err = _command_cpu([*probe, tempfile.mkdtemp() + "/r", *extra])
            found = json.loads(next(line for line in err.splitlines() if line.startswith("PHASES "))[7:])
            for name, value in durations(found).items():
                phases[kind][name].append(value)
            phases[kind].setdefault("interpreter start and end", []).append(wall - found["exit"])
    med = {k: statistics.median(v) for k, v in times.items()}
    return {"scenario": path, "repeats": repeats, "median_s": med,
            "cpu_s": {k: statistics.median(v) for k, v in cpu.items()},
            "overhead_pct": 100.0 * (med["rec"] - med["no_rec"]) / med["no_rec"],
            "load_avg_1m": {"min": min(loads), "median": statistics.median(loads), "max": max(loads)},
            "phases_s": {k: {name: statistics.median(v) for name, v in ph.items()} for k, ph in phases.items()}}


# a fresh process with what the command has imported when it starts its writer (hydrosim/cli.py: the command's
# modules and the scenario loaded), which then writes the demo's recording ``repeats`` times with a forked writer
# and with a fresh interpreter, alternating; prints [kind, the writer's CPU s] for each (RUSAGE_CHILDREN: the
# writer is this process's child, waited for by stop_writer)
_WRITER_CPU = """
import json, pickle, resource, sys, tempfile
sys.path.insert(0, {root!r})
import hydrosim.cli
from hydrosim.core.scenario import load
load({scenario!r})
from hydrosim.outputs.recording import forking, sinks
trace = pickle.load(open({trace!r}, "rb"))
real, out = forking.fork_writer, []
def fresh(serve):
    return None
def forked(serve):
    writer = real(serve)
    assert writer is not None, forking.fork_refusal()
    return writer
for i in range({repeats}):
    for kind in (("forked", "fresh") if i % 2 == 0 else ("fresh", "forked")):
        forking.fork_writer = forked if kind == "forked" else fresh
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        sinks.write_recording(tempfile.mkdtemp() + "/recording.rrd", trace, scenarios=load({scenario!r}))
        sinks.stop_writer()
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        out.append([kind, after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime])
print(json.dumps(out))
"""


def writer_cpu(repeats: int) -> dict:
    """The recording writer's CPU for the demo's recording: forked from the command (what it does where a fork is
    safe, hydrosim/outputs/recording/forking.py) against a fresh interpreter (otherwise), interleaved in one fresh
    process that holds what the command holds when it starts its writer; medians and the median per-pair ratio."""
    import pickle

    trace = hydrosim.run_scenario(hydrosim.load(ROOT / DEMO)).trace
    job = Path(tempfile.mkdtemp()) / "trace.pkl"
    job.write_bytes(pickle.dumps(trace))
    code = _WRITER_CPU.format(root=str(ROOT), scenario=str(ROOT / DEMO), trace=str(job), repeats=repeats)
    load = os.getloadavg()[0]
    proc = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True, cwd=ROOT,
                          env={**os.environ, "PYTHONSAFEPATH": "1"})
    got = json.loads(proc.stdout.splitlines()[-1])
    cpu = {k: [c for kind, c in got if kind == k] for k in ("forked", "fresh")}
    return {"scenario": DEMO, "repeats": repeats, "cpu_s": {k: statistics.median(v) for k, v in cpu.items()},
            "pair_ratio": statistics.median(a / b for a, b in zip(cpu["forked"], cpu["fresh"], strict=True)),
            "load_avg_1m": {"start": load, "end": os.getloadavg()[0]}}


#: the scenarios of ``--writers`` by default (short and long runs, one joint and three)
WRITERS_DEFAULT = ["scenarios/elbow_step.toml", "scenarios/three_joint_demo.toml",
                   "scenarios/paper_spo_sine_lam20.toml", "scenarios/faults/actuator_faults.toml"]
# the real command with its writer started as a fresh interpreter (what it did before the fork, and does where a
# fork is refused): hydrosim.outputs.recording.forking.fork_writer made to refuse
_FRESH_WRITER = ("import sys; sys.path.insert(0, {root!r}); from hydrosim.outputs.recording import forking; "
                 "forking.fork_writer = lambda serve: None; from hydrosim.cli import main; "
                 "sys.exit(main(sys.argv[1:]))")


def writers(paths: list[str], repeats: int) -> dict:
    """Per scenario, the whole ``hydrosim run`` without the recording, with it (the writer forked) and with it
    written by a fresh interpreter, interleaved (the order rotated each repeat): medians, the medians of the
    repeats' own ratios to ``--no-record``, the CPU of the command with its children, the load."""
    fresh = [sys.executable, "-c", _FRESH_WRITER.format(root=str(ROOT))]
    module = [sys.executable, "-m", "hydrosim.cli"]
    arms = {"no_rec": (module, ["--no-record"]), "forked": (module, []), "fresh": (fresh, [])}
    rows = []
    for path in paths:
        _process([*module, "run", str(ROOT / path), "--out", tempfile.mkdtemp() + "/r"])  # warm caches
        wall: dict[str, list[float]] = {k: [] for k in arms}
        cpu: dict[str, list[float]] = {k: [] for k in arms}
        loads = []
        names = list(arms)
        for i in range(repeats):
            loads.append(os.getloadavg()[0])
            for kind in names[i % 3:] + names[:i % 3]:
                exe, extra = arms[kind]
                w, c, _ = _command_cpu([*exe, "run", str(ROOT / path), "--out", tempfile.mkdtemp() + "/r", *extra])
                wall[kind].append(w)
                cpu[kind].append(c)
        med = {k: statistics.median(v) for k, v in wall.items()}
        pair = {k: 100.0 * (statistics.median(a / b for a, b in zip(wall[k], wall["no_rec"], strict=True)) - 1.0)
                for k in ("forked", "fresh")}
        rows.append({"scenario": path, "median_s": med, "cpu_s": {k: statistics.median(v) for k, v in cpu.items()},
                     "overhead_pct": {k: 100.0 * (med[k] - med["no_rec"]) / med["no_rec"] for k in ("forked", "fresh")},
                     "pair_overhead_pct": pair,
                     "load_avg_1m": {"min": min(loads), "median": statistics.median(loads), "max": max(loads)}})
        r = rows[-1]
        print(f"{path:42s} no_rec {med['no_rec']:.2f} s; forked {med['forked']:.2f} s "
              f"({r['overhead_pct']['forked']:+.0f}%, per pair {pair['forked']:+.0f}%); fresh {med['fresh']:.2f} s "
              f"({r['overhead_pct']['fresh']:+.0f}%, per pair {pair['fresh']:+.0f}%); CPU {r['cpu_s']['no_rec']:.2f} / "
              f"{r['cpu_s']['forked']:.2f} / {r['cpu_s']['fresh']:.2f} s; load {r['load_avg_1m']['median']:.1f}",
              flush=True)
    return {"repeats": repeats, "machine": {"cpus": os.cpu_count(), "niceness": os.nice(0)}, "scenarios": rows}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--scenario", action="append")
    p.add_argument("--cli", action="store_true", help="also the command line, a fresh process each time")
    p.add_argument("--json", default=str(ROOT / "docs" / "performance" / "outputs.json"))
    p.add_argument("--writers", action="store_true",
                   help="only the whole command with the writer forked against a fresh interpreter (--writers-json)")
    p.add_argument("--writers-json", default=str(ROOT / "docs" / "performance" / "writers.json"))
    args = p.parse_args(argv)
    if args.writers:
        doc = writers(args.scenario or WRITERS_DEFAULT, args.repeats)
        doc["command"] = "python benchmarks/bench_outputs.py " + " ".join(argv if argv is not None else sys.argv[1:])
        Path(args.writers_json).write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
        print(f"written {args.writers_json}")
        return 0
    print(f"{args.repeats} interleaved repeats; medians (s); overhead = (rec - no_rec) / no_rec")
    print(f"{'scenario':42s} {'rows':>6s} {'no_rec':>7s} {'rec':>7s} {'rrd':>7s} {'overhead':>8s} {'rrd/parquet':>11s}")
    rows = []
    for path in args.scenario or DEFAULT:
        r = measure(path, args.repeats, args.cli)
        m = r["median_s"]
        line = (f"{path:42s} {r['rows']:6d} {m['no_rec']:7.3f} {m['rec']:7.3f} {m['rrd']:7.3f} "
                f"{r['overhead_pct']:+7.0f}% {r['size_ratio']:11.2f}")
        if args.cli:
            line += (f"  cli {m['cli']:.2f} s vs {m['cli_no_rec']:.2f} s ({r['cli_overhead_pct']:+.0f}%, per pair "
                     f"{r['cli_pair_overhead_pct']:+.0f}%; CPU {r['cli_cpu_s']['rec']:.2f} vs "
                     f"{r['cli_cpu_s']['no_rec']:.2f} s; load {r['cli_load_avg_1m']['median']:.1f})")
        print(line, flush=True)
        rows.append(r)
    cli = cli_cost(DEMO, args.repeats)
    print(f"hydrosim run {DEMO}: {cli['median_s']['rec']:.2f} s with the recording, {cli['median_s']['no_rec']:.2f} s "
          f"with --no-record ({cli['overhead_pct']:+.1f}%; target <= +15%); CPU {cli['cpu_s']['rec']:.2f} s vs "
          f"{cli['cpu_s']['no_rec']:.2f} s", flush=True)
    print(f"  {'phase (medians, s)':40s} {'rec':>7s} {'no_rec':>7s}")
    for name, value in cli["phases_s"]["rec"].items():
        print(f"  {name:40s} {value:7.3f} {cli['phases_s']['no_rec'][name]:7.3f}")
    wc = writer_cpu(args.repeats)
    print(f"the recording's writer, CPU for the demo's recording: {wc['cpu_s']['forked']:.2f} s forked from the "
          f"command, {wc['cpu_s']['fresh']:.2f} s as a fresh interpreter (per pair {wc['pair_ratio']:.2f}x)",
          flush=True)
    pv = per_value(args.repeats)
    print(f"per logged value ({pv['values']['whole']:,} values): {pv['ns_per_value']['ours']:.1f} ns (write_here) vs "
          f"{pv['ns_per_value']['rerun']:.1f} ns (Rerun's send_columns), ratio {pv['ratio']:.2f} (target <= 1.5); "
          f"fixed {pv['fixed_s']['ours'] * 1e3:.0f} ms vs {pv['fixed_s']['rerun'] * 1e3:.0f} ms", flush=True)
    load = os.getloadavg()
    doc = {"command": "python benchmarks/bench_outputs.py " + " ".join(argv if argv is not None else sys.argv[1:]),
           "repeats": args.repeats, "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                                                "load_avg_1m": load[0], "niceness": os.nice(0)},
           "scenarios": rows, "cli": cli, "writer_cpu": wc, "per_value": pv,
           "max_overhead_pct": max(r["overhead_pct"] for r in rows),
           "max_size_ratio": max(r["size_ratio"] for r in rows)}
    if args.cli:
        doc["cli_max_overhead_pct"] = max(r["cli_overhead_pct"] for r in rows)
        doc["cli_scenarios_met"] = sum(r["cli_overhead_pct"] <= CLI_TARGET_PCT for r in rows)
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    print(f"max overhead {doc['max_overhead_pct']:+.0f}%, max rrd/parquet {doc['max_size_ratio']:.2f}; "
          f"written {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
