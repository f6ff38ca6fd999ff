"""Gymnasium environments on the step API (:mod:`hydrosim.session`): the same compiled pipeline, actuators,
sensors, faults and outputs as a scenario run. ``pip install hydrosim[gym]``.

Registered ids (importing this module, or Gymnasium's plugin entry point ``gymnasium.envs``):

- ``hydrosim/ElbowTracking-v0``: the hydraulic elbow of ``elbow_hydraulic_sine`` (valve-controlled
  cylinder, boom moving under its PID) tracking its 0.5 rad sine; the agent commands the elbow.
- ``hydrosim/ThreeJoint-v0``: the three-joint demo (``three_joint_demo``); the agent commands all three
  (a step is a sample of the fastest joint; a slower joint takes its action at its own samples).

Spaces (one entry per external joint, in the scenario's joint order):

- observation (float64): per joint ``[e, e_dot, ref, ref_d]`` with e = y - ref (rad), e_dot = y_dot - ref_d
  (rad/s), ref (rad), ref_d (rad/s); y is what the joint's sensor gives (noise, quantization, faults).
- action (float32 in [-1, 1]): per joint, the command as a fraction of ``action_scale`` (N m; default: the
  torque limit of a ``torque``/``servo_motor`` actuator, or for a ``servo_valve`` joint its g, the
  equivalent torque of a full spool stroke about the linearisation). With ``command="spool"`` a valve
  joint's action is its normalised spool command itself.
- reward per step: ``-(error_weight * sum(e^2) + effort_weight * sum(a^2))`` (e in rad, a the action).
- an episode is the scenario's duration (``truncated``) or ends when the run diverges or fails
  (``terminated``); ``info`` has ``t`` (s) and ``status``.

Resets are seeded: ``reset(seed=...)`` seeds the environment's generator, which draws the scenario's seed
(sensor noise, faults) and the ``variations``: ``{key.path: {dist = "uniform" | "normal" | "loguniform",
...}}`` as in a sweep's ``[mc]`` table (e.g. ``{"joints.elbow.disturbance": ...}`` is a table; use leaf keys
such as ``"joints.elbow.initial.q"``).

Arguments are checked when the environment is made, one line naming the argument
(:class:`hydrosim.errors.InputError`): ``external`` (a list of joints of the scenario, not a string),
``action_scale`` (external joints to finite numbers > 0), the weights (finite, >= 0), and at ``reset`` the
``seed`` (an integer >= 0 or None; ``True`` and ``1.5`` are refused). An action that is not finite (NaN,
inf) or of the wrong shape raises ``ValueError``; a finite one is clipped to [-1, 1].
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

try:
    import gymnasium
    from gymnasium import spaces
except ImportError as exc:  # pragma: no cover - the optional extra
    raise ImportError("hydrosim.envs needs gymnasium: pip install 'hydrosim[gym]'") from exc

from hydrosim.core.distributions import parse_distribution
from hydrosim.core.scenario import Scenario, load
from hydrosim.core.validate import check_number
from hydrosim.errors import InputError
from hydrosim.session import COMMANDS, Session, check_seed, external_joints

ELBOW_TRACKING = "hydrosim/ElbowTracking-v0"
THREE_JOINT = "hydrosim/ThreeJoint-v0"


class HydrosimEnv(gymnasium.Env):
    """A scenario with external joints as a Gymnasium environment (see the module docstring)."""

    metadata = {"render_modes": []}

    def __init__(self, scenario: Scenario | str = "elbow_hydraulic_sine", external=("elbow",), *,
                 command: str = "torque", action_scale: Mapping[str, float] | None = None,
                 error_weight: float = 1.0, effort_weight: float = 1e-3,
                 variations: Mapping[str, Mapping[str, Any]] | None = None,
                 overrides: Mapping[str, Any] | None = None):
        base = scenario if isinstance(scenario, Scenario) else load(scenario, overrides)
        if isinstance(scenario, Scenario) and overrides:
            base = base.replace(overrides)
        self.base = base
        given = external_joints(base, external)
        self.external = tuple(j.name for j in base.joints if j.name in given)
        # one step per sample of the fastest external joint; a slower joint takes its action at its own samples
        self.control_dt = min(base.joint(n).control_dt for n in self.external)
        if not isinstance(command, str) or command not in COMMANDS:
            raise InputError("command", repr(command), "expected 'torque' or 'spool'")
        self.command = command
        self.error_weight = check_number(error_weight, "error_weight", "", minimum=0.0)
        self.effort_weight = check_number(effort_weight, "effort_weight", "", minimum=0.0)
        self.variations = {k: parse_distribution(dict(v), f"variations.{k}", "<env>")
                           for k, v in (variations or {}).items()}
        self._scale_given = self._check_scale(action_scale)
        n = len(self.external)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(4 * n,), dtype=np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float32)
        self.session: Session | None = None
        self._scale = np.ones(n)
        self._last = np.zeros(4 * n)
        self._due: tuple[str, ...] = ()

    def _check_scale(self, action_scale) -> dict[str, float]:
        if action_scale is None:
            return {}
        if not isinstance(action_scale, Mapping):
            raise InputError("action_scale", repr(action_scale), "expected a mapping joint -> scale (N m, > 0)")
        out = {}
        for name, v in action_scale.items():
            if name not in self.external:
                raise InputError("action_scale", repr(name), f"expected an external joint: {', '.join(self.external)}")
            v = float(v) if isinstance(v, np.floating) else v
            out[name] = check_number(v, f"action_scale.{name}", "", exclusive_minimum=0.0)
        return out

    @property
    def action_scale(self) -> np.ndarray:
        """Per external joint, the command (N m, or spool) that an action of 1 stands for (after a reset)."""
        return self._scale.copy()

    def _action_scale(self, sim) -> np.ndarray:
        out = []
        for name in self.external:
            if name in self._scale_given:
                out.append(float(self._scale_given[name]))
                continue
            act = sim.actuators[name]
            if act.kind == "servo_valve":
                out.append(1.0 if self.command == "spool" else abs(act.g))
            else:
                limit = act.params.get("limit")
                out.append(float(limit) if limit else 1e3)
        return np.array(out)

    def _obs(self, o) -> np.ndarray:
        """The observation vector; a joint not due at this sample keeps its last values (zero-order hold)."""
        self._due = o.due
        for i, name in enumerate(self.external):
            j = o.joints.get(name)
            if j is not None:
                self._last[4 * i: 4 * i + 4] = (j.y - j.ref, j.y_dot - j.ref_d, j.ref, j.ref_d)
        return self._last.copy()

    def reset(self, *, seed: int | None = None, options: Mapping[str, Any] | None = None):
        super().reset(seed=check_seed(seed))
        draws = {k: d.draw(self.np_random, 1)[0] for k, d in self.variations.items()}
        draws["seed"] = int(self.np_random.integers(0, 2**31 - 1))
        scenario = self.base.replace(draws)
        if self.session is not None:
            self.session.close()
        self.session = Session(scenario, self.external, command=self.command)
        self._last = np.zeros(4 * len(self.external))
        o = self.session.reset()
        self._scale = self._action_scale(self.session.simulation)
        return self._obs(o), {"t": o.t, "status": o.status}

    def step(self, action):
        try:
            a = np.asarray(action, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            a = None
        if a is None or a.shape != (len(self.external),) or not np.all(np.isfinite(a)):
            raise ValueError(f"action: expected {len(self.external)} finite numbers, got {action!r}")
        if self.session is None:
            raise RuntimeError("reset() first")
        a = np.clip(a, -1.0, 1.0)  # a finite action beyond the space is clipped to it
        cmd = {name: float(x * s) for name, x, s in zip(self.external, a, self._scale, strict=True)
               if name in self._due}
        before = self._last.copy()
        o = self.session.step(cmd)
        obs = self._obs(o)
        e = before[0::4]
        reward = -(self.error_weight * float(np.sum(e * e)) + self.effort_weight * float(np.sum(a * a)))
        terminated = o.done and o.status in ("diverged", "failed")
        truncated = o.done and not terminated
        return obs, reward, terminated, truncated, {"t": o.t, "status": o.status}

    def close(self):
        if self.session is not None:
            self.session.close()
            self.session = None


def register_envs() -> None:
    """Register the bundled environments with Gymnasium (idempotent)."""
    registry = gymnasium.envs.registration.registry
    if ELBOW_TRACKING not in registry:
        gymnasium.register(ELBOW_TRACKING, entry_point="hydrosim.envs:HydrosimEnv",
                           kwargs={"scenario": "elbow_hydraulic_sine", "external": ("elbow",)})
    if THREE_JOINT not in registry:
        gymnasium.register(THREE_JOINT, entry_point="hydrosim.envs:HydrosimEnv",
                           kwargs={"scenario": "three_joint_demo", "external": ("base", "shoulder", "elbow")})


register_envs()
__all__ = ["ELBOW_TRACKING", "THREE_JOINT", "HydrosimEnv", "register_envs"]
