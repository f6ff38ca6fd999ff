"""The native vector environment (hydrosim.envs.vector) and the SB3 adapter (hydrosim.envs.sb3): N worlds in one
BatchSession give, world by world, what N single environments with the same seeds give, bit for bit, across the
autoresets of Gymnasium 1.x."""

from __future__ import annotations

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")
from gymnasium.vector import AutoresetMode  # noqa: E402

import hydrosim.envs as envs  # noqa: E402
from hydrosim.envs.sb3 import SB3VecEnv  # noqa: E402
from hydrosim.errors import InputError  # noqa: E402

SHORT = {"duration": 0.02}  # 20 steps an episode: a run of 50 steps crosses two autoresets


def _singles(env_id, seeds, steps, actions, mode):
    """World by world, what single environments give under the vector env's autoreset ``mode``."""
    out = []
    for i, seed in enumerate(seeds):
        env = gymnasium.make(env_id, overrides=SHORT)
        obs, _ = env.reset(seed=seed)
        rows, done = [(obs, 0.0, False, False)], False
        for k in range(steps):
            if done and mode == AutoresetMode.NEXT_STEP:
                obs, _ = env.reset()
                rows.append((obs, 0.0, False, False))
                done = False
                continue
            obs, r, term, trunc, _ = env.step(actions[k, i])
            done = term or trunc
            if done and mode == AutoresetMode.SAME_STEP:
                obs, _ = env.reset()
                done = False
            rows.append((obs, r, term, trunc))
        out.append(rows)
        env.close()
    return out


@pytest.mark.parametrize("mode, threads", [(AutoresetMode.NEXT_STEP, 1), (AutoresetMode.SAME_STEP, 1),
                                           (AutoresetMode.NEXT_STEP, 2)])
@pytest.mark.parametrize("env_id", [envs.ELBOW_TRACKING, envs.THREE_JOINT])
def test_each_world_is_a_single_env_with_its_seed_bit_for_bit(env_id, mode, threads):
    # threads = 2: the worlds' shares stepped at once on two threads, each world still its single env
    n, steps = 3, 50
    venv = gymnasium.make_vec(env_id, n, vectorization_mode="vector_entry_point", overrides=SHORT,
                              autoreset_mode=mode, threads=threads)
    assert venv.metadata["autoreset_mode"] == mode
    actions = np.random.default_rng(2).uniform(-1, 1, (steps, *venv.action_space.shape)).astype(np.float32)
    obs, _ = venv.reset(seed=10)
    assert venv.unwrapped.batch.threads == threads
    got = [[(obs[i], 0.0, False, False)] for i in range(n)]
    finals = 0
    for k in range(steps):
        obs, r, term, trunc, info = venv.step(actions[k])
        for i in range(n):
            got[i].append((obs[i], r[i], term[i], trunc[i]))
        finals += int(np.sum(info.get("_final_obs", np.zeros(n, bool))))
    want = _singles(env_id, [10 + i for i in range(n)], steps, actions, mode)
    for i in range(n):
        for (o, r, te, tr), (o1, r1, te1, tr1) in zip(got[i], want[i], strict=True):
            np.testing.assert_array_equal(o, o1)
            assert (r, te, tr) == (r1, te1, tr1)
    assert sum(row[3] for row in got[0]) == 2  # two episode ends crossed
    assert finals == (2 * n if mode == AutoresetMode.SAME_STEP else 0)
    first = [g[1][0] for g in got]
    assert not np.array_equal(first[0], first[1])  # the worlds' seeds differ, so do their episodes
    venv.close()


def test_a_list_of_seeds_seeds_each_world_and_infos_are_batched():
    venv = envs.HydrosimVectorEnv(2, overrides=SHORT, variations=envs.DEFAULTS[envs.ELBOW_TRACKING])
    obs, info = venv.reset(seed=[5, 5])
    np.testing.assert_array_equal(obs[0], obs[1])
    obs, r, _, _, info = venv.step(np.zeros((2, 1), dtype=np.float32))
    assert info["error"].shape == (2, 1) and info["torque"].shape == (2, 1)
    assert info["pressures"]["elbow"].shape == (2, 2) and np.all(info["_torque"])
    assert venv.action_scale.shape == (2, 1)
    with pytest.raises(ValueError, match=r"^actions: expected shape \(2, 1\)"):
        venv.step(np.zeros(2))
    with pytest.raises(InputError, match=r"^seed: "):
        venv.reset(seed=[1, 2, 3])
    venv.close()
    with pytest.raises(InputError, match=r"^num_envs: 0"):
        envs.HydrosimVectorEnv(0)


def test_the_sb3_adapter_resets_in_the_step_and_keeps_the_terminal_observation():
    n = 2
    venv = SB3VecEnv(n, overrides=SHORT, variations=envs.DEFAULTS[envs.ELBOW_TRACKING])
    single = gymnasium.make(envs.ELBOW_TRACKING, overrides=SHORT)
    venv.seed(4)
    obs = venv.reset()
    o1, _ = single.reset(seed=5)
    np.testing.assert_array_equal(obs[1], o1)
    for _ in range(20):
        obs, rewards, dones, infos = venv.step(np.zeros((n, 1), dtype=np.float32))
        o1, r1, te1, tr1, _ = single.step(np.zeros(1, dtype=np.float32))
    assert dones.all() and rewards.dtype == np.float32 and rewards[1] == np.float32(r1)
    np.testing.assert_array_equal(infos[1]["terminal_observation"], o1)
    assert infos[1]["TimeLimit.truncated"] is True
    o1, _ = single.reset()
    np.testing.assert_array_equal(obs[1], o1)  # the next episode's first observation
    assert venv.get_attr("control_dt") == [0.001, 0.001] and len(venv.get_attr("action_scale", 1)) == 1
    assert venv.env_is_wrapped(object) == [False, False]
    venv.close()
    single.close()


def test_the_sb3_adapter_is_a_vec_env_for_sb3_itself():
    vec_env = pytest.importorskip("stable_baselines3.common.vec_env")
    from hydrosim.envs.sb3 import as_vec_env

    venv = as_vec_env(2, overrides=SHORT)
    assert isinstance(venv, vec_env.VecEnv)
    abstract = {name for name in dir(vec_env.VecEnv) if getattr(getattr(vec_env.VecEnv, name), "__isabstractmethod__",
                                                                  False)}
    assert abstract and all(callable(getattr(venv, name)) for name in abstract)
    monitored = vec_env.VecMonitor(venv)
    monitored.reset()
    for _ in range(25):
        _, _, dones, infos = monitored.step(np.zeros((2, 1), dtype=np.float32))
        if dones.any():
            assert "episode" in infos[0]
    venv.close()


def _same(a, b, path="info"):
    """Equal, bit for bit, with the same keys, types and shapes (arrays, dicts, numbers, strings)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and list(a) == list(b), (path, list(a), b)
        for k in a:
            _same(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape, (path, a, b)
        np.testing.assert_array_equal(a, b, err_msg=path)
    else:
        assert type(a) is type(b) and a == b, (path, a, b)


@pytest.mark.parametrize("env_id", [envs.ELBOW_TRACKING, envs.THREE_JOINT])
def test_each_worlds_info_is_a_single_envs_info_bit_for_bit(env_id):
    """The info too (time, status, error, command, torque, chamber pressures) across an autoreset: the vector
    env's arrays read world by world give what a single env with that world's seed gives."""
    from hydrosim.envs.task import world_info

    n, steps = 3, 30
    venv = gymnasium.make_vec(env_id, n, vectorization_mode="vector_entry_point", overrides=SHORT)
    actions = np.random.default_rng(3).uniform(-1, 1, (steps, *venv.action_space.shape)).astype(np.float32)
    _, vinfo = venv.reset(seed=20)
    infos = [vinfo]
    for k in range(steps):
        infos.append(venv.step(actions[k])[4])
    venv.close()
    for i in range(n):
        env = gymnasium.make(env_id, overrides=SHORT)
        _, info = env.reset(seed=20 + i)
        want, done = [info], False
        for k in range(steps):
            if done:  # NEXT_STEP: this step resets the world
                _, info = env.reset()
                want.append(info)
                done = False
                continue
            _, _, term, trunc, info = env.step(actions[k, i])
            want.append(info)
            done = term or trunc
        env.close()
        assert sum(1 for w in want if "torque" not in w) == 2  # the first reset and one autoreset crossed
        for k, (got, w) in enumerate(zip(infos, want, strict=True)):
            _same(world_info(got, i), w, f"world {i} step {k}")
            assert set(w) >= {"t", "status", "error"}
    if env_id == envs.ELBOW_TRACKING:
        assert set(want[1]["pressures"]) == {"elbow"} and 0 < want[1]["pressures"]["elbow"][0] < 250e5


def test_the_compiled_observation_is_numpys_on_held_joints_and_non_finite_values():
    """Worlds.observe (a compiled loop) against numpy written out here: e = y - ref, [e, y_dot - ref_d, ref,
    ref_d] per due joint of a moved world, the rest held, clipped to the bounds with NaN kept."""
    from hydrosim.envs.task import Task, Worlds

    task = Task("elbow_hydraulic_sine", ("shoulder", "elbow"), variations={})
    w = Worlds(task, 4)
    rng = np.random.default_rng(0)
    held = rng.uniform(-1, 1, w.last.shape)
    w.last[:] = held
    w.error[:] = held[:, 0::4]
    obs = rng.uniform(-10, 10, (4, 2, 5)) * np.array([1, 30, 1, 30, 1])
    obs[1, 0, 0] = np.nan
    obs[2, 1, 1] = 1e9  # beyond the rate bound: clipped
    due = np.array([[True, True], [True, False], [False, True], [True, True]])
    moved = np.array([True, True, True, False])
    got = w.observe(obs, due, moved)
    want = held.copy()
    for i in range(4):
        for j in range(2):
            if moved[i] and due[i, j]:
                y, yd, ref, ref_d = obs[i, j, :4]
                want[i, 4 * j: 4 * j + 4] = (y - ref, yd - ref_d, ref, ref_d)
    np.testing.assert_array_equal(w.last, want)
    np.testing.assert_array_equal(w.error, want[:, 0::4])
    np.testing.assert_array_equal(got, np.clip(want, -task.high, task.high))
    assert np.isnan(got[1, 0]) and got[2, 5] == task.high[5]


def test_actions_beyond_the_space_are_clipped_as_the_single_env_clips_them():
    """The vector env clips with np.minimum / np.maximum (no np.clip wrapper per call): on actions beyond
    [-1, 1], exactly -1, 1, -0.0, each world's episode is still its single env's (which uses np.clip)."""
    n, steps = 2, 30
    venv = gymnasium.make_vec(envs.ELBOW_TRACKING, n, vectorization_mode="vector_entry_point", overrides=SHORT)
    actions = np.random.default_rng(5).uniform(-3, 3, (steps, n, 1)).astype(np.float32)
    actions[0, 0, 0], actions[1, 0, 0], actions[2, 0, 0], actions[3, 1, 0] = 1.0, -1.0, -0.0, 1e30
    assert np.sum(np.abs(actions) > 1) > steps / 2  # most of them beyond the space
    obs, _ = venv.reset(seed=7)
    got = [[(obs[i], 0.0, False, False)] for i in range(n)]
    for k in range(steps):
        obs, r, term, trunc, _ = venv.step(actions[k])
        for i in range(n):
            got[i].append((obs[i], r[i], term[i], trunc[i]))
    want = _singles(envs.ELBOW_TRACKING, [7, 8], steps, actions, AutoresetMode.NEXT_STEP)
    for i in range(n):
        for (o, r, te, tr), (o1, r1, te1, tr1) in zip(got[i], want[i], strict=True):
            np.testing.assert_array_equal(o, o1)
            assert (r, te, tr) == (r1, te1, tr1)
    a = actions.astype(np.float64)
    clipped = np.minimum(np.maximum(a, -1.0), 1.0)
    assert clipped.tobytes() == np.clip(a, -1.0, 1.0).tobytes()  # bit for bit, the sign of -0.0 too
    venv.close()
