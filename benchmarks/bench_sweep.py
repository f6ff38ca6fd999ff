"""Sweep throughput on 1 against 2 process-pool workers, measured side by side in one run (not a test).

    python benchmarks/bench_sweep.py [--repeats 5] [--draws 40] [--duration 3.0]

The sweep: the paper's unit-plant sine scenario (scenarios/paper_spo_sine.toml) shortened to
``--duration`` s, ``--draws`` Monte Carlo draws of the plant's J and B, SMCSPO and PDSMCSPO: 2 x draws
cases. It runs once to warm up (the forkserver, imports), then ``--repeats`` times on 1 worker and on 2
workers, interleaved, on the default executor (:func:`hydrosim.studies.sweep.process_pool`), without summary.md
and plots. Per worker count it prints the cases per second over the execution (first submission to last
result, including the pool's start; median and best of the repeats) and end to end (the whole
:func:`hydrosim.studies.sweep.run_sweep` call: reading and validating the sweep file, executing, writing
results.parquet; median), then the 2-worker / 1-worker ratios.

The default, 80 cases of 3 s (about 10 s on one worker), is small beside the bundled sweeps (800 cases);
with fewer cases the pool's start weighs more (``--draws 12``: 24 cases, ~3 s).

Alongside, interleaved, the hardware's own scaling ("bare"): the same cases split into 1 or 2 slices,
each run in a loop by one process of the same pool, started beforehand (no per-case futures, results or
files). The sweep's efficiency is its ratio over the bare ratio: what the sweep machinery loses, apart
from the machine.

The machine may be shared. So that a ratio can be read, each run also measures from /proc the CPU time
of its worker processes (``cpu/case``: constant when the cases do not slow each other down) and the CPU
the rest of the machine used meanwhile (``others``, in CPUs), and the time the hypervisor took from this
virtual machine's CPUs (``steal``, in CPUs): with 2 cores, 2 workers can only reach 2x when both are
near 0.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hydrosim.studies.sweep import load_sweep, process_pool, run_case, run_sweep  # noqa: E402

SWEEP = """
name = "bench_sweep"
scenario = "{scenario}"
joint = "link"
controllers = ["smcspo", "pdsmcspo"]
seed = 1
samples = {draws}
[overrides]
"duration" = {duration}
[mc."plant.J"]
dist = "uniform"
low = 0.7
high = 1.3
[mc."plant.B"]
dist = "uniform"
low = 0.0
high = 10.0
"""

TICK = os.sysconf("SC_CLK_TCK")


def machine_busy_s() -> tuple[float, float]:
    """CPU seconds the machine's CPUs have been busy (guest) and stolen by the hypervisor, from /proc/stat."""
    with open("/proc/stat") as f:
        fields = [int(x) for x in f.readline().split()[1:]]
    busy = fields[0] + fields[1] + fields[2] + fields[5] + fields[6]  # user nice system irq softirq
    return busy / TICK, fields[7] / TICK  # steal


def process_cpu_s(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as f:
        parts = f.read().rsplit(")", 1)[1].split()
    return (int(parts[11]) + int(parts[12])) / TICK  # utime + stime


def _busy(seconds: float) -> int:
    time.sleep(seconds)
    return 1


def run_slice(payloads) -> int:
    """Run cases one after the other in this process (the bare measurement)."""
    for p in payloads:
        assert run_case(p)["status"] == "complete"
    return len(payloads)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--draws", type=int, default=40)
    p.add_argument("--duration", type=float, default=3.0, help="simulated s per case")
    args = p.parse_args(argv)
    n = 2 * args.draws
    runs: dict[int, list[dict]] = {1: [], 2: []}
    bare: dict[int, list[float]] = {1: [], 2: []}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench_sweep.toml"
        path.write_text(SWEEP.format(scenario=(ROOT / "scenarios" / "paper_spo_sine.toml").as_posix(),
                                     draws=args.draws, duration=args.duration), encoding="utf-8")

        def once(workers: int, tag: str) -> dict:
            ex = process_pool(workers)
            (busy0, steal0), parent0 = machine_busy_s(), process_cpu_s(os.getpid())
            try:
                res = run_sweep(path, out=Path(tmp) / f"out_{tag}", executor=ex, report=False)
                pids = list(getattr(ex, "_processes", {}) or {})
                worker_cpu = sum(process_cpu_s(pid) for pid in pids)
                (busy1, steal1), parent1 = machine_busy_s(), process_cpu_s(os.getpid())
            finally:
                ex.shutdown(wait=True)
            assert res.ran == n and res.counts == {"complete": n}, res.counts
            others = (busy1 - busy0) - worker_cpu - (parent1 - parent0)
            return {"rate": n / res.run_wall_s, "rate_e2e": n / res.wall_s, "cpu_per_case": worker_cpu / n,
                    "others": max(0.0, others) / res.wall_s, "steal": (steal1 - steal0) / res.wall_s}

        spec = load_sweep(path)
        payloads = [c.payload(spec) for c in spec.cases()]

        def bare_once(workers: int) -> float:
            with process_pool(workers) as ex:
                # every worker started before the clock starts (a busy task each makes the pool start them all)
                assert sum(f.result() for f in [ex.submit(_busy, 0.3) for _ in range(workers)]) == workers
                t0 = time.perf_counter()
                futures = [ex.submit(run_slice, payloads[i::workers]) for i in range(workers)]
                assert sum(f.result() for f in futures) == n
                return n / (time.perf_counter() - t0)

        once(2, "warmup")
        bare_once(2)
        for r in range(args.repeats):
            for workers in (1, 2):
                bare[workers].append(bare_once(workers))
                runs[workers].append(once(workers, f"{workers}_{r}"))
    load = os.getloadavg()
    print(f"sweep: {n} cases of {args.duration:g} s simulated (unit-plant sine, SMCSPO and PDSMCSPO); "
          f"{args.repeats} interleaved repeats; {os.cpu_count()} CPUs; load average now "
          f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    print(f"{'workers':>7s} {'cases/s median':>15s} {'best':>7s} {'end-to-end':>11s} {'cpu/case':>9s} "
          f"{'others':>7s} {'steal':>6s}")
    summary = {}
    for w, rs in runs.items():
        med = statistics.median(r["rate"] for r in rs)
        best = max(r["rate"] for r in rs)
        e2e = statistics.median(r["rate_e2e"] for r in rs)
        summary[w] = (med, best, e2e)
        print(f"{w:7d} {med:15.2f} {best:7.2f} {e2e:11.2f} {statistics.median(r['cpu_per_case'] for r in rs):8.3f}s "
              f"{statistics.median(r['others'] for r in rs):6.2f} {statistics.median(r['steal'] for r in rs):6.2f}")
    (m1, b1, e1), (m2, b2, e2) = summary[1], summary[2]
    print(f"ratio 2/1 workers: {m2 / m1:.2f}x (medians), {b2 / b1:.2f}x (best), {e2 / e1:.2f}x (end to end)")
    bm1, bm2 = statistics.median(bare[1]), statistics.median(bare[2])
    print(f"bare (same cases, a loop per process): {bm1:.2f} and {bm2:.2f} cases/s, ratio {bm2 / bm1:.2f}x; "
          f"sweep efficiency {m2 / m1 / (bm2 / bm1):.2f} (sweep ratio / bare ratio, medians)")
    pairs = zip(runs[1], runs[2], strict=True)
    print("per run (workers: cases/s, others' CPUs, steal): "
          + "; ".join(f"{w}: {r['rate']:.2f}, {r['others']:.2f}, {r['steal']:.2f}"
                      for pair in pairs for w, r in zip((1, 2), pair, strict=True)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
