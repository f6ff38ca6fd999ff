"""Real-time serving over localhost (not a test): round-trip latency percentiles and deadline misses.

    python benchmarks/bench_serve.py [--duration 5] [--out docs/performance/serve.json]

Runs `hydrosim serve elbow_step --external elbow` (1 kHz here: the elbow's control_dt set to 1 ms) with the
bundled example client (scenarios/serve_client.py) for ``--duration`` s of real time, once without and once
with the recording, and once more (without) under a flood of 5,000 stray datagrams a second from another
address, and prints the server's counts: round trip (measurement sent -> command received)
p50/p90/p99/max in microseconds, commands on time, periods held (``missing_rate``: periods held / periods,
docs/serving.md), deadline misses per period, and the load average.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from tests_support import free_port  # noqa: E402


def _flood(port: int, stop: threading.Event, sent: list) -> None:
    """About 5 kHz of stray datagrams from another address: 10 every 2 ms, until ``stop``."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        while not stop.is_set():
            for _ in range(10):
                s.sendto(b"HSC1 flood " + bytes(20), ("127.0.0.1", port))
                sent[0] += 1
            stop.wait(0.002)


def one(duration: float, record: bool, flood: bool = False) -> dict:
    port = free_port()
    stop, sent = threading.Event(), [0]
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "served"
        cmd = [sys.executable, "-m", "hydrosim.cli", "serve", "elbow_step", "--external", "elbow", "--bind",
               f"127.0.0.1:{port}", "--out", str(out), "--set", f"duration={duration}",
               "--set", "joints.elbow.control_dt=0.001"] + ([] if record else ["--no-record"])
        server = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        server.stderr.readline()  # "listening on ..."
        flooder = threading.Thread(target=_flood, args=(port, stop, sent), daemon=True)
        if flood:
            flooder.start()
        subprocess.run([sys.executable, str(ROOT / "scenarios" / "serve_client.py"), "--address",
                        f"127.0.0.1:{port}"], check=True, capture_output=True)
        stop.set()
        server.communicate(timeout=600)
        metrics = json.loads((out / "metrics.json").read_text())
    s = metrics["serve"]
    s["held"].pop("first")  # the first hold episodes: not a figure
    s["deadline_miss_rate"] = s["deadline_misses"] / max(1, s["periods"])
    s["missing_rate"] = s["periods_held"] / max(1, s["periods"])
    s["load_average"] = os.getloadavg()[0]
    if flood:
        s["flood_sent"] = sent[0]
    return s


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=5.0)
    p.add_argument("--out")
    args = p.parse_args(argv)
    res = {"duration_s": args.duration, "rate_hz": 1000, "without_recording": one(args.duration, False),
           "with_recording": one(args.duration, True), "with_flood": one(args.duration, False, flood=True)}
    for k in ("without_recording", "with_recording", "with_flood"):
        s = res[k]
        print(f"{k}: {s['periods']} periods, round trip us {s['round_trip_us']}, held {s['missing_rate']:.2%}, "
              f"deadline misses {s['deadline_miss_rate']:.2%}, load {s['load_average']:.1f}")
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
