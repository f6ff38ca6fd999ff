"""The Gymnasium environments (hydrosim.envs): Gymnasium's own checker, seeded resets, truncation at the
duration, termination on divergence, and a bundled law as a policy."""

from __future__ import annotations

import numpy as np
import pytest
from tests_support import env_episode

gymnasium = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import hydrosim.envs as envs  # noqa: E402
from hydrosim.errors import InputError  # noqa: E402


@pytest.mark.slow
@pytest.mark.parametrize("env_id", list(envs.ENVS))
def test_the_registered_environments_pass_gymnasiums_checker(env_id):
    env = gymnasium.make(env_id, overrides={"duration": 0.05})
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.slow
def test_seeded_resets_repeat_and_draw_the_variations():
    env = envs.HydrosimEnv("elbow_hydraulic_sine", ["elbow"], overrides={"duration": 0.05},
                           variations={"joints.elbow.initial.q": {"dist": "uniform", "low": -0.2, "high": 0.2}})
    a, _ = env.reset(seed=5)
    b, _ = env.reset(seed=5)
    c, _ = env.reset(seed=6)
    np.testing.assert_array_equal(a, b)
    assert a[0] != c[0]  # a different initial angle was drawn
    env.close()


@pytest.mark.slow
def test_an_episode_is_truncated_at_the_duration():
    env = envs.HydrosimEnv("elbow_hydraulic_sine", ["elbow"], overrides={"duration": 0.1})
    env.reset(seed=0)
    steps, truncated, terminated = 0, False, False
    while not (truncated or terminated):
        _, reward, terminated, truncated, info = env.step(np.zeros(1, dtype=np.float32))
        assert reward <= 0.0
        steps += 1
    assert truncated and not terminated and info["status"] == "complete"
    assert steps == round(0.1 / env.control_dt)
    env.close()


@pytest.mark.slow
def test_divergence_terminates():
    env = envs.HydrosimEnv("three_joint_demo", ["base"], overrides={
        "duration": 1.0, "joints.base.disturbance": {"kind": "step", "amplitude": 1e300, "time": 0.05}})
    env.reset(seed=0)
    terminated = truncated = False
    while not (terminated or truncated):
        _, _, terminated, truncated, info = env.step(np.zeros(1, dtype=np.float32))
    assert terminated and info["status"] == "diverged"
    env.close()


@pytest.mark.parametrize("kwargs, says", [
    ({"external": ["elbo"]}, "external: 'elbo': expected a joint of elbow_hydraulic_sine"),
    ({"external": "elbow"}, "external: 'elbow': expected a list of joint names, not a string"),
    ({"action_scale": {"elbow": float("inf")}}, "action_scale.elbow: expected a finite number, got inf"),
    ({"action_scale": {"elbow": float("nan")}}, "action_scale.elbow: expected a finite number, got nan"),
    ({"action_scale": {"elbow": 0.0}}, "action_scale.elbow: expected a number > 0.0, got 0.0"),
    ({"action_scale": {"elbow": "1"}}, "action_scale.elbow: expected a number"),
    ({"action_scale": {"boom": 1.0}}, "action_scale: 'boom': expected an external joint: elbow"),
    ({"action_scale": 5.0}, "action_scale: 5.0: expected a mapping joint -> scale"),
    ({"error_weight": float("nan")}, "error_weight: expected a finite number, got nan"),
    ({"effort_weight": -1.0}, "effort_weight: expected a number >= 0.0, got -1.0"),
])
def test_bad_arguments_are_one_line_naming_the_argument(kwargs, says):
    kwargs = {"external": ["elbow"], **kwargs}
    with pytest.raises(InputError) as err:
        envs.HydrosimEnv("elbow_hydraulic_sine", overrides={"duration": 0.01}, **kwargs)
    assert str(err.value).startswith(says) and "\n" not in str(err.value)


def test_non_integer_seeds_and_infinite_actions_are_refused():
    env = envs.HydrosimEnv("elbow_hydraulic_sine", ["elbow"], overrides={"duration": 0.05},
                           action_scale={"elbow": np.float32(2.0e3)})
    for bad in (1.5, True, -1, "1"):
        with pytest.raises(InputError, match=r"^seed: "):
            env.reset(seed=bad)
    env.reset(seed=np.int64(3))
    for bad in ([np.inf], [-np.inf], [np.nan], ["a"], [0.0, 0.0], None):
        with pytest.raises(ValueError, match=r"^action: expected 1 finite numbers"):
            env.step(np.array(bad, dtype=object) if bad is not None else bad)
    _, _, _, _, info = env.step(np.array([5.0], dtype=np.float32))  # finite beyond the space: clipped to 1
    assert info["status"] == "running"
    u = env.session.close().col("elbow", "u")
    assert u[-1] == 2.0e3  # the clipped action times the scale, N m
    env.session = None
    env.close()


# -- seeds that matter -------------------------------------------------------------------------------------------
SHORT = {"duration": 0.1}


@pytest.mark.parametrize("env_id", [envs.ELBOW_TRACKING, envs.THREE_JOINT])
def test_the_same_seed_gives_the_same_episode_and_other_seeds_differ(env_id):
    env = gymnasium.make(env_id, overrides=SHORT)
    n = env.action_space.shape[0]
    actions = np.random.default_rng(0).uniform(-0.3, 0.3, (100, n)).astype(np.float32)
    a = env_episode(env, 7, actions)
    b = env_episode(env, 7, actions)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)  # bit for bit
    returns = {float(np.sum(env_episode(env, s, actions)[1])) for s in range(5)}
    firsts = {tuple(env_episode(env, s, actions[:1])[0][0]) for s in range(5)}
    assert len(returns) == 5 and len(firsts) == 5  # five seeds, five episodes
    env.close()


@pytest.mark.parametrize("env_id", [envs.ELBOW_TRACKING_DETERMINISTIC, envs.THREE_JOINT_DETERMINISTIC])
def test_a_deterministic_variant_gives_one_episode_for_every_seed(env_id):
    env = gymnasium.make(env_id, overrides=SHORT)
    actions = np.zeros((100, env.action_space.shape[0]), dtype=np.float32)
    first = env_episode(env, 0, actions)
    for seed in (1, 2**31):
        for x, y in zip(first, env_episode(env, seed, actions), strict=True):
            np.testing.assert_array_equal(x, y)
    env.close()


def test_the_drawn_values_lie_in_the_documented_ranges_about_the_scenarios_own():
    env = gymnasium.make(envs.ELBOW_TRACKING, overrides=SHORT)
    table = envs.DEFAULTS[envs.ELBOW_TRACKING]
    base = env.get_wrapper_attr("base")
    hyd0 = base.joint("elbow").actuator.params["hydraulics"]
    for key in ("supply_pressure", "bulk_modulus", "rated_flow", "coulomb_friction", "viscous_friction"):
        d = table[f"joints.elbow.actuator.{key}"]
        nominal = getattr(hyd0, key)
        assert d["low"] < nominal < d["high"] and d["high"] / d["low"] <= 1.7  # the scenario's value inside
    seen = []
    for seed in range(20):
        env.reset(seed=seed)
        sc = env.get_wrapper_attr("scenario")
        j = sc.joint("elbow")
        hyd = j.actuator.params["hydraulics"]
        assert 200e5 <= hyd.supply_pressure <= 220e5 and 0.6e3 <= hyd.coulomb_friction <= 1.0e3
        assert hyd.coulomb_friction <= hyd.breakaway_friction  # physically consistent: F_C <= F_brk
        assert -0.05 <= j.initial_q <= 0.05 and 0.4 <= j.reference.amplitude <= 0.6
        assert -500.0 <= j.disturbance.value(0.0)[0] <= 500.0 and j.sensor.noise_sd == 2e-4
        seen.append(hyd.supply_pressure)
    assert len(set(seen)) == 20
    env.close()


def test_variations_replace_the_default_table():
    env = gymnasium.make(envs.ELBOW_TRACKING, overrides=SHORT,
                         variations={"joints.elbow.initial.q": {"dist": "uniform", "low": 0.1, "high": 0.2}})
    assert set(env.get_wrapper_attr("variations")) == {"joints.elbow.initial.q"}
    env.reset(seed=3)
    sc = env.get_wrapper_attr("scenario")
    assert 0.1 <= sc.joint("elbow").initial_q <= 0.2
    assert sc.joint("elbow").actuator.params["hydraulics"] == env.get_wrapper_attr("base").joint(
        "elbow").actuator.params["hydraulics"]  # nothing else drawn
    env.close()
    with pytest.raises(InputError, match=r"^variations.joints.elbow.initial.q.dist"):
        envs.HydrosimEnv(variations={"joints.elbow.initial.q": {"dist": "gauss"}})
    with pytest.raises(InputError, match=r"joints.elbow.initial.qq"):
        envs.HydrosimEnv(variations={"joints.elbow.initial.qq": 0.0})


# -- conventions -------------------------------------------------------------------------------------------------
def test_documented_attributes_are_reachable_through_gymnasiums_wrappers():
    env = gymnasium.make(envs.ELBOW_TRACKING, overrides=SHORT)
    assert env.spec.max_episode_steps == 8000
    env.reset(seed=0)
    assert env.get_wrapper_attr("action_scale").shape == (1,) and env.get_wrapper_attr("action_scale")[0] > 0
    assert env.get_wrapper_attr("control_dt") == 0.001 and env.get_wrapper_attr("external") == ("elbow",)
    for name in ("base", "scenario", "variations", "task"):
        env.get_wrapper_attr(name)
    env.close()


@pytest.mark.parametrize("env_id", list(envs.ENVS))
def test_max_episode_steps_is_the_scenarios_duration_over_the_control_period(env_id):
    spec = gymnasium.spec(env_id)
    sc = hydrosim_load(spec.kwargs["scenario"])
    dt = min(sc.joint(j).control_dt for j in spec.kwargs["external"])
    assert spec.max_episode_steps == round(sc.duration / dt)
    assert spec.vector_entry_point == "hydrosim.envs.vector:HydrosimVectorEnv"


def hydrosim_load(name):
    import hydrosim

    return hydrosim.load(name)


def test_observation_bounds_are_finite_and_the_observation_is_clipped_to_them():
    env = envs.HydrosimEnv(overrides=SHORT, variations={})
    space = env.observation_space
    assert np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high))
    np.testing.assert_array_equal(space.high, [2 * np.pi, 100.0, 2 * np.pi, 100.0])
    obs, _ = env.reset(seed=0)
    assert space.contains(obs)
    env.close()


def test_the_reward_is_the_error_after_the_action_and_info_carries_the_physics():
    env = envs.HydrosimEnv(overrides=SHORT, variations={}, error_weight=2.0, effort_weight=0.5)
    env.reset(seed=0)
    rng = np.random.default_rng(1)
    rows = []
    for _ in range(50):
        a = rng.uniform(-0.5, 0.5, 1).astype(np.float32)
        obs, reward, _, _, info = env.step(a)
        assert info["error"][0] == obs[0]  # e at the sample the step arrived at
        assert reward == -(2.0 * obs[0] ** 2 + 0.5 * float(a[0]) ** 2)
        rows.append((info["t"], info["command"][0], info["torque"][0], *info["pressures"]["elbow"]))
    trace = env.session.close()
    env.session = None
    for k, (t, u, torque, p1, p2) in enumerate(rows):  # the trace's row of the sample the action was applied at
        assert t == pytest.approx(trace.t[k] + 0.001)
        assert (u, torque, p1, p2) == (trace.col("elbow", "u")[k], trace.col("elbow", "applied")[k],
                                      trace.col("elbow", "p1")[k], trace.col("elbow", "p2")[k])
    assert 0 < min(r[3] for r in rows) and max(r[3] for r in rows) < 250e5  # chamber pressures, Pa
    env.close()


# -- rendering ---------------------------------------------------------------------------------------------------
def test_rgb_array_frames_show_the_arm_move():
    from hydrosim.envs.render import RenderError

    env = envs.HydrosimEnv(overrides={"duration": 0.5}, variations={}, render_mode="rgb_array", width=160,
                           height=120)
    env.reset(seed=0)
    try:
        first = env.render()
    except RenderError as exc:  # pragma: no cover - a machine without any OpenGL backend
        assert "\n" not in str(exc)
        pytest.skip(str(exc))
    assert first.shape == (120, 160, 3) and first.dtype == np.uint8 and first.std() > 1.0
    for _ in range(400):
        env.step(np.ones(1, dtype=np.float32))
    assert np.any(env.render() != first)  # the elbow moved
    env.close()
    made = gymnasium.make(envs.ELBOW_TRACKING, overrides=SHORT, render_mode="rgb_array", width=64, height=48)
    check_env(made.unwrapped)  # with Gymnasium's render checks
    made.close()
    with pytest.raises(InputError, match=r"^render_mode: 'human'"):
        envs.HydrosimEnv(render_mode="human")


def test_no_backend_is_one_line_naming_what_was_tried(monkeypatch):
    from hydrosim.envs import render

    monkeypatch.setattr(render, "backend_order", lambda: ["nosuchbackend"])
    with pytest.raises(render.RenderError) as err:
        render.Renderer(_model(), 64, 48)
    assert "nosuchbackend" in str(err.value) and "libegl1" in str(err.value) and "\n" not in str(err.value)


def _model():
    import mujoco

    return mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom type='sphere' size='.1'/></worldbody></mujoco>")


# -- episodes as runs --------------------------------------------------------------------------------------------
@pytest.mark.slow
def test_chosen_episodes_are_written_as_run_directories(tmp_path):
    from hydrosim.outputs.parquet import read_parquet

    env = envs.RecordEpisodes(gymnasium.make(envs.ELBOW_TRACKING, overrides={"duration": 0.05}), tmp_path,
                              episodes=[1])
    actions = {}
    for episode in range(3):
        env.reset(seed=episode)
        done, us = False, []
        while not done:
            a = np.array([0.1 * episode], dtype=np.float32)
            _, _, term, trunc, info = env.step(a)
            us.append(float(a[0]) * env.get_wrapper_attr("action_scale")[0])
            done = term or trunc
        actions[episode] = (us, info.get("run_dir"))
    env.close()
    assert actions[0][1] is None and actions[2][1] is None
    run = tmp_path / "episode-0001"
    assert actions[1][1] == str(run) and [p.name for p in tmp_path.iterdir()] == ["episode-0001"]
    assert {p.name for p in run.iterdir()} >= {"scenario.toml", "trace.parquet", "metrics.json", "recording.rrd"}
    columns = read_parquet(run / "trace.parquet")
    np.testing.assert_allclose(columns["elbow/u"], actions[1][0], rtol=1e-6)
    import json

    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["joints"]["elbow"]["controller"] == "external"


# -- the docs quote generated figures ----------------------------------------------------------------------------
DOCS = __import__("pathlib").Path(__file__).resolve().parents[1] / "docs"


@pytest.mark.parametrize("env_id", list(envs.DEFAULTS))
def test_docs_envs_quotes_the_default_variation_tables(env_id):
    from hydrosim.envs.variations import markdown_table

    assert "\n".join(markdown_table(env_id)) in (DOCS / "envs.md").read_text()


def test_docs_envs_quotes_the_committed_baseline():
    import json
    import sys

    sys.path.insert(0, str(DOCS.parent / "benchmarks"))
    import baseline_elbow

    res = json.loads((DOCS / "baselines" / "elbow_tracking.json").read_text())
    assert "\n".join(baseline_elbow.table(res)) in (DOCS / "envs.md").read_text()
    assert res["smcspo"]["return_mean"] > res["random"]["return_mean"]  # the law tracks, the random policy not
