"""Real-time serving over localhost (not a test): round-trip latency percentiles and deadline misses.

    python benchmarks/bench_serve.py [--duration 5] [--out docs/performance/serve.json]

Runs `hydrosim serve elbow_step --external elbow` (1 kHz here: the elbow's control_dt set to 1 ms) with the
bundled example client (scenarios/serve_client.py) for ``--duration`` s of real time, once without and once
with the recording, and prints the server's counts: round trip (measurement sent -> command received)
p50/p90/p99/max in microseconds, commands on time / missing, deadline misses per period.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from tests_support import free_port  # noqa: E402


def one(duration: float, record: bool) -> dict:
    port = free_port()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "served"
        cmd = [sys.executable, "-m", "hydrosim.cli", "serve", "elbow_step", "--external", "elbow", "--bind",
               f"127.0.0.1:{port}", "--out", str(out), "--set", f"duration={duration}",
               "--set", "joints.elbow.control_dt=0.001"] + ([] if record else ["--no-record"])
        server = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        server.stderr.readline()  # "listening on ..."
        subprocess.run([sys.executable, str(ROOT / "scenarios" / "serve_client.py"), "--address",
                        f"127.0.0.1:{port}"], check=True, capture_output=True)
        server.communicate(timeout=600)
        metrics = json.loads((out / "metrics.json").read_text())
    s = metrics["serve"]
    s["deadline_miss_rate"] = s["deadline_misses"] / max(1, s["periods"])
    s["missing_rate"] = s["commands_missing"] / max(1, s["periods"])
    return s


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=5.0)
    p.add_argument("--out")
    args = p.parse_args(argv)
    res = {"duration_s": args.duration, "rate_hz": 1000, "without_recording": one(args.duration, False),
           "with_recording": one(args.duration, True)}
    for k in ("without_recording", "with_recording"):
        s = res[k]
        print(f"{k}: {s['periods']} periods, round trip us {s['round_trip_us']}, missing {s['missing_rate']:.2%}, "
              f"deadline misses {s['deadline_miss_rate']:.2%}")
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
