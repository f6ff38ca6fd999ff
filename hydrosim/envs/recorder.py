"""Episodes you can look at: chosen episodes of a :class:`hydrosim.envs.HydrosimEnv` written as hydrosim runs.

    env = RecordEpisodes(gymnasium.make("hydrosim/ElbowTracking-v0"), "runs/ppo", episodes=[0, 10])
    ...                                  # runs/ppo/episode-0000/, runs/ppo/episode-0010/ after those episodes
    hydrosim view runs/ppo/episode-0000  # beside any other run, e.g. SMCSPO's

A chosen episode's run directory is what ``hydrosim run`` writes (scenario.toml with the episode's drawn
variations and seed, trace.parquet, metrics.json, recording.rrd: :func:`hydrosim.outputs.rundir.write_run`),
written when the episode ends, or, for an episode left before its end, at the next ``reset`` or ``close``
(its trace then ends where it was left, status "partial"). Episodes are counted from 0 at the first reset.
The final step's ``info["run_dir"]`` names the directory.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import gymnasium

from hydrosim.errors import InputError


class RecordEpisodes(gymnasium.Wrapper):
    """Write the chosen ``episodes`` (indices, or a function index -> bool) of ``env`` under ``directory``
    (``name`` formats the index: ``episode-0000``); ``record=False`` leaves out the Rerun recording."""

    def __init__(self, env: gymnasium.Env, directory: str | Path, episodes: Iterable[int] | Callable[[int], bool]
                 = (0,), *, name: str = "episode-{:04d}", record: bool = True):
        super().__init__(env)
        from hydrosim.envs.env import HydrosimEnv

        if not isinstance(env.unwrapped, HydrosimEnv):
            raise InputError("env", type(env.unwrapped).__name__, "expected a hydrosim environment")
        if callable(episodes):
            self._chosen = episodes
        else:
            wanted = set(episodes)
            if any(isinstance(i, bool) or not isinstance(i, int) or i < 0 for i in wanted):
                raise InputError("episodes", repr(sorted(wanted, key=str)), "expected episode indices >= 0")
            self._chosen = wanted.__contains__
        self.directory, self.name, self.record = Path(directory), name, record
        self.episode = -1
        self._pending = False
        self.written: list[Path] = []

    def reset(self, **kwargs: Any):
        self._write()
        self.episode += 1
        obs, info = self.env.reset(**kwargs)
        self._pending = bool(self._chosen(self.episode))
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        if self._pending and (terminated or truncated):
            info = {**info, "run_dir": str(self._write())}
        return obs, reward, terminated, truncated, info

    def _write(self) -> Path | None:
        if not self._pending:
            return None
        self._pending = False
        from hydrosim.outputs.rundir import run_metrics, write_run

        session = self.env.unwrapped.session
        if session is None:
            return None
        trace = session.close()
        out = self.directory / self.name.format(self.episode)
        write_run(out, session.scenario, trace, run_metrics(session.scenario, trace, session.simulation.wall_time_s),
                  record=self.record)
        self.written.append(out)
        return out

    def close(self):
        self._write()
        super().close()
