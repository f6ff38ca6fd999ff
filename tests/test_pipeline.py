"""The sample pipeline (hydrosim.core.pipeline): compiled and plain Python give the same traces, every component
is exercised, compiled code never goes stale, an unknown law is an error."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from tests_support import ConstantTorque

import controllers
import hydrosim
from controllers import kernels
from controllers.jit import JIT
from hydrosim.core import faults, signals
from hydrosim.core.actuators import ACTUATORS
from hydrosim.core.scenario import INTEGRATORS
from hydrosim.core.simulation import Simulation

ROOT = Path(__file__).resolve().parents[1]
SC = ROOT / "scenarios"
BUNDLED = sorted(p for p in SC.rglob("*.toml") if "sweeps" not in p.parts) + [ROOT / "benchmarks" / "spo_torque.toml"]
UNIT = {"name": "unit", "duration": 1.0, "physics_dt": 1e-3, "seed": 3,
        "plant": {"model": "mass_damper", "J": 2.0, "B": 0.5}}
SENSOR_FAULTS = [{"kind": "sensor_noise", "start": 0.1, "end": 0.3, "value": 1e-3},
                 {"kind": "sensor_quantization", "start": 0.2, "end": 0.6, "value": 2e-3},
                 {"kind": "sensor_stuck", "start": 0.35, "end": 0.4},
                 {"kind": "sensor_dropout", "start": 0.4, "end": 0.7, "value": 0.3},
                 {"kind": "sensor_delay", "start": 0.5, "value": 3},
                 {"kind": "sensor_bias", "start": 0.6, "value": 0.01},
                 {"kind": "torque_limit", "start": 0.3, "end": 0.8, "value": 3.0},
                 {"kind": "nominal_mismatch", "start": 0.45, "J_factor": 1.2, "B_factor": 0.8},
                 {"kind": "friction", "start": 0.55, "end": 0.9, "value": 0.2}]


def cases():
    """name -> (scenario, controller objects): every bundled scenario, then cases for the components that
    no bundled scenario uses (each at most ~2 s simulated)."""
    out = {}
    for p in BUNDLED:
        sc = hydrosim.load(p)
        out[str(p.relative_to(ROOT))] = (sc.replace({"duration": min(sc.duration, 2.0)}), {})
    out["unit_smc_rk4_sensor_faults"] = (hydrosim.from_dict({**UNIT, "integrator": "rk4", "joints": {"link": {
        "controller": "smc", "control_dt": 2e-3, "gains": {"J": 2.0, "B": 0.5, "c": 10.0, "K": 5.0, "eps_c": 0.5},
        "reference": {"kind": "ramp", "slope": 0.5, "time": 0.1, "duration": 0.5},
        "disturbance": {"kind": "chirp", "amplitude": 1.0, "omega0": 1.0, "omega1": 20.0, "duration": 1.0},
        "sensor": {"noise_sd": 1e-4, "quantization": 1e-4}, "faults": SENSOR_FAULTS}}}), {})
    out["unit_euler_pdsmc_observer"] = (hydrosim.from_dict({**UNIT, "integrator": "euler", "joints": {"link": {
        "controller": "pdsmc", "gains": {"J": 2.0, "B": 0.5, "kp": 10.0, "kd": 0.5, "K": 2.0, "eps_c": 0.2},
        "observer": {"lam": 30.0, "J": 2.0, "B": 0.5}, "computation_delay": 1,
        "reference": {"kind": "cosine", "amplitude": 0.2, "omega": 3.0},
        "disturbance": {"kind": "step", "amplitude": 1.0, "time": 0.5}}}}), {})
    out["unit_smcspo_delay_3"] = (hydrosim.from_dict({**UNIT, "joints": {"link": {
        "controller": "smcspo", "gains": {"lam": 30.0, "eps0": 1.0, "eps_c": 0.2, "J": 2.0, "B": 0.5},
        "computation_delay": 3, "reference": {"kind": "sine", "amplitude": 0.3, "omega": 4.0},
        "disturbance": {"kind": "step", "amplitude": 2.0, "time": 0.3}}}}), {})
    elbow = hydrosim.load(SC / "elbow_step.toml", {
        "duration": 1.0, "integrator": "implicit",
        "joints.elbow.actuator": {"kind": "cylinder"},
        "joints.base.actuator": {"kind": "servo_motor", "limit": 500.0, "time_constant": 0.01},
        "joints.shoulder.actuator": {"kind": "servo_valve"}, "joints.shoulder.controller": "hold",
        "joints.shoulder.faults": [{"kind": "spool_saturation", "start": 0.3, "end": 0.7, "value": 0.2}],
        "joints.elbow.observer": {"lam": 30.0, "J": 303.0, "B": 15355.0},
        "joints.base.controller": "spo", "joints.base.gains": {"lam": 20.0, "J": 100.0, "B": 0.0},
        "joints.shoulder.sensor": {"noise_sd": 1e-4, "quantization": 1e-5}})
    out["arm_cylinder_servo_motor_spo"] = (elbow, {})
    out["arm_python_controller"] = (hydrosim.load(SC / "elbow_step.toml", {"duration": 0.5}),
                                    {"elbow": ConstantTorque(2000.0)})
    # the power unit's options no bundled scenario uses: a relief poppet, the oil off its reference
    # temperature, the spool's dead band and hysteresis
    out["arm_circuit_poppet_hot_imperfect_valve"] = (hydrosim.load(SC / "circuit" / "elbow_relief_stall.toml", {
        "duration": 1.5, "hydraulics.relief_time_constant": 0.005, "hydraulics.oil_temperature": 333.15,
        "joints.elbow.actuator": {"kind": "servo_valve", "dead_band": 0.01, "hysteresis": 0.005}}), {})
    return out


def covered(all_cases) -> dict[str, set]:
    """The components the cases use, by registry."""
    seen: dict[str, set] = {k: set() for k in ("laws", "actuators", "faults", "signals", "integrators", "extras",
                                               "supplies", "pumps")}

    def signal_kinds(doc):
        if isinstance(doc, dict):
            seen["signals"].add(doc.get("kind", "constant"))
            for term in doc.get("terms", []):
                signal_kinds(term)

    for sc, objects in all_cases.values():
        seen["integrators"].add(sc.integrator)
        hyd = sc.hydraulics
        seen["supplies"].add(hyd.supply)
        if not hyd.ideal:
            seen["pumps"].add(hyd.pump)
            if hyd.relief_time_constant > 0:
                seen["extras"].add("relief_poppet")
            if hyd.oil_temperature != hyd.reference_temperature:
                seen["extras"].add("oil_temperature")
        for j in sc.joints:
            valve = j.actuator.params.get("hydraulics") if j.actuator.kind == "servo_valve" else None
            if valve is not None and valve.dead_band > 0:
                seen["extras"].add("dead_band")
            if valve is not None and valve.hysteresis > 0:
                seen["extras"].add("hysteresis")
        doc = sc.data()
        for j in sc.joints:
            seen["laws"].add("python" if j.name in objects else j.controller)
            seen["actuators"].add(j.actuator.kind)
            seen["faults"].update(f.kind for f in j.faults)
            jd = doc["joints"][j.name]
            for key in ("reference", "disturbance"):
                signal_kinds(jd.get(key))
            if j.observer_gains is not None:
                seen["extras"].add("observer")
            if j.sensor.noise_sd > 0:
                seen["extras"].add("noise")
            if j.sensor.quantization > 0:
                seen["extras"].add("quantization")
            if len({jj.control_dt for jj in sc.joints}) > 1:
                seen["extras"].add("multirate")
            if j.computation_delay:
                seen["extras"].add("computation_delay")
    return seen


def test_the_cases_cover_every_registered_component():
    seen = covered(cases())
    assert set(controllers.REGISTRY) | {"python"} <= seen["laws"]
    assert set(ACTUATORS) <= seen["actuators"]
    assert set(faults.kinds()) <= seen["faults"]
    assert set(signals.KINDS) <= seen["signals"]
    assert set(INTEGRATORS) <= seen["integrators"]
    assert {"observer", "noise", "quantization", "multirate", "computation_delay"} <= seen["extras"]
    assert {"ideal", "power_unit"} <= seen["supplies"] and {"fixed", "compensated"} <= seen["pumps"]
    assert {"relief_poppet", "oil_temperature", "dead_band", "hysteresis"} <= seen["extras"]


def dump(out_dir: str) -> None:
    """Run every case here and save its trace (the subprocess side of the comparison)."""
    for name, (sc, objects) in cases().items():
        tr = Simulation(sc, objects).run()
        np.savez(Path(out_dir) / (name.replace("/", "__") + ".npz"), t=tr.t, body_pos=tr.body_pos,
                 body_quat=tr.body_quat, status=np.array(tr.status), **{"c:" + k: v for k, v in tr.columns.items()})


@pytest.mark.slow
@pytest.mark.skipif(not JIT, reason="numba is not installed: only the plain path exists")
def test_compiled_and_plain_python_give_bit_identical_traces(tmp_path):
    env = {**os.environ, "HYDROSIM_NO_JIT": "1"}
    code = f"import sys; sys.path.insert(0, {str(ROOT / 'tests')!r}); import test_pipeline; " \
           f"test_pipeline.dump({str(tmp_path)!r})"
    subprocess.run([sys.executable, "-c", code], env=env, check=True, cwd=tmp_path, timeout=900)
    all_cases = cases()
    for name, (sc, objects) in all_cases.items():
        sim = Simulation(sc, objects)
        assert sim.compiled
        tr = sim.run()
        ref = np.load(tmp_path / (name.replace("/", "__") + ".npz"))
        assert tr.status == str(ref["status"]) == "complete", name
        np.testing.assert_array_equal(tr.t, ref["t"], err_msg=name)
        np.testing.assert_array_equal(tr.body_pos, ref["body_pos"], err_msg=name)
        np.testing.assert_array_equal(tr.body_quat, ref["body_quat"], err_msg=name)
        assert sorted(tr.columns) == sorted(k[2:] for k in ref.files if k.startswith("c:")), name
        for col, values in tr.columns.items():
            np.testing.assert_array_equal(values, ref["c:" + col], err_msg=f"{name}: {col}")


def test_an_unknown_law_identifier_is_an_error():
    p, x, sig = np.zeros(14), np.zeros(4), np.zeros(14)
    for fn in {kernels.law_update, getattr(kernels.law_update, "py_func", kernels.law_update)}:
        with pytest.raises(ValueError, match="unknown law"):
            fn(99, p, x, sig, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert set(kernels.LAWS.values()) == {kernels.HOLD, kernels.PID, kernels.FULL_STATE, kernels.OBSERVER,
                                          kernels.SPO}


def test_a_subclass_that_overrides_update_runs_as_python():
    from hydrosim.core.program import compiled_law

    class MyPID(controllers.PID):
        def update(self, t, y, xd, xd_dot, xd_ddot, y_dot=0.0):
            return 1.0

    g = controllers.PID.Gains(kp=1.0)
    assert compiled_law(controllers.PID(g, 1e-3)) == kernels.PID
    assert compiled_law(MyPID(g, 1e-3)) is None
    assert compiled_law(ConstantTorque(1.0)) is None
    tr = hydrosim.run(hydrosim.from_dict({**UNIT, "duration": 0.05, "joints": {"link": {"controller": "pid"}}}),
                      {"link": MyPID(g, 1e-3)})
    assert np.all(tr.col("link", "u") == 1.0)


@pytest.mark.slow
@pytest.mark.skipif(not JIT, reason="numba is not installed")
def test_an_edited_kernel_takes_effect_on_the_next_run(tmp_path):
    """numba's own cache keys a function on its own file only: a changed law used to leave the cached loop
    calling the old one. Here the hold law of a copy of the package is edited between two runs."""
    for pkg in ("controllers", "hydrosim", "models"):
        shutil.copytree(ROOT / pkg, tmp_path / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    env = {**os.environ, "PYTHONPATH": str(tmp_path), "HYDROSIM_CACHE_DIR": str(tmp_path / "cache")}
    env.pop("HYDROSIM_NO_JIT", None)
    code = textwrap.dedent("""
        import hydrosim
        from hydrosim.core import pipeline
        sc = hydrosim.from_dict({"name": "h", "duration": 0.01, "physics_dt": 1e-3, "plant": {"model": "mass_damper"},
                                 "joints": {"link": {"controller": "hold"}}})
        tr = hydrosim.run(sc)
        assert hydrosim.__file__.startswith(ROOT_OF_COPY), hydrosim.__file__
        print(pipeline.JIT, tr.col("link", "u").max())
    """).replace("ROOT_OF_COPY", repr(str(tmp_path)))

    def run():
        out = subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path, capture_output=True, text=True,
                             timeout=600)
        assert out.returncode == 0, out.stderr
        return out.stdout.split()

    assert run() == ["True", "0.0"]
    assert run() == ["True", "0.0"]  # from the cache
    kernels_py = tmp_path / "controllers" / "kernels.py"
    src = kernels_py.read_text()
    assert "    if law == HOLD:\n        return 0.0\n" in src
    edited = src.replace("    if law == HOLD:\n        return 0.0\n", "    if law == HOLD:\n        return 7.5\n")
    kernels_py.write_text(edited)
    assert run() == ["True", "7.5"]
    # one directory per compiled unit and version of its sources: the edit gave the laws and the pipeline (which
    # imports them) new ones; the valve-cylinder kernel does not import the laws and kept its one
    dirs = [p.name for p in (tmp_path / "cache").glob("numba-*")]
    assert sorted(d.split("-")[2] for d in dirs) == ["controllers.kernels", "controllers.kernels",
                                                     "hydrosim.core.hydraulics.kernel",
                                                     "hydrosim.core.pipeline", "hydrosim.core.pipeline"]
