"""Closed-loop cost against bare MuJoCo, measured side by side in one run (not a test).

    python benchmarks/bench_closed_loop.py [--repeats 7] [--scenario scenarios/three_joint_demo.toml]

For each scenario (default: the three-joint demo on ideal actuators, and the hydraulic elbow with both
valve-controlled cylinders): physics steps per second of the full closed loop (controllers in MuJoCo's control
callback, actuators, trace rows; no recording, no files), and of bare ``mj_step`` on the same compiled
model and physics step with the controls left constant and no callback. The two are interleaved, run
``--repeats`` times, and the medians and their ratio are printed (the machine is shared and noisy:
compare ratios, not absolute rates). Also the real-time factor (simulated s per wall s) of the loop.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import mujoco

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import hydrosim  # noqa: E402
from hydrosim.simulation import Simulation, build_model  # noqa: E402

DEFAULT = ["scenarios/three_joint_demo.toml", "scenarios/elbow_hydraulic_sine.toml"]


def bare_steps_per_s(scenario, n_steps: int) -> float:
    model = build_model(scenario)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    t0 = time.perf_counter()
    mujoco.mj_step(model, data, n_steps)
    return n_steps / (time.perf_counter() - t0)


def loop_steps_per_s(scenario) -> tuple[float, float]:
    sim = Simulation(scenario)
    t0 = time.perf_counter()
    trace = sim.run()
    wall = time.perf_counter() - t0
    n_steps = round(scenario.duration / scenario.physics_dt)
    assert trace.status == "complete", trace.message
    return n_steps / wall, scenario.duration / wall


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--scenario", action="append", help="scenario file(s) (default: the three-joint demo)")
    args = p.parse_args(argv)
    print(f"mujoco {mujoco.__version__}; {args.repeats} interleaved repeats; medians")
    print(f"{'scenario':28s} {'loop steps/s':>13s} {'bare steps/s':>13s} {'ratio':>7s} {'real-time x':>12s}")
    for path in args.scenario or DEFAULT:
        sc = hydrosim.load(ROOT / path if not Path(path).is_absolute() else path)
        n = round(sc.duration / sc.physics_dt)
        loop, bare, rtf = [], [], []
        for _ in range(args.repeats):
            rate, factor = loop_steps_per_s(sc)
            loop.append(rate)
            rtf.append(factor)
            bare.append(bare_steps_per_s(sc, n))
        ml, mb = statistics.median(loop), statistics.median(bare)
        print(f"{sc.name:28s} {ml:13.0f} {mb:13.0f} {mb / ml:6.2f}x {statistics.median(rtf):11.1f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
