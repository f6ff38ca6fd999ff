"""One tracking task on a scenario, world by world: what the single and the vector environment share.

A :class:`Task` knows the scenario, the external joints, the spaces' layout and bounds, the variations and the
reward; :class:`WorldState` is one world's episode (its observation hold, action scale, due joints). The single
environment (:mod:`hydrosim.envs.env`) holds one WorldState, the vector environment (:mod:`hydrosim.envs.vector`)
one per world, so a world of the vector environment computes exactly what a single environment computes.
The conventions (spaces, bounds, reward timing, ``info``) are in docs/envs.md.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from hydrosim.core.scenario import Scenario, load
from hydrosim.core.validate import check_number
from hydrosim.envs.variations import Variations
from hydrosim.errors import InputError
from hydrosim.session import COMMANDS, Observation, Session, external_joints

#: observation bounds per joint, [e, e_dot, ref, ref_d] (rad, rad/s, rad, rad/s); values beyond are clipped
ANGLE_BOUND = 2.0 * math.pi
RATE_BOUND = 100.0
PER_JOINT_BOUND = np.array([ANGLE_BOUND, RATE_BOUND, ANGLE_BOUND, RATE_BOUND])


class Task:
    """The tracking task of a scenario's external joints (arguments as :class:`hydrosim.envs.HydrosimEnv`)."""

    def __init__(self, scenario: Scenario | str, external, *, command: str = "torque",
                 action_scale: Mapping[str, float] | None = None, error_weight: float = 1.0,
                 effort_weight: float = 1e-3, variations: Mapping[str, Any] | None = None,
                 overrides: Mapping[str, Any] | None = None):
        base = scenario if isinstance(scenario, Scenario) else load(scenario, overrides)
        if isinstance(scenario, Scenario) and overrides:
            base = base.replace(overrides)
        self.base = base
        given = external_joints(base, external)
        self.external = tuple(j.name for j in base.joints if j.name in given)
        # one step per sample of the fastest external joint; a slower joint takes its action at its own samples
        self.control_dt = min(base.joint(n).control_dt for n in self.external)
        self.max_episode_steps = max(1, int(round(base.duration / self.control_dt)))
        if not isinstance(command, str) or command not in COMMANDS:
            raise InputError("command", repr(command), "expected 'torque' or 'spool'")
        self.command = command
        self.error_weight = check_number(error_weight, "error_weight", "", minimum=0.0)
        self.effort_weight = check_number(effort_weight, "effort_weight", "", minimum=0.0)
        self.variations = Variations.parse(variations)
        self.base.replace({k: (v.central if hasattr(v, "central") else v)  # a bad key fails here, not at reset
                           for k, v in self.variations.entries})
        self.scale_given = self._check_scale(action_scale)
        n = len(self.external)
        self.high = np.tile(PER_JOINT_BOUND, n)

    @property
    def n(self) -> int:
        return len(self.external)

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
    def varies(self) -> bool:
        """Whether an episode's scenario is drawn (else every episode runs :attr:`base`)."""
        return bool(self.variations.entries)

    def scenario(self, rng: np.random.Generator) -> Scenario:
        """The episode's scenario: the variations drawn from ``rng``, then the scenario's seed."""
        return self.base.replace(self.variations.draw(rng)) if self.varies else self.base

    def session(self, scenario: Scenario) -> Session:
        return Session(scenario, self.external, command=self.command, record=False)

    def action_scale(self, session: Session) -> np.ndarray:
        """Per external joint, the command (N m, or spool) an action of 1 stands for in this episode."""
        out = []
        for name in self.external:
            if name in self.scale_given:
                out.append(float(self.scale_given[name]))
                continue
            act = session.simulation.actuators[name]
            if act.kind == "servo_valve":
                out.append(1.0 if self.command == "spool" else abs(act.g))
            else:
                limit = act.params.get("limit")
                out.append(float(limit) if limit else 1e3)
        return np.array(out)

    def check_action(self, action) -> np.ndarray:
        """The action as float64 clipped to [-1, 1]; ValueError for a wrong shape or a value not finite."""
        try:
            a = np.asarray(action, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            a = None
        if a is None or a.shape != (self.n,) or not np.all(np.isfinite(a)):
            raise ValueError(f"action: expected {self.n} finite numbers, got {action!r}")
        return np.clip(a, -1.0, 1.0)  # a finite action beyond the space is clipped to it


class WorldState:
    """One world's episode of a :class:`Task`: the observation it holds and the reward and info of a step."""

    def __init__(self, task: Task):
        self.task = task
        self.error = np.zeros(task.n)  # the unclipped e of each joint at the last sample (rad)
        self.last = np.zeros(4 * task.n)
        self.due: tuple[str, ...] = ()
        self.scale = np.ones(task.n)

    def start(self, session: Session, o: Observation) -> tuple[np.ndarray, dict[str, Any]]:
        self.error = np.zeros(self.task.n)
        self.last = np.zeros(4 * self.task.n)
        self.scale = self.task.action_scale(session)
        return self.observe(o), self.info(o, {})

    def commands(self, a: np.ndarray) -> dict[str, float]:
        return {name: float(x * s) for name, x, s in zip(self.task.external, a, self.scale, strict=True)
                if name in self.due}

    def observe(self, o: Observation) -> np.ndarray:
        """The observation vector; a joint not due at this sample keeps its last values (zero-order hold)."""
        self.due = o.due
        for i, name in enumerate(self.task.external):
            j = o.joints.get(name)
            if j is not None:
                self.error[i] = j.y - j.ref
                self.last[4 * i: 4 * i + 4] = (j.y - j.ref, j.y_dot - j.ref_d, j.ref, j.ref_d)
        return np.clip(self.last, -self.task.high, self.task.high)

    def reward(self, a: np.ndarray) -> float:
        """-(w_e sum(e^2) + w_a sum(a^2)): e the errors at the sample the step arrived at (after the action)."""
        e = self.error
        return -(self.task.error_weight * float(np.sum(e * e)) + self.task.effort_weight * float(np.sum(a * a)))

    def info(self, o: Observation, signals: Mapping[str, Mapping[str, float]]) -> dict[str, Any]:
        """``t`` (s), ``status``, ``error`` (rad, per joint, at ``t``); after a step, of the sample the action was
        applied at (the trace's row there): ``torque`` (N m per joint, the actuator's torque at the joint),
        ``command`` (N m per joint, what was sent), ``pressures`` (Pa: servo_valve joint -> [p_A, p_B])."""
        info: dict[str, Any] = {"t": o.t, "status": o.status, "error": self.error.copy()}
        if signals:
            rows = [signals[name] for name in self.task.external]
            info["torque"] = np.array([row["applied"] for row in rows])
            info["command"] = np.array([row["u"] for row in rows])
            info["pressures"] = {name: np.array([row["p1"], row["p2"]])
                                 for name, row in zip(self.task.external, rows, strict=True) if "p1" in row}
        return info
