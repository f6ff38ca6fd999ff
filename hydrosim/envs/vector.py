"""The native vector environment: N worlds of a task stepped by one :class:`hydrosim.batch_session.BatchSession`
call per step, its array form: one compiled loop over the worlds (``gymnasium.make_vec(id, N,
vectorization_mode="vector_entry_point")``; docs/envs.md).

World i is what a single :class:`hydrosim.envs.HydrosimEnv` with world i's seed gives, bit for bit
(tests/test_envs_vector.py): ``reset(seed=s)`` seeds world i with s + i (as Gymnasium's SyncVectorEnv does), a
list seeds each world; each world draws its variations from its own generator at each of its resets.
Autoreset (Gymnasium 1.x): ``NEXT_STEP`` (default; the step after a world's last one resets it, its action
ignored, reward 0) or ``SAME_STEP`` (the world is reset in the step that ended it; ``infos["final_obs"]`` and
``infos["final_info"]`` hold what it ended with), chosen with ``autoreset_mode=``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from hydrosim.batch_session import BatchSession
from hydrosim.core.scenario import Scenario
from hydrosim.envs.task import Task, WorldState
from hydrosim.errors import InputError
from hydrosim.session import check_seed


def stack_infos(infos: Sequence[Mapping[str, Any]], n: int) -> dict[str, Any]:
    """Per-world info dicts as Gymnasium's vector form: each key an array over the worlds (object for what is
    not a number or an array), with a boolean mask ``_key`` of the worlds that have it."""
    out: dict[str, Any] = {}
    keys = list(dict.fromkeys(k for info in infos for k in info))
    for key in keys:
        have = np.array([key in info for info in infos])
        values = [info.get(key) for info in infos]
        first = next(v for v, h in zip(values, have, strict=True) if h)
        if isinstance(first, dict):
            out[key] = stack_infos([v if h else {} for v, h in zip(values, have, strict=True)], n)
        elif isinstance(first, np.ndarray) and all(isinstance(v, np.ndarray) and v.shape == first.shape
                                                  for v, h in zip(values, have, strict=True) if h):
            arr = np.zeros((n, *first.shape), dtype=first.dtype)
            for i, (v, h) in enumerate(zip(values, have, strict=True)):
                if h:
                    arr[i] = v
            out[key] = arr
        elif isinstance(first, (bool, int, float, np.number)) and not isinstance(first, np.ndarray):
            arr = np.zeros(n, dtype=type(first) if not isinstance(first, np.number) else first.dtype)
            for i, (v, h) in enumerate(zip(values, have, strict=True)):
                if h:
                    arr[i] = v
            out[key] = arr
        else:
            arr = np.full(n, None, dtype=object)
            for i, (v, h) in enumerate(zip(values, have, strict=True)):
                if h:
                    arr[i] = v
            out[key] = arr
        out[f"_{key}"] = have
    return out


class HydrosimVectorEnv(VectorEnv):
    """``num_envs`` worlds of one task (the arguments of :class:`hydrosim.envs.HydrosimEnv`, without
    rendering), plus ``max_episode_steps`` (a world is truncated after that many steps, at most the scenario's
    duration) and ``autoreset_mode``."""

    def __init__(self, num_envs: int = 1, scenario: Scenario | str = "elbow_hydraulic_sine", external=("elbow",), *,
                 max_episode_steps: int | None = None, autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
                 render_mode: str | None = None, **task: Any):
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise InputError("num_envs", repr(num_envs), "expected a whole number >= 1")
        if render_mode is not None:
            raise InputError("render_mode", repr(render_mode), "the vector environment does not render (use "
                             "HydrosimEnv(render_mode='rgb_array'))")
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise InputError("autoreset_mode", repr(autoreset_mode), "expected NextStep or SameStep") from None
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise InputError("autoreset_mode", repr(autoreset_mode), "expected NextStep or SameStep")
        self.task = Task(scenario, external, **task)
        if max_episode_steps is not None and (isinstance(max_episode_steps, bool) or
                                              not isinstance(max_episode_steps, int) or max_episode_steps < 1):
            raise InputError("max_episode_steps", repr(max_episode_steps), "expected a whole number >= 1 or None")
        self.max_episode_steps = min(max_episode_steps or self.task.max_episode_steps, self.task.max_episode_steps)
        self.num_envs = num_envs
        self.autoreset_mode = mode
        self.metadata = {"autoreset_mode": mode, "render_modes": []}
        self.render_mode = None
        self.external, self.control_dt = self.task.external, self.task.control_dt
        self.single_observation_space = spaces.Box(-self.task.high, self.task.high, dtype=np.float64)
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(self.task.n,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.worlds = [WorldState(self.task) for _ in range(num_envs)]
        self.generators = [seeding.np_random(None)[0] for _ in range(num_envs)]
        self.batch: BatchSession | None = None
        self._steps = np.zeros(num_envs, dtype=np.int64)
        self._autoreset = np.zeros(num_envs, dtype=bool)
        self._obs = np.zeros((num_envs, 4 * self.task.n))

    @property
    def action_scale(self) -> np.ndarray:
        """Per world and external joint, the command (N m, or spool) that an action of 1 stands for."""
        return np.stack([w.scale for w in self.worlds])

    def _reset_world(self, i: int) -> dict[str, Any]:
        scenario = self.task.scenario(self.generators[i]) if self.task.varies else None  # None: the world's own
        o = self.batch.reset(world=i, scenario=scenario)
        self._obs[i], info = self.worlds[i].start(self.batch.sessions[i], o)
        self._steps[i] = 0
        return info

    def reset(self, *, seed: int | Sequence[int] | None = None, options: Mapping[str, Any] | None = None):
        """Every world again: ``seed`` an int (world i: seed + i), one per world, or None (fresh entropy)."""
        n = self.num_envs
        if seed is None or isinstance(seed, (int, np.integer, bool)):
            seeds = [None] * n if seed is None else [check_seed(seed) + i for i in range(n)]
        else:
            seeds = [check_seed(s, "seed") for s in seed]
            if len(seeds) != n:
                raise InputError("seed", repr(list(seed)), f"expected one seed per world ({n})")
        for i, s in enumerate(seeds):
            if s is not None or seed is None:
                self.generators[i], _ = seeding.np_random(s)
        if self.batch is None:
            scenarios = [self.task.scenario(g) for g in self.generators]
            self.batch = BatchSession(scenarios, self.external, command=self.task.command)
            self._columns = [list(self.external).index(c) for c in self.batch.columns]  # the batch's column order
            obs = self.batch.reset()
            infos = []
            for i in range(n):
                self._obs[i], info = self.worlds[i].start(self.batch.sessions[i], obs[i])
                infos.append(info)
            self._steps[:] = 0
        else:
            infos = [self._reset_world(i) for i in range(n)]
        self._autoreset[:] = False
        return self._obs.copy(), stack_infos(infos, n)

    def step(self, actions):
        if self.batch is None:
            raise RuntimeError("reset() first")
        n = self.num_envs
        actions = np.asarray(actions, dtype=np.float64)
        if actions.shape != (n, self.task.n):
            raise ValueError(f"actions: expected shape {(n, self.task.n)}, got {actions.shape}")
        if not np.all(np.isfinite(actions)):
            raise ValueError(f"actions: expected finite numbers, got {actions!r}")
        clipped = np.clip(actions, -1.0, 1.0)  # as the single env clips each (Task.check_action)
        rewards = np.zeros(n)
        terminated = np.zeros(n, dtype=bool)
        truncated = np.zeros(n, dtype=bool)
        infos: list[dict[str, Any]] = [{} for _ in range(n)]
        resetting = self._autoreset.copy() if self.autoreset_mode == AutoresetMode.NEXT_STEP else np.zeros(n, bool)
        # one compiled call: every world not being reset goes to its next sample, its commands (N m, or spool)
        # written straight into its pipeline (WorldState.commands' x * scale, as an array over the worlds)
        commands = (clipped * self.action_scale)[:, self._columns]
        obs = self.batch.step(commands, skip=resetting)
        for i in range(n):
            if resetting[i]:
                infos[i] = self._reset_world(i)
                continue
            w, o = self.worlds[i], obs[i]
            self._obs[i] = w.observe(o)
            self._steps[i] += 1
            rewards[i] = w.reward(clipped[i])
            terminated[i] = o.done and o.status in ("diverged", "failed")
            truncated[i] = not terminated[i] and (o.done or self._steps[i] >= self.max_episode_steps)
            infos[i] = w.info(o, self.batch.sessions[i].signals())
            if self.autoreset_mode == AutoresetMode.SAME_STEP and (terminated[i] or truncated[i]):
                final_obs, final_info = self._obs[i].copy(), infos[i]
                infos[i] = {**self._reset_world(i), "final_obs": final_obs, "final_info": final_info}
        self._autoreset = terminated | truncated
        return self._obs.copy(), rewards, terminated, truncated, stack_infos(infos, n)

    def close_extras(self, **kwargs: Any) -> None:
        if self.batch is not None:
            self.batch.close()
            self.batch = None
