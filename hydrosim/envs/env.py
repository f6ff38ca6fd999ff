"""The single environment: a scenario with external joints as a :class:`gymnasium.Env` (docs/envs.md)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from hydrosim.core.scenario import Scenario
from hydrosim.envs.task import Task, Worlds, observation_arrays, world_info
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
        self.world = Worlds(self.task, 1)  # the vector env's arrays with N = 1: one implementation
        self._moved = np.ones(1, dtype=bool)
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
        return self.world.scale[0].copy()

    def reset(self, *, seed: int | None = None, options: Mapping[str, Any] | None = None):
        super().reset(seed=check_seed(seed))
        if self.session is None:
            self.session = self.task.session(self.task.scenario(self.np_random))
            o = self.session.reset()
        elif self.task.varies:  # the episode's scenario in the built Session: its model and MuJoCo data kept
            o = self.session.reset(scenario=self.task.scenario(self.np_random))
        else:  # the same scenario: its built run started again
            o = self.session.reset()
        return self.world.start(0, self.session, o), self.world.start_info(0, o)

    def step(self, action):
        a = self.task.check_action(action)
        if self.session is None:
            raise RuntimeError("reset() first")
        w, moved, a = self.world, self._moved, a[None]
        o = self.session.step(w.commands(a)[0])  # every joint's command; a joint not due there ignores it
        obs, due = observation_arrays(o, self.external)
        status = np.array([o.status], dtype=object)
        obs = w.observe(obs, due, moved)[0]
        terminated, truncated = w.ends(np.array([o.done]), status)
        info = world_info(w.info(np.array([o.t]), status, [self.session], moved), 0)
        return obs, float(w.reward(a)[0]), bool(terminated[0]), bool(truncated[0]), info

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
