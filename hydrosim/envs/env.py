"""The single environment: a scenario with external joints as a :class:`gymnasium.Env` (docs/envs.md)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from hydrosim.core.scenario import Scenario
from hydrosim.envs.task import Task, WorldState
from hydrosim.errors import InputError
from hydrosim.session import Session, check_seed

RENDER_MODES = ("rgb_array",)


class HydrosimEnv(gymnasium.Env):
    """A scenario with external joints as a Gymnasium environment.

    Arguments: ``scenario`` (a Scenario or a file or bundled name), ``external`` (its joints the agent
    commands), ``command`` (``"torque"`` or ``"spool"``), ``action_scale`` (joint -> N m an action of 1 stands
    for), ``error_weight``, ``effort_weight`` (the reward's), ``variations`` (the table drawn at each reset:
    :mod:`hydrosim.envs.variations`; None: none), ``overrides`` (key paths applied to the scenario once),
    ``render_mode`` (None or ``"rgb_array"``), ``width``, ``height`` (the frame's, pixels). Public attributes,
    reachable through wrappers with ``env.get_wrapper_attr(name)``: ``action_scale``, ``control_dt``,
    ``external``, ``scenario`` (this episode's), ``variations``.
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 30}

    def __init__(self, scenario: Scenario | str = "elbow_hydraulic_sine", external=("elbow",), *,
                 command: str = "torque", action_scale: Mapping[str, float] | None = None,
                 error_weight: float = 1.0, effort_weight: float = 1e-3,
                 variations: Mapping[str, Any] | None = None, overrides: Mapping[str, Any] | None = None,
                 render_mode: str | None = None, width: int = 480, height: int = 360):
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise InputError("render_mode", repr(render_mode), "expected None or 'rgb_array'")
        self.task = Task(scenario, external, command=command, action_scale=action_scale,
                         error_weight=error_weight, effort_weight=effort_weight, variations=variations,
                         overrides=overrides)
        self.render_mode, self.width, self.height = render_mode, width, height
        self.external, self.control_dt = self.task.external, self.task.control_dt
        self.observation_space = spaces.Box(-self.task.high, self.task.high, dtype=np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(self.task.n,), dtype=np.float32)
        self.session: Session | None = None
        self.world = WorldState(self.task)
        self._renderer = None

    @property
    def base(self) -> Scenario:
        """The scenario before the variations."""
        return self.task.base

    @property
    def scenario(self) -> Scenario | None:
        """This episode's scenario (the variations drawn; None before the first reset)."""
        return self.session.scenario if self.session is not None else None

    @property
    def variations(self) -> dict[str, Any]:
        """The variation table drawn at each reset."""
        return self.task.variations.as_table()

    @property
    def action_scale(self) -> np.ndarray:
        """Per external joint, the command (N m, or spool) that an action of 1 stands for (after a reset)."""
        return self.world.scale.copy()

    def reset(self, *, seed: int | None = None, options: Mapping[str, Any] | None = None):
        super().reset(seed=check_seed(seed))
        if self.session is not None and not self.task.varies:
            return self.world.start(self.session, self.session.reset())  # the same scenario: its built run
        scenario = self.task.scenario(self.np_random)
        if self.session is not None:
            self.session.close()
        self.session = self.task.session(scenario)
        return self.world.start(self.session, self.session.reset())

    def step(self, action):
        a = self.task.check_action(action)
        if self.session is None:
            raise RuntimeError("reset() first")
        o = self.session.step(self.world.commands(a))
        obs = self.world.observe(o)
        terminated = o.done and o.status in ("diverged", "failed")
        truncated = o.done and not terminated
        return obs, self.world.reward(a), terminated, truncated, self.world.info(o, self.session.signals())

    def render(self):
        if self.render_mode is None:
            return None
        if self.session is None or self.session.simulation is None:
            raise RuntimeError("reset() first")
        from hydrosim.envs.render import Renderer

        sim = self.session.simulation
        if self._renderer is None or self._renderer.model is not sim.model:
            if self._renderer is not None:
                self._renderer.close()
            self._renderer = Renderer(sim.model, self.width, self.height)
        return self._renderer.frame(sim.data)

    def close(self):
        if self.session is not None:
            self.session.close()
            self.session = None
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
