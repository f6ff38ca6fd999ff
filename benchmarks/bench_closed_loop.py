"""Closed-loop cost against bare MuJoCo, measured side by side in one run (not a test).

    python benchmarks/bench_closed_loop.py [--repeats 7] [--out docs/performance/closed_loop.json]

What is measured (medians of interleaved repeats; the machine is shared and noisy: read ratios):

- ``ratios``: for each scenario, the whole closed loop (``Simulation.run``: the sample pipeline with its laws,
  sensors, actuators and trace rows, building the trace; no recording, no files) against bare ``mj_step`` of the
  same steps on the same compiled model from the same initial state (benchmarks/paired.py), measured in
  alternating pairs: the median of the per-pair ratios, their quartiles, the load; and the loop's real-time
  factor (simulated s per wall s).
- ``faults``: a fault scenario against the same scenario with its faults removed (alternating pairs, the median
  of the per-pair ratios).
- ``python_controller``: a user's Python controller class on one joint (the elbow of elbow_step, every 2 ms)
  against the bundled PID there: the added wall time per sample of that joint.
- ``split``: where a physics step of the hydraulic elbow goes: MuJoCo (``mj_step1`` + ``mj_step2`` in a
  compiled loop), the valve-cylinder steps (the compiled step on the run's own inputs, shoulder and elbow),
  the laws (the compiled law calls on the run's own measurements) and the rest (sensors, actuator mapping,
  trace rows, the trace's assembly: the run less the three, within each round, then the median).

With ``--out`` the figures are written as JSON (docs/performance.md is generated from it by
``benchmarks/write_docs.py``).
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import hydrosim  # noqa: E402
from controllers import kernels  # noqa: E402
from controllers.base import Controller  # noqa: E402
from controllers.jit import JIT, jit  # noqa: E402
from hydrosim.core import pipeline  # noqa: E402
from hydrosim.core.actuators import servo_valve  # noqa: E402
from hydrosim.core.hydraulics.kernel import O_FORCE  # noqa: E402
from hydrosim.core.simulation import Simulation  # noqa: E402
from hydrosim.core.timer import timer_off  # noqa: E402

sys.path.insert(0, str(ROOT / "benchmarks"))
from paired import cpu, initial_data, paired_run_over_bare  # noqa: E402

RATIO_SCENARIOS = {"spo_torque": "benchmarks/spo_torque.toml", "three_joint_demo": "scenarios/three_joint_demo.toml",
                   "elbow_hydraulic_sine": "scenarios/elbow_hydraulic_sine.toml",
                   "elbow_hydraulic_sine_power_unit": "scenarios/circuit/elbow_hydraulic_sine_power_unit.toml"}
FAULT_SCENARIO = "scenarios/faults/sensor_faults.toml"


def run_wall(scenario, controllers=None) -> float:
    sim = Simulation(scenario, controllers)
    t0 = time.perf_counter()
    trace = sim.run()
    wall = time.perf_counter() - t0
    assert trace.status == "complete", trace.message
    return wall


class PythonPID(Controller):
    """The bundled PID's law as a user would write it in Python (velocity feedback off, filtered D)."""

    name = "python_pid"
    signal_names = ("p_term", "i_term", "d_term")

    def __init__(self, gains, dt):
        super().__init__()
        self.g, self.dt = gains, dt

    def reset(self, t0, y0, y_dot0=0.0):
        self.i = self.d = 0.0
        self.e_prev = None

    def update(self, t, y, xd, xd_dot, xd_ddot, y_dot=0.0):
        g = self.g
        e = xd - y
        de = 0.0 if self.e_prev is None else e - self.e_prev
        self.d = (g.tf * self.d + g.kd * de) / (g.tf + self.dt)
        self.e_prev = e
        self.i += self.dt * e
        self.publish(p_term=g.kp * e, i_term=g.ki * self.i, d_term=self.d)
        return g.kp * e + g.ki * self.i + self.d


@jit
def _mujoco_only(m_ptr, d_ptr, n):
    for _ in range(n):
        pipeline.mj_step1(m_ptr, d_ptr)
        pipeline.mj_step2(m_ptr, d_ptr)


@jit
def _valve_only(VS, VC, dt, y, v, x):
    f = 0.0
    for k in range(y.shape[0]):
        f += servo_valve.valve_step(VS, VC, dt, y[k], v[k], x[k])[O_FORCE]
    return f


@jit
def _laws_only(law, P, X, SIG, y, ref, refd, refdd, yd):
    u = 0.0
    for k in range(y.shape[0]):
        u += kernels.law_update(law, P, X, SIG, y[k], ref[k], refd[k], refdd[k], yd[k])
    return u


def cost_split(path: str, repeats: int) -> dict:
    """Per physics step, microseconds: total, MuJoCo, hydraulics, laws, rest (medians)."""
    sc = hydrosim.load(ROOT / path)
    n = round(sc.duration / sc.physics_dt)
    totals, mj, hy, laws, rest = [], [], [], [], []
    sim = Simulation(sc)
    trace = sim.run()
    for rep in range(repeats + 1):  # the first round warms (compiles) the timed functions and is dropped
        sim = Simulation(sc)
        t0 = time.perf_counter()
        trace = sim.run()
        totals.append((time.perf_counter() - t0) / n)
        start = initial_data(sim)  # the run's initial state (benchmarks/paired.py)
        t0 = time.perf_counter()
        with timer_off():
            _mujoco_only(sim.model._address, start._address, n)
        mj.append((time.perf_counter() - t0) / n)
        t_h = t_l = 0.0
        for j in sc.joints:
            act = sim.actuators[j.name]
            every = j.steps_per_sample
            if act.kind == "servo_valve":
                act.reset(sim.model, sim.data)
                vs, vc = (a.copy() for a in act.cylinder.storage)
                # the run's piston states and spool commands, repeated over the physics steps of each row
                y = np.repeat(trace.col(j.name, "piston_pos"), 1)
                v = np.repeat(trace.col(j.name, "piston_vel"), 1)
                x = np.repeat(trace.col(j.name, "spool_cmd"), 1)
                t0 = time.perf_counter()
                _valve_only(vs, vc, sc.physics_dt, y, v, x)
                t_h += (time.perf_counter() - t0) * (n / len(y))
            ctrl = sim.controllers[j.name]
            law = kernels.LAWS[ctrl.kernel]
            rows = slice(None, None, every)
            p, xs, sig = ctrl.params.copy(), np.zeros(max(1, ctrl.state.size)), np.zeros(max(1, len(ctrl.signal_names)))
            cols = [np.ascontiguousarray(trace.col(j.name, c)[rows]) for c in ("y", "ref", "ref_d", "ref_dd", "qd")]
            t0 = time.perf_counter()
            _laws_only(law, p, xs, sig, *cols)
            t_l += time.perf_counter() - t0
        if rep == 0:
            totals.pop(), mj.pop()
            continue
        hy.append(t_h / n)
        laws.append(t_l / n)
        rest.append(totals[-1] - mj[-1] - hy[-1] - laws[-1])  # within the round (the parts back to back)
    med = {k: statistics.median(v) * 1e6 for k, v in (("total", totals), ("mujoco", mj), ("hydraulics", hy),
                                                       ("laws", laws), ("rest", rest))}
    med["real_time_factor"] = 1e6 * sc.physics_dt / med["total"]
    return {k: round(v, 3) for k, v in med.items()}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--pairs", type=int, default=21, help="run/bare pairs per scenario for the ratios")
    p.add_argument("--out", help="write the figures to this JSON file")
    args = p.parse_args(argv)
    out: dict = {"machine": f"{platform.machine()} ({cpu()}), {platform.python_version()}, mujoco {mujoco.__version__}",
                 "compiled": JIT, "repeats": args.repeats, "pairs": args.pairs, "ratios": {}}
    print(f"mujoco {mujoco.__version__}; compiled pipeline: {JIT}; ratios: medians of {args.pairs} run/bare pairs; "
          f"the rest: {args.repeats} interleaved repeats, medians")
    print(f"{'scenario':24s} {'loop steps/s':>13s} {'bare steps/s':>13s} {'ratio':>7s} {'real-time x':>12s}")
    for name, path in RATIO_SCENARIOS.items():
        sc = hydrosim.load(ROOT / path)
        r = paired_run_over_bare(sc, args.pairs)
        out["ratios"][name] = {"loop_steps_per_s": r["loop_steps_per_s"],
                               "bare_steps_per_s": round(1e6 / r["bare_us_per_step"]), **r}
        print(f"{name:24s} {r['loop_steps_per_s']:13.0f} {1e6 / r['bare_us_per_step']:13.0f} {r['ratio']:6.2f}x "
              f"{r['real_time_factor']:11.1f}x  (quartiles {r['ratio_quartiles'][0]:.2f}-{r['ratio_quartiles'][1]:.2f},"
              f" load {r['load'][0]:.2f}-{r['load'][1]:.2f})")

    sc = hydrosim.load(ROOT / FAULT_SCENARIO)
    clean = sc.replace({f"joints.{j.name}.faults": [] for j in sc.joints if j.faults})
    run_wall(sc), run_wall(clean)
    with_f, without, pair_ratios = [], [], []
    for _ in range(max(args.repeats, args.pairs)):  # alternating pairs: the median of the per-pair ratios
        with_f.append(run_wall(sc))
        without.append(run_wall(clean))
        pair_ratios.append(with_f[-1] / without[-1])
    ratio = statistics.median(pair_ratios)
    out["faults"] = {"scenario": FAULT_SCENARIO, "with_faults_s": round(statistics.median(with_f), 4),
                     "without_s": round(statistics.median(without), 4), "ratio": round(ratio, 3)}
    print(f"faults: {FAULT_SCENARIO} {ratio:.2f}x the same scenario without its faults")

    sc = hydrosim.load(ROOT / "scenarios/elbow_step.toml")
    joint = sc.joint("elbow")
    n_samples = round(sc.duration / joint.control_dt)
    run_wall(sc, {"elbow": PythonPID(joint.gains, joint.control_dt)})
    py, bundled = [], []
    for _ in range(args.repeats):
        py.append(run_wall(sc, {"elbow": PythonPID(joint.gains, joint.control_dt)}))
        bundled.append(run_wall(sc))
    per_sample = (statistics.median(py) - statistics.median(bundled)) / n_samples * 1e6
    out["python_controller"] = {"scenario": "scenarios/elbow_step.toml", "joint": "elbow", "samples": n_samples,
                                "python_s": round(statistics.median(py), 4),
                                "bundled_s": round(statistics.median(bundled), 4),
                                "us_per_sample": round(per_sample, 2)}
    print(f"a Python controller on the elbow of elbow_step: +{per_sample:.1f} us per sample "
          f"({statistics.median(py):.3f} s against {statistics.median(bundled):.3f} s for the bundled PID)")

    split = cost_split("scenarios/elbow_hydraulic_sine.toml", args.repeats)
    out["split"] = {"scenario": "scenarios/elbow_hydraulic_sine.toml", "us_per_physics_step": split}
    print("hydraulic elbow, per physics step (us): " + ", ".join(f"{k} {v:.2f}" for k, v in split.items()))
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(out, indent=2) + "\n")
        print(f"written: {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
