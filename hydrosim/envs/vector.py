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
from hydrosim.envs.task import Task, Worlds, world_info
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
    duration), ``autoreset_mode`` and ``threads`` (the worlds stepped in that many shares at once, one per
    thread: :class:`hydrosim.batch_session.BatchSession`; faster only where cores are free)."""

    def __init__(self, num_envs: int = 1, scenario: Scenario | str = "elbow_hydraulic_sine", external=("elbow",), *,
                 max_episode_steps: int | None = None, autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
                 render_mode: str | None = None, threads: int = 1, **task: Any):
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
        if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
            raise InputError("threads", repr(threads), "expected a whole number >= 1")
        self.threads = threads  # the batch's worlds split over this many threads (BatchSession's threads)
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
        self.worlds = Worlds(self.task, num_envs)
        self.generators = [seeding.np_random(None)[0] for _ in range(num_envs)]
        self.batch: BatchSession | None = None
        self._steps = np.zeros(num_envs, dtype=np.int64)
        self._autoreset = np.zeros(num_envs, dtype=bool)
        self._obs = np.zeros((num_envs, 4 * self.task.n))
        self._all = np.ones(num_envs, dtype=bool)  # every world moves (none is reset in the step)

    @property
    def action_scale(self) -> np.ndarray:
        """Per world and external joint, the command (N m, or spool) that an action of 1 stands for."""
        return self.worlds.scale.copy()

    def _reset_world(self, i: int) -> dict[str, Any]:
        scenario = self.task.scenario(self.generators[i]) if self.task.varies else None  # None: the world's own
        o = self.batch.reset(world=i, scenario=scenario)
        self._obs[i] = self.worlds.start(i, self.batch.sessions[i], o)
        self._steps[i] = 0
        return self.worlds.start_info(i, o)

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
            self.batch = BatchSession(scenarios, self.external, command=self.task.command, threads=self.threads)
            self._columns = [list(self.external).index(c) for c in self.batch.columns]  # the batch's column order
            self._order = [list(self.batch.columns).index(c) for c in self.external]  # and back
            self._same_order = self._order == list(range(len(self._order)))
            obs = self.batch.reset()
            infos = []
            for i in range(n):
                self._obs[i] = self.worlds.start(i, self.batch.sessions[i], obs[i])
                infos.append(self.worlds.start_info(i, obs[i]))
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
        if not np.isfinite(actions).all():
            raise ValueError(f"actions: expected finite numbers, got {actions!r}")
        # as the single env clips each (Task.check_action): on finite numbers np.clip's result, without its wrapper
        clipped = np.minimum(np.maximum(actions, -1.0), 1.0)
        w = self.worlds
        next_step = self.autoreset_mode == AutoresetMode.NEXT_STEP
        resetting = self._autoreset if next_step and self._autoreset.any() else None
        moved = self._all if resetting is None else ~resetting
        # one compiled call: every world not being reset goes to its next sample, its commands (N m, or spool)
        # written straight into its pipeline; then the task over the (N, ...) arrays (Worlds)
        commands = w.commands(clipped)
        b = self.batch.step(commands if self._same_order else commands[:, self._columns], skip=resetting,
                            arrays=True)
        obs, due = (b.obs, b.due) if self._same_order else (b.obs[:, self._order], b.due[:, self._order])
        self._obs = w.observe(obs, due, moved)
        if resetting is None:
            self._steps += 1
            rewards = w.reward(clipped)
            terminated, truncated = w.ends(b.done, b.status)
        else:
            self._steps[moved] += 1
            rewards = np.where(moved, w.reward(clipped), 0.0)
            terminated, truncated = w.ends(b.done & moved, b.status)
        truncated |= moved & ~terminated & (self._steps >= self.max_episode_steps)
        # every world's run was located at its reset (_reset_world, reset: Worlds.start)
        infos = w.info(b.t, b.status, self.batch.sessions, moved, b.applied, located=True)
        over = terminated | truncated
        ended = np.flatnonzero(over) if not next_step and over.any() else ()
        if resetting is not None or len(ended):
            infos = self._reset_in_step(infos, () if resetting is None else np.flatnonzero(resetting), ended)
        self._autoreset = over
        return self._obs.copy(), rewards, terminated, truncated, infos

    def _reset_in_step(self, infos: dict[str, Any], resetting, ended) -> dict[str, Any]:
        """The step's infos with the worlds reset in it: NEXT_STEP's ``resetting`` (their reset info) and
        SAME_STEP's ``ended`` (their reset info, ``final_obs`` and ``final_info`` what they ended with)."""
        n = self.num_envs
        per = [world_info(infos, i) for i in range(n)]
        for i in resetting:
            per[i] = self._reset_world(int(i))
        for i in ended:
            final_obs, final_info = self._obs[i].copy(), per[i]
            per[i] = {**self._reset_world(int(i)), "final_obs": final_obs, "final_info": final_info}
        return stack_infos(per, n)

    def close_extras(self, **kwargs: Any) -> None:
        if self.batch is not None:
            self.batch.close()
            self.batch = None
