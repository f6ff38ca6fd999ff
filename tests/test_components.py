"""Nothing registered does nothing: every registered component (fault kinds, actuator kinds, laws, the observer,
the sensor options) changes the run it is put in, against the same run without it; the fault table refuses a
kind the pipeline cannot run; the pipeline dispatches a measurement fault whatever its code."""

from __future__ import annotations

import dataclasses
import itertools
from pathlib import Path

import numpy as np
import pytest

import controllers
import hydrosim
from hydrosim.core import pipeline
from hydrosim.core.actuators import ACTUATORS
from hydrosim.core.components import fault_kinds
from hydrosim.core.components.dispatch import chain
from hydrosim.core.components.fault_kinds import FaultContext, FaultKind
from hydrosim.core.simulation import Simulation

ROOT = Path(__file__).resolve().parents[1]
ELBOW = ROOT / "scenarios" / "elbow_hydraulic_sine.toml"
START = 0.2  # s: when each component's fault window opens
MODEL_GAINS = {"lam": 20.0, "J": 2.0, "B": 0.5}


def md_doc(joint: dict, duration: float = 0.6) -> dict:
    """A 1-DOF mass-damper on an ideal torque motor tracking a sine, with a model-based law (smc)."""
    base = {"controller": "smc", "gains": MODEL_GAINS, "reference": {"kind": "sine", "amplitude": 0.5, "omega": 3.0}}
    return {"name": "components", "duration": duration, "physics_dt": 1e-3, "seed": 5,
            "plant": {"model": "mass_damper", "J": 2.0, "B": 0.5}, "joints": {"link": {**base, **joint}}}


def run(sc):
    tr = Simulation(sc).run()
    assert tr.status == "complete", tr.message
    return tr


def md_run(joint: dict):
    return run(hydrosim.from_dict(md_doc(joint)))


def elbow_run(overrides: dict):
    return run(hydrosim.load(ELBOW, {"duration": 0.6, **overrides}))


# the runs a fault kind may be put in: (joint, the context its declaration judges, a run with the given faults)
CONTEXTS = (
    ("link", FaultContext("link", "torque", controllers.REGISTRY["smc"], "mass_damper"),
     lambda faults: md_run({"faults": faults})),
    ("elbow", None, lambda faults: elbow_run({"joints.elbow.faults": faults})),
)


def elbow_context() -> FaultContext:
    sc = hydrosim.load(ELBOW)
    j = sc.joint("elbow")
    return FaultContext("elbow", j.actuator.kind, j.controller_cls, sc.data()["plant"]["model"],
                        j.actuator.params.get("hydraulics"))


def a_value(decl: FaultKind, ctx: FaultContext) -> dict:
    """The kind's declared example, else a value inside its declared bounds (and its other keys off their
    defaults)."""
    if decl.example:
        return dict(decl.example)
    out = {key: 1.5 * default for key, default in decl.keys.items()}
    if decl.value is None:
        return out
    b = decl.bounds(ctx)
    if b.get("integer"):
        v = 3
    elif "maximum" in b:
        v = 0.5 * b["maximum"]
    elif b.get("minimum", 0.0) >= 1.0:
        v = 3.0 * b["minimum"]
    else:
        v = 0.05
    return {**out, "value": v}


def placement(decl: FaultKind):
    """The first run the kind may be put in: (joint, context, run function)."""
    for joint, ctx, fn in CONTEXTS:
        ctx = ctx or elbow_context()
        if decl.requires is None or decl.requires(ctx) is None:
            return joint, ctx, fn
    raise AssertionError(f"no test run accepts the fault kind {decl.kind}")


_baselines: dict[str, object] = {}


@pytest.mark.parametrize("kind", list(fault_kinds.table()))
def test_every_fault_kind_changes_the_column_it_declares(kind):
    decl = fault_kinds.get(kind)
    joint, ctx, fn = placement(decl)
    if joint not in _baselines:
        _baselines[joint] = fn([])
    without = _baselines[joint]
    with_it = fn([{"kind": kind, "start": START, **a_value(decl, ctx)}])
    k0 = int(np.searchsorted(without.t, START - 1e-12))
    assert 0 < k0 < len(without.t)
    column = with_it.col(joint, decl.changes)  # the declared column exists
    before = without.col(joint, decl.changes)
    # nothing before the window opens, a change after it in the column the kind declares
    np.testing.assert_array_equal(column[:k0], before[:k0])
    assert np.any(column[k0:] != before[k0:]), f"{kind}: {joint}/{decl.changes} unchanged"
    logged = with_it.col(joint, f"fault_0_{kind}")
    assert np.all(logged[:k0] == 0.0) and np.all(logged[k0:] != 0.0)


def test_every_actuator_kind_changes_the_applied_torque():
    options = {"servo_motor": {"time_constant": 0.01}}  # its defaults are the ideal torque motor's
    runs = {kind: run(hydrosim.load(ROOT / "scenarios" / "elbow_step.toml", {
        "duration": 0.3, "joints.elbow.actuator": {"kind": kind, **options.get(kind, {})}})) for kind in ACTUATORS}
    for a, b in itertools.combinations(runs, 2):
        assert np.any(runs[a].col("elbow", "applied") != runs[b].col("elbow", "applied")), (a, b)


def differs(a, b) -> bool:
    """Whether two traces differ: in their columns, or in a column's values."""
    return sorted(a.columns) != sorted(b.columns) or any(np.any(a.columns[c] != b.columns[c]) for c in a.columns)


def test_every_law_gives_its_own_run():
    """Every law changes the run: its command, or (the spo observer run as a law: zero torque) its signals."""
    def gains(law):  # the model-based laws derive theirs from lam, J, B; pid's defaults command 0 N m
        if law == "pid":
            return {"kp": 40.0, "kd": 2.0}
        fields = {f.name for f in dataclasses.fields(controllers.REGISTRY[law].Gains)}
        return MODEL_GAINS if "J" in fields else {}

    runs = {law: md_run({"controller": law, "gains": gains(law)}) for law in controllers.REGISTRY}
    for a, b in itertools.combinations(runs, 2):
        assert differs(runs[a], runs[b]), (a, b)


def test_the_observer_and_the_sensor_options_change_the_run():
    plain = md_run({})
    observed = md_run({"observer": {"lam": 30.0, "J": 2.0, "B": 0.5}})
    obs = [c for c in observed.columns if c.startswith("link/obs_")]
    assert obs and not any(c.startswith("link/obs_") for c in plain.columns)
    # its estimate of the position follows the joint
    assert np.ptp(observed.col("link", "obs_x1_hat")) > 0.1
    assert np.max(np.abs(observed.col("link", "obs_x1_hat") - observed.col("link", "q"))) < 1e-2
    np.testing.assert_array_equal(observed.col("link", "u"), plain.col("link", "u"))  # it watches, never acts
    for joint, column in (({"sensor": {"noise_sd": 1e-3}}, "y"), ({"sensor": {"quantization": 1e-2}}, "y"),
                          ({"computation_delay": 2}, "applied")):
        changed = md_run(joint)
        assert np.any(changed.col("link", column) != plain.col("link", column)), joint


# -- the table refuses what the pipeline cannot run -------------------------------------------------------------
def fake(**changes) -> FaultKind:
    base = FaultKind("sensor_fake", 99, "sensor", "measurement", "y", {}, per_sample=lambda on, y, *a: y + 1.0)
    return dataclasses.replace(base, **changes)


@pytest.mark.parametrize("changes, why", [
    ({"per_sample": None}, "needs its compiled per_sample function"),
    ({"stage": "edge", "acts": "actuator", "per_sample": None}, "needs its switch function"),
    ({"stage": "command"}, "acts on the measurement"),
    ({"code": 3}, "code 3 is taken"),
    ({"kind": "sensor_bias"}, "registered already"),
    ({"stage": "somewhere"}, "stage must be one of"),
    ({}, "the table is closed"),  # well-formed, but the compiled dispatchers are composed already
])
def test_a_kind_the_pipeline_cannot_run_is_refused(changes, why):
    before = dict(fault_kinds.table())
    with pytest.raises(ValueError, match=why):
        fault_kinds.register(fake(**changes))
    assert fault_kinds.table() == before


def test_a_measurement_fault_is_dispatched_whatever_its_code(monkeypatch):
    """The bug this table fixes: the sensor-fault loop skipped every code above the torque limit's."""
    def plus_one(on, y, spec, state, ring, draws):
        return y + 1.0 if on else y

    kinds = [(k.code, k.per_sample) for k in fault_kinds.kinds(stage="measurement")] + [(20, plus_one)]
    monkeypatch.setattr(pipeline, "measurement_fault", chain(kinds, 6, default=1))
    fs = np.zeros((2, len(pipeline.FAULT_SPEC)))
    fs[0] = pipeline.FAULT_SPEC.pack(code=20, stage=fault_kinds.STAGE_MEASUREMENT, start=0.0, end=1.0, value=0.0,
                                     log_value=1.0, ring=0.0, ring_size=0.0)
    fs[1] = pipeline.FAULT_SPEC.pack(code=fault_kinds.get("sensor_bias").code, stage=fault_kinds.STAGE_MEASUREMENT,
                                     start=0.0, end=1.0, value=0.25, log_value=0.25, ring=0.0, ring_size=0.0)
    fst, ring, draws = np.zeros((2, len(pipeline.FAULT_STATE))), np.zeros(1), np.zeros((2, 1))
    sensor_faults = getattr(pipeline.sensor_faults, "py_func", pipeline.sensor_faults)
    assert sensor_faults(0.5, 1.0, 0, 2, fs, fst, ring, draws) == 2.25
    assert sensor_faults(1.5, 1.0, 0, 2, fs, fst, ring, draws) == 1.0  # both windows closed


def test_a_code_no_kind_has_is_an_error():
    link = chain([(0, lambda on, y, spec, state: y)], 4, default=1)
    assert link(0.0, True, 2.0, None, None) == 2.0
    with pytest.raises(ValueError, match="no registered kind"):
        link(7.0, True, 2.0, None, None)


def test_the_validator_reads_the_table():
    """Each kind's keys are the table's: its value's bounds and its own keys."""
    for decl in fault_kinds.table().values():
        _joint, ctx, _fn = placement(decl)
        doc = md_doc({}) if ctx.joint == "link" else None
        if doc is None:
            continue
        bad = {"kind": decl.kind, "start": 0.1, **a_value(decl, ctx)}
        if decl.value is None:
            bad["value"] = 1.0  # a kind without a value refuses one
        else:
            b = decl.bounds(ctx)
            bad["value"] = (b.get("minimum", b.get("exclusive_minimum", 0.0)) - 1.0) if b else "x"
        doc["joints"]["link"]["faults"] = [bad]
        with pytest.raises(hydrosim.InputError, match=r"faults\[0\]"):
            hydrosim.from_dict(doc)


def test_an_actuator_kind_the_pipeline_cannot_run_is_refused():
    from hydrosim.core.actuators import base, torque

    decl = torque.DECLARATION
    before = base.kinds()
    torque2 = type("Torque2", (torque.TorqueActuator,), {"kind": "torque2"})
    for changes, why in (({"command": None}, "command function is missing"),
                         ({"code": 1}, "code 1 is taken"),
                         ({"kind": "torque"}, "registered already"),
                         ({"record": torque.command}, "records them"),
                         ({"kind": "fake", "code": 9}, "cls must be its Actuator subclass"),
                         ({"kind": "torque2", "code": 9, "cls": torque2},
                          "the table is closed")):
        with pytest.raises(ValueError, match=why):
            base.register(dataclasses.replace(decl, **changes))
    assert base.kinds() == before
    assert [k.kind for k in before] == list(ACTUATORS)


def test_the_composed_pipeline_is_cached_a_second_process_compiles_nothing():
    """The dispatch chains are inlined into the cached loop: a new process loads it and compiles nothing."""
    import subprocess
    import sys

    code = ("import hydrosim; from hydrosim.core import pipeline as pl; "
            "hydrosim.run(hydrosim.from_dict({'name': 'c', 'duration': 0.01, 'physics_dt': 1e-3, "
            "'plant': {'model': 'mass_damper', 'J': 1.0, 'B': 0.5}, 'joints': {'link': {'controller': 'pid'}}})); "
            "s = getattr(pl.advance, 'stats', None); "
            "print(0 if s is None else sum(s.cache_misses.values()), 0 if s is None else sum(s.cache_hits.values()))")
    md_run({"controller": "pid", "gains": {"kp": 40.0}})  # this process compiled (or loaded) the loop: it is cached
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT,
                         timeout=600).stdout.split()
    if pipeline.JIT:
        assert out == ["0", "1"]


def test_no_component_imports_the_pipeline():
    import ast

    for path in sorted((ROOT / "hydrosim" / "core").glob("[ac]*/*.py")) + [ROOT / "hydrosim/core/faults.py"]:
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            assert not any(n.startswith("hydrosim.core.pipeline") for n in names), path


@pytest.mark.parametrize("name", ["elbow_hydraulic_sine", "circuit/elbow_relief_stall", "faults/sensor_faults",
                                  "three_joint_demo", "paper_spo_sine"])
def test_a_runs_memory_footprint_is_computed_from_the_layouts(name):
    """footprint() (layouts and scenario, nothing built) is the bytes of every array the run then allocates."""
    from hydrosim.core.program import Program, footprint

    sc = hydrosim.load(name, {"duration": 0.3})
    sim = Simulation(sc)
    expected = footprint(sim)
    sim.start()  # reset and build the run's arrays (not advanced)
    prog = sim.program
    got = {a: getattr(prog, a).nbytes for a in Program.ARRAYS}
    assert {a: expected[a] for a in Program.ARRAYS} == got
    assert expected["total"] == sum(got.values()) > 0


@pytest.mark.parametrize("names", [("error",), ("u",), ("a", "a")])
def test_a_controller_whose_signals_clash_with_the_traces_columns_is_bad_input(names):
    """A law's signals are trace columns <joint>/<name>: one named like the joint's own columns (or twice) is
    refused before the run (it once broke the trace's assembly with a KeyError)."""
    from controllers.base import Controller

    class Clashing(Controller):
        name = "clashing"
        signal_names = names

        def reset(self, t0, y0, y_dot0=0.0):
            pass

        def update(self, t, y, xd, xd_dot, xd_ddot, y_dot=0.0):
            return 0.0

    sc = hydrosim.from_dict(md_doc({"controller": "pid", "gains": {"kp": 1.0}}, duration=0.01))
    with pytest.raises(hydrosim.InputError, match=r"controllers\.link: expected a controller whose signal names"):
        Simulation(sc, {"link": Clashing()})
