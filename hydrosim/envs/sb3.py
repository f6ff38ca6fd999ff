"""A Stable-Baselines3 ``VecEnv`` on the native vector environment, without importing SB3 or torch.

    from hydrosim.envs.sb3 import SB3VecEnv
    venv = SB3VecEnv(16)                      # 16 worlds of hydrosim/ElbowTracking-v0 (or any HydrosimEnv kwargs)
    model = stable_baselines3.PPO("MlpPolicy", venv)   # where SB3 is installed

Duck-typed to ``stable_baselines3.common.vec_env.VecEnv`` (SB3 2.x): ``num_envs``, ``observation_space``,
``action_space`` (one world's), ``reset()``, ``step_async``/``step_wait``, ``step``, ``seed``, ``set_options``,
``get_attr``, ``set_attr``, ``env_method``, ``env_is_wrapped``, ``get_images``, ``render``, ``close``. SB3's
conventions: a world that ends is reset in the same step (its last observation in
``infos[i]["terminal_observation"]``, ``infos[i]["TimeLimit.truncated"]`` True when it was truncated, not
terminated); ``seed(s)`` applies at the next ``reset`` (world i: s + i); ``reset_infos`` holds the infos of the
last reset. Where SB3 is installed, :func:`as_vec_env` registers the adapter as a subclass of SB3's VecEnv
(``isinstance`` checks pass) without SB3 being a dependency.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode

from hydrosim.envs.vector import HydrosimVectorEnv


def _per_world(infos: dict[str, Any], n: int) -> list[dict[str, Any]]:
    """Gymnasium's vector infos (arrays and ``_key`` masks) as SB3's list of one dict per world."""
    out: list[dict[str, Any]] = [{} for _ in range(n)]
    for key, value in infos.items():
        if key.startswith("_"):
            continue
        mask = infos.get(f"_{key}", np.ones(n, dtype=bool))
        for i in range(n):
            if mask[i]:
                out[i][key] = _per_world(value, n)[i] if isinstance(value, dict) else value[i]
    return out


class SB3VecEnv:
    """N worlds as an SB3 VecEnv (see the module docstring); ``kwargs`` as :class:`HydrosimVectorEnv`."""

    metadata = {"render_modes": []}

    def __init__(self, num_envs: int, **kwargs: Any):
        self.venv = HydrosimVectorEnv(num_envs, autoreset_mode=AutoresetMode.SAME_STEP, **kwargs)
        self.num_envs = num_envs
        self.observation_space = self.venv.single_observation_space
        self.action_space = self.venv.single_action_space
        self.render_mode = None
        self.reset_infos: list[dict[str, Any]] = [{} for _ in range(num_envs)]
        self._seeds: list[int] | None = None
        self._options: dict[str, Any] | None = None
        self._actions: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        obs, infos = self.venv.reset(seed=self._seeds, options=self._options)
        self._seeds = None
        self.reset_infos = _per_world(infos, self.num_envs)
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        obs, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        per = _per_world(infos, self.num_envs)
        dones = terminated | truncated
        for i in np.flatnonzero(dones):
            final = per[i].pop("final_info", {})
            per[i]["terminal_observation"] = per[i].pop("final_obs")
            per[i]["final_info"] = final
            per[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        for i in np.flatnonzero(~dones):
            per[i].pop("final_obs", None)
        return obs, rewards.astype(np.float32), dones, per

    def step(self, actions: np.ndarray):
        self.step_async(actions)
        return self.step_wait()

    def seed(self, seed: int | None = None) -> list[int | None]:
        if seed is None:
            self._seeds = None
            return [None] * self.num_envs
        self._seeds = [int(seed) + i for i in range(self.num_envs)]
        return list(self._seeds)

    def set_options(self, options: dict[str, Any] | list[dict[str, Any]] | None = None) -> None:
        self._options = options if isinstance(options, dict) or options is None else options[0]

    def _indices(self, indices: None | int | Iterable[int]) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        """A task attribute (``action_scale`` per world; ``control_dt``, ``external`` ... the same for all)."""
        if attr_name == "action_scale":
            scale = self.venv.action_scale
            return [scale[i] for i in self._indices(indices)]
        value = getattr(self.venv, attr_name)
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        raise AttributeError(f"{attr_name}: the worlds' attributes are set when the environment is made")

    def env_method(self, method_name: str, *args, indices=None, **kwargs) -> list[Any]:
        method = getattr(self.venv, method_name)
        return [method(*args, **kwargs) for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices=None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.num_envs

    def render(self, mode: str | None = None) -> None:
        return None

    def close(self) -> None:
        self.venv.close()

    @property
    def unwrapped(self) -> SB3VecEnv:
        return self

    def getattr_depth_check(self, name: str, already_found: bool) -> str | None:
        return None


def as_vec_env(num_envs: int, **kwargs: Any) -> SB3VecEnv:
    """An :class:`SB3VecEnv`; where SB3 is installed, registered as a virtual subclass of its ``VecEnv``."""
    try:
        from stable_baselines3.common.vec_env import VecEnv
    except ImportError:
        return SB3VecEnv(num_envs, **kwargs)
    VecEnv.register(SB3VecEnv)  # VecEnv is an ABC
    return SB3VecEnv(num_envs, **kwargs)
