"""The Gymnasium environments (hydrosim.envs): Gymnasium's own checker, seeded resets, truncation at the
duration, termination on divergence, and a bundled law as a policy."""

from __future__ import annotations

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import hydrosim.envs as envs  # noqa: E402

pytestmark = pytest.mark.slow  # make check leaves this module out; make test runs it


@pytest.mark.parametrize("env_id", [envs.ELBOW_TRACKING, envs.THREE_JOINT])
def test_the_registered_environments_pass_gymnasiums_checker(env_id):
    env = gymnasium.make(env_id, overrides={"duration": 0.05})
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_seeded_resets_repeat_and_draw_the_variations():
    env = envs.HydrosimEnv("elbow_hydraulic_sine", ["elbow"], overrides={"duration": 0.05},
                           variations={"joints.elbow.initial.q": {"dist": "uniform", "low": -0.2, "high": 0.2}})
    a, _ = env.reset(seed=5)
    b, _ = env.reset(seed=5)
    c, _ = env.reset(seed=6)
    np.testing.assert_array_equal(a, b)
    assert a[0] != c[0]  # a different initial angle was drawn
    env.close()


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


def test_divergence_terminates():
    env = envs.HydrosimEnv("three_joint_demo", ["base"], overrides={
        "duration": 1.0, "joints.base.disturbance": {"kind": "step", "amplitude": 1e300, "time": 0.05}})
    env.reset(seed=0)
    terminated = truncated = False
    while not (terminated or truncated):
        _, _, terminated, truncated, info = env.step(np.zeros(1, dtype=np.float32))
    assert terminated and info["status"] == "diverged"
    env.close()
