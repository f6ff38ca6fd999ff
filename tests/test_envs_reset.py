"""What makes an environment's reset cheap changes no number: the valve's holding equilibrium solved by the
compiled solver is the plain Python one's, bit for bit, and an episode's scenario is the one loading the file
with the drawn values gives."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from tests_support import env_episode

import hydrosim
from hydrosim.core.hydraulics import equilibrium as eq
from hydrosim.core.hydraulics.physics import valve_consts

LPM = 1e-3 / 60.0


def _draws(n):
    h = hydrosim.load("elbow_hydraulic_sine").joint("elbow").actuator.params["hydraulics"]
    rng = np.random.default_rng(7)
    for _ in range(n):
        p = dataclasses.replace(h, supply_pressure=float(rng.uniform(150e5, 250e5)),
                                bulk_modulus=float(rng.uniform(0.8e9, 1.6e9)),
                                rated_flow=float(rng.uniform(20, 60) * LPM),
                                coulomb_friction=float(rng.uniform(300, 1100)),
                                viscous_friction=float(rng.uniform(1000, 3000)))
        load = float(rng.choice([rng.uniform(-20e3, 20e3), rng.uniform(-1e6, 1e6)]))  # held, or beyond reach
        yield p, load, float(rng.choice([0.0, rng.uniform(-0.05, 0.05)]))


def test_the_compiled_equilibrium_is_the_plain_pythons_bit_for_bit():
    settle, holding = eq.solvers()
    if settle is eq.settle:
        pytest.skip("numba is off: one path only")
    codes = set()
    for p, load, v in _draws(60):
        k = eq.float_consts(valve_consts(p))
        tol = eq.tolerance(k, v)
        floor = -p.atmospheric_pressure + 1.0
        p0 = 0.5 * (p.supply_pressure + p.tank_pressure)
        target = load + eq.friction_force(p, v)
        args = (k, v, target, float(p.spool_limit), floor, tol, p0, p.bore_area, p.rod_side_area)
        got, want = holding(*args), eq.holding(*args)  # compiled, plain
        assert got == want  # every float equal (the code and the pressures, the bracket's forces)
        codes.add(want[0])
        for x in (-1.0, -0.3, 0.0, 0.2, 1.0):
            assert settle(k, x, v, p0, p0, floor, tol) == eq.settle(k, x, v, p0, p0, floor, tol)
    assert codes == {0, 1}  # loads held, and loads beyond the valve's reach, both met


def test_holding_equilibrium_holds_the_load_with_settled_pressures():
    """An independent check of what the solver returns: A1 p1 - A2 p2 - F_f = load, net flows ~ 0."""
    from hydrosim.core.hydraulics.physics import net_flows

    for p, load, _ in _draws(10):
        try:
            x0, p1, p2 = eq.holding_equilibrium(p, 0.5 * p.stroke, load)
        except ValueError:
            continue
        assert p.bore_area * p1 - p.rod_side_area * p2 - eq.friction_force(p, 0.0) == pytest.approx(load, abs=1e-3)
        n1, n2, _, _ = net_flows(valve_consts(p), x0, p1, p2, 0.0)
        assert abs(n1) + abs(n2) < 1e-8 * p.rated_flow


def test_an_episode_scenario_is_the_file_loaded_with_the_drawn_values():
    """Scenario.replace (the given document parsed once, signals checked once per grid) gives what loading the
    file with those overrides gives, and a bad drawn value is still refused naming its key."""
    from hydrosim.errors import InputError

    base = hydrosim.load("elbow_hydraulic_sine")
    for amp in (0.4, 0.55, 0.4):
        ov = {"joints.elbow.reference.amplitude": amp, "joints.elbow.actuator.bulk_modulus": 1.1e9}
        assert base.replace(ov).document == hydrosim.load("elbow_hydraulic_sine", ov).document
    with pytest.raises(InputError, match=r"joints\.elbow\.reference.*expected values within"):
        base.replace({"joints.elbow.reference.amplitude": 1e6})
    with pytest.raises(InputError, match=r"joints\.elbow\.reference.*expected values within"):
        base.replace({"joints.elbow.reference.amplitude": 1e6})  # a fault found before is found again
    assert base.given() is not base.given() and base.given() == base.given()


# -- the reset keeps what does not change, and changes no number ---------------------------------------------------
SHORT = {"duration": 0.1}


@pytest.mark.parametrize("env_id", ["hydrosim/ElbowTracking-v0", "hydrosim/ThreeJoint-v0"])
def test_a_reset_after_resets_is_a_fresh_envs_first_episode_bit_for_bit(env_id):
    """The episode a reset gives (the model and MuJoCo data kept, the scenario's text not made, the last run dropped)
    is the one a fresh env gives first with that seed, whatever ran before it."""
    import gymnasium

    import hydrosim.envs  # noqa: F401

    n = gymnasium.make(env_id, overrides=SHORT).action_space.shape[0]
    actions = np.random.default_rng(3).uniform(-0.3, 0.3, (60, n)).astype(np.float32)
    used = gymnasium.make(env_id, overrides=SHORT)
    for seed in (11, 12):  # episodes run before (one whole, one started only)
        env_episode(used, seed, actions if seed == 11 else actions[:2], ("error", "torque"))
    got = env_episode(used, 5, actions, ("error", "torque"))
    fresh = gymnasium.make(env_id, overrides=SHORT)
    want = env_episode(fresh, 5, actions, ("error", "torque"))
    for x, y in zip(got, want, strict=True):
        np.testing.assert_array_equal(x, y)
    assert len(got[1]) == len(actions)
    used.close()
    fresh.close()


def test_the_episodes_share_one_compiled_model_read_only():
    """The variations change no model key: every episode runs on one compiled model (not a copy per reset), and
    the model's arrays are what a fresh copy of the compiled model holds after episodes ran on it."""
    import gymnasium

    import hydrosim.envs  # noqa: F401
    from hydrosim.core import model_cache

    env = gymnasium.make("hydrosim/ElbowTracking-v0", overrides=SHORT)
    env.reset(seed=0)
    model, data = env.unwrapped.session.simulation.model, env.unwrapped.session.simulation.data
    copies = model_cache.stats["copied"]
    for seed in range(1, 4):
        env.reset(seed=seed)
        for _ in range(20):
            env.step(np.full(1, 0.2, dtype=np.float32))
        assert env.unwrapped.session.simulation.model is model and env.unwrapped.session.simulation.data is data
    assert model_cache.stats["copied"] == copies  # no model copy at a reset
    fresh = model_cache.build_model(env.unwrapped.scenario)
    for name in ("body_mass", "dof_damping", "actuator_gainprm", "tendon_lengthspring", "opt.timestep"):
        obj_a, obj_b = model, fresh
        for part in name.split("."):
            obj_a, obj_b = getattr(obj_a, part), getattr(obj_b, part)
        np.testing.assert_array_equal(obj_a, obj_b)  # nothing of the shared model written
    env.close()


def test_an_episode_scenarios_text_is_made_when_read_and_is_the_loaded_files():
    """Scenario.document and .origin are made lazily (an episode's scenario is never written): when read, they are
    the text loading the file with the drawn values gives."""
    import tomllib

    base = hydrosim.load("elbow_hydraulic_sine")
    ov = {"joints.elbow.initial.q": 0.03, "joints.elbow.actuator.rated_flow": 38 * LPM, "seed": 9}
    sc = base.replace(ov)
    assert "document" not in vars(sc) and "origin" not in vars(sc)  # not made at the replace
    loaded = hydrosim.load("elbow_hydraulic_sine", ov)
    assert sc.document == loaded.document and sc.origin == loaded.origin
    assert tomllib.loads(sc.origin)["joints"]["elbow"]["initial"]["q"] == 0.03
    assert sc == loaded


def test_a_session_reset_onto_another_scenario_keeps_its_model_and_data_and_refuses_other_joints(tmp_path):
    """Session.reset(scenario=) (an env's next episode): the shared model and the MuJoCo data kept, the run the one a
    new Session of that scenario gives; a scenario of other external joints, or a Session that writes, refused."""
    from hydrosim.core.batch import shared_model
    from hydrosim.errors import InputError
    from hydrosim.session import Session

    base = hydrosim.load("elbow_hydraulic_sine", {"duration": 0.05})
    other = base.replace({"joints.elbow.actuator.bulk_modulus": 1.0e9, "joints.elbow.initial.q": 0.02, "seed": 4})
    models: dict = {}
    s = Session(base, ["elbow"], record=False, model=shared_model(base, models))
    s.reset()
    s.step(np.full(1, 30.0), k=10)
    model, data = s.simulation.model, s.simulation.data
    s.reset(scenario=other)
    assert s.scenario is other and s.simulation.model is model and s.simulation.data is data
    got = s.step(np.full(1, 30.0), k=20)
    got_trace = s.close()
    new = Session(other, ["elbow"], record=False)  # its own model copy and data
    new.reset()
    want = new.step(np.full(1, 30.0), k=20)
    want_trace = new.close()
    assert got == want
    for name, col in want_trace.columns.items():
        np.testing.assert_array_equal(got_trace.columns[name], col)
    from hydrosim.core.scenario import from_dict
    from hydrosim.warmup import SCENARIO

    with pytest.raises(InputError, match="external joints elbow"):
        s.reset(scenario=from_dict({**SCENARIO, "name": "unit"}))  # its one joint is "link"
    w = Session(base, ["elbow"], out=tmp_path / "run", record=False)
    w.reset()
    with pytest.raises(InputError, match="writing no run directory"):
        w.reset(scenario=other)
    assert w.close() is not None and (tmp_path / "run" / "scenario.toml").is_file()


def test_a_signal_shown_within_its_bound_passes_the_grid_check_and_faults_are_still_found():
    """signal_within (no grid evaluation for a constant, a sine or a smooth step proven bounded) against the grid
    check computed here (the values and derivatives on the physics-step grid: finite, within the bound), on random
    sines, constants and smooth steps near the bound and beyond it; a fault is still found and named."""
    import math

    from hydrosim.core.signal_check import signal_within
    from hydrosim.core.signals import Constant, Sine, SmoothStep

    def grid_ok(sig, duration, dt, bound):
        with np.errstate(all="ignore"):
            x, xd, xdd = sig.value(np.arange(int(round(duration / dt)) + 1) * dt)
        return bool(np.all(np.isfinite(x)) and np.all(np.isfinite(xd)) and np.all(np.isfinite(xdd))
                    and np.max(np.abs(x)) <= bound)

    rng = np.random.default_rng(5)
    shown = 0
    for _ in range(400):
        a, o = rng.uniform(-2, 2), rng.choice([0.0, rng.uniform(-1, 1)])
        s = Sine(a, float(rng.choice([rng.uniform(0.1, 50), 1e160])), rng.uniform(-4, 4), o)
        for sig in (s, Constant(float(rng.uniform(-3, 3)))):
            ok = grid_ok(sig, 0.3, 1e-3, 2.0)
            if signal_within(sig, 0.3, 2.0):
                shown += 1
                assert ok
            elif type(sig) is Constant:
                assert not ok  # for a constant, signal_within is exact
    assert shown > 300
    shown = 0
    for _ in range(400):  # smooth steps: short and long, d * d underflowing, near the bound and beyond it
        d = float(rng.choice([rng.uniform(1e-3, 1.0), 1e-170, 1e-300, rng.uniform(0.05, 0.2)]))
        a, o = float(rng.uniform(-2.5, 2.5)), float(rng.choice([0.0, rng.uniform(-1, 1)]))
        sig = SmoothStep(a, d, float(rng.uniform(0.0, 0.3)), o)
        ok = grid_ok(sig, 0.3, 1e-3, 2.0)
        if signal_within(sig, 0.3, 2.0):
            shown += 1
            assert ok
    assert shown > 80
    assert not signal_within(SmoothStep(1.0, 1e-300), 1.0, 2.0) and not signal_within(SmoothStep(1.0, 1.0, math.inf),
                                                                                        1.0, 2.0)
    assert not signal_within(Sine(1.0, math.inf), 1.0, 2.0) and not signal_within(Constant(math.nan), 1.0, 2.0)
    with pytest.raises(hydrosim.InputError, match=r"joints\.elbow\.reference.*within \+-1000 rad"):
        hydrosim.load("elbow_hydraulic_sine").replace({"joints.elbow.reference.amplitude": 999.9,
                                                       "joints.elbow.reference.offset": 0.2})


def test_a_reset_refills_the_dropped_runs_arrays_and_never_a_traced_ones():
    """A Session's next run takes the arrays of the run it drops (the same objects, re-filled: the run is a new
    Session's bit for bit), on the same scenario and onto another; a run whose trace was made (its columns are
    views of those arrays) is never reused: the trace keeps its values after the next runs."""
    from hydrosim.core.batch import shared_model
    from hydrosim.session import Session

    base = hydrosim.load("elbow_hydraulic_sine", {"duration": 0.05})
    other = base.replace({"joints.elbow.initial.q": 0.02, "joints.elbow.sensor.noise_sd": 1e-4, "seed": 4})
    s = Session(base, ["elbow"], record=False, model=shared_model(base, {}))
    s.reset()
    s.step(np.full(1, 30.0), k=30)
    arrays = [getattr(s.run.prog, n) for n in ("LANE", "PHYS", "REF", "NOISE", "BPOS", "BQUAT")]
    for scenario in (None, other):
        s.reset(scenario=scenario)
        assert all(a is b for a, b in zip(arrays, [getattr(s.run.prog, n) for n in ("LANE", "PHYS", "REF", "NOISE",
                                                                                    "BPOS", "BQUAT")], strict=True))
    s.step(np.full(1, 30.0), k=20)
    got = s.close()
    new = Session(other, ["elbow"], record=False)
    new.reset()
    new.step(np.full(1, 30.0), k=20)
    want = new.close()
    kept = {name: col.copy() for name, col in got.columns.items()}
    for name, col in want.columns.items():
        np.testing.assert_array_equal(got.columns[name], col)
    s.reset()  # after close: the traced run's arrays are not taken
    assert s.run.prog.LANE is not arrays[0]
    s.step(np.full(1, -50.0), k=40)
    for name, col in kept.items():
        np.testing.assert_array_equal(got.columns[name], col)
