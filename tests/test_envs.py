"""The Gymnasium environments (hydrosim.envs): Gymnasium's own checker, seeded resets, truncation at the
duration, termination on divergence, and a bundled law as a policy."""

from __future__ import annotations

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import hydrosim.envs as envs  # noqa: E402
from hydrosim.errors import InputError  # noqa: E402


@pytest.mark.slow
@pytest.mark.parametrize("env_id", [envs.ELBOW_TRACKING, envs.THREE_JOINT])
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
