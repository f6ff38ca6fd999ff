"""A headless scenario script: the elbow step under three PID gain sets, through the Python API.

Run it with ``python scenarios/elbow_gain_study.py [--out DIR] [--no-record]``. It loads the bundled
``elbow_step.toml``, overrides the elbow's proportional and derivative gains (the same path as
``hydrosim run --set``), runs each case, writes each run's outputs under DIR (default
``runs/elbow_gain_study/``) and prints a table of settling time, overshoot and peak torque.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import hydrosim

HERE = Path(__file__).resolve().parent
CASES = {"soft": (3.0e4, 3.0e3), "nominal": (6.0e4, 6.0e3), "stiff": (1.2e5, 1.2e4)}  # kp N m/rad, kd N m s/rad


def main(argv=None) -> dict[str, dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="runs/elbow_gain_study")
    parser.add_argument("--no-record", action="store_true")
    args = parser.parse_args(argv)
    base = hydrosim.load(HERE / "elbow_step.toml")
    results = {}
    for name, (kp, kd) in CASES.items():
        scenario = base.replace({"name": f"elbow_step_{name}", "joints.elbow.gains.kp": kp,
                                 "joints.elbow.gains.kd": kd})
        result = hydrosim.run_scenario(scenario, out=Path(args.out) / name, record=not args.no_record)
        results[name] = result.metrics["joints"]["elbow"]
    print(f"{'case':8s} {'settling s':>10s} {'overshoot %':>11s} {'u_peak N m':>10s}")
    for name, m in results.items():
        settle = "-" if m["settling_time_s"] is None else f"{m['settling_time_s']:.3f}"
        print(f"{name:8s} {settle:>10s} {m['overshoot_pct']:11.2f} {m['u_peak']:10.4g}")
    return results


if __name__ == "__main__":
    main()
