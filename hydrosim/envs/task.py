"""One tracking task on a scenario, over arrays of worlds: what the single and the vector environment share.

A :class:`Task` knows the scenario, the external joints, the spaces' layout and bounds, the variations and the
reward; :class:`Worlds` is the episode state of N worlds as (N, ...) arrays (observation hold, action scale,
errors) with the task's observation, reward, termination and ``info`` as numpy operations over the worlds. The
vector environment (:mod:`hydrosim.envs.vector`) holds Worlds(N), the single environment
(:mod:`hydrosim.envs.env`) Worlds(1): one implementation, so a world of the vector environment computes exactly
what a single environment computes.
The conventions (spaces, bounds, reward timing, ``info``) are in docs/envs.md.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Mapping
from typing import Any

import numpy as np

from hydrosim.core.batch import shared_model
from hydrosim.core.scenario import Scenario, load
from hydrosim.core.validate import check_number
from hydrosim.envs.kernels import array_list, gather, observe
from hydrosim.envs.variations import Variations
from hydrosim.errors import InputError
from hydrosim.session import COMMANDS, Observation, Session, external_joints

#: a step's statuses that end an episode as terminated (the others that end it truncate it)
FAILED = ("diverged", "failed")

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
        self._models: dict[tuple, Any] = {}  # model key -> the compiled model the episodes run on (read only)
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
        """A Session of an episode's scenario, on the compiled model the task's episodes share read only (one per
        model key, as a batch's worlds share one: the variations change no model key; a fault that writes its
        model takes a copy of its own)."""
        return Session(scenario, self.external, command=self.command, record=False,
                       model=shared_model(scenario, self._models))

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


class Worlds:
    """The episode state of ``n`` worlds of a :class:`Task` as arrays over the worlds, and the task's observation,
    reward, termination and ``info`` computed on them (docs/envs.md: the conventions; "Speed": why arrays).

    Per world and external joint (in :attr:`Task.external` order): ``error`` (N, joints) the unclipped e at the
    joint's last sample (rad), ``last`` (N, 4 joints) the observation held ([e, e_dot, ref, ref_d] per joint, a
    joint not due keeps its values: zero-order hold), ``scale`` (N, joints) what an action of 1 stands for.
    The info's trace signals (command, torque, chamber pressures at the row the action was applied at) are read
    by :meth:`signals` from each world's pipeline arrays, a few index reads per world and no dictionary."""

    def __init__(self, task: Task, n: int):
        self.task, self.n = task, n
        m = task.n
        self.error = np.zeros((n, m))
        self.last = np.zeros((n, 4 * m))
        self.scale = np.ones((n, m))
        self._low = -task.high
        # joints with chamber pressures (servo_valve), by name; per world, where its trace signals are
        self.valves: tuple[str, ...] | None = None
        self._runs: list[Any] = [None] * n  # each world's run whose pipeline arrays the gather reads
        self._rows = np.zeros(n, dtype=np.int64)  # and their rows
        self._lanes, self._physes = array_list(n), array_list(n)
        self._lj = self._lc = self._pj = self._pc = None

    # -- one world starts -----------------------------------------------------------------------------------
    def start(self, i: int, session: Session, o: Observation) -> np.ndarray:
        """World ``i`` starts an episode on ``session`` at its first observation ``o``; its observation row."""
        self.error[i] = 0.0
        self.last[i] = 0.0
        self.scale[i] = self.task.action_scale(session)
        self._locate(i, session.run)
        obs, due = observation_arrays(o, self.task.external)
        mask = np.zeros(self.n, dtype=bool)
        mask[i] = True
        full_obs = np.zeros((self.n, *obs.shape[1:]))
        full_due = np.zeros((self.n, due.shape[1]), dtype=bool)
        full_obs[i], full_due[i] = obs[0], due[0]
        return self.observe(full_obs, full_due, mask)[i]

    def start_info(self, i: int, o: Observation) -> dict[str, Any]:
        """World ``i``'s ``info`` at a reset: ``t``, ``status``, ``error`` (no step yet: no trace signals)."""
        return {"t": o.t, "status": o.status, "error": self.error[i].copy()}

    # -- a step of every world over arrays ----------------------------------------------------------------
    def commands(self, actions: np.ndarray) -> np.ndarray:
        """The (N, joints) commands (N m, or spool) of clipped actions: x * scale."""
        return actions * self.scale

    def observe(self, obs: np.ndarray, due: np.ndarray, moved: np.ndarray) -> np.ndarray:
        """The (N, 4 joints) observation after the worlds ``moved`` (N booleans) arrived at ``obs`` (N, joints,
        [y, y_dot, ref, ref_d, ...]), ``due`` (N, joints): a due joint's row is new, the others are held; the
        result clipped to the bounds."""
        out = np.empty_like(self.last)
        observe(obs, due, moved, self.error, self.last, self._low, self.task.high, out)  # compiled
        return out

    def reward(self, actions: np.ndarray) -> np.ndarray:
        """Per world -(w_e sum(e^2) + w_a sum(a^2)): e the errors at the sample the step arrived at (after the
        action), a the clipped actions (N, joints)."""
        e = self.error  # ndarray.sum: np.sum's add.reduce without its wrapper (the same numbers)
        return -(self.task.error_weight * (e * e).sum(axis=1)
                 + self.task.effort_weight * (actions * actions).sum(axis=1))

    @staticmethod
    def ends(done: np.ndarray, status: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(terminated, truncated) per world: a run that diverged or failed terminates, another end truncates."""
        if not done.any():
            return done.copy(), done.copy()
        terminated = done & np.array([s in FAILED for s in status.tolist()], dtype=bool)
        return terminated, done & ~terminated

    def signals(self, sessions, moved: np.ndarray, applied: np.ndarray | None = None, located: bool = False
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """For the worlds ``moved``, the trace row at the sample the last step applied its commands (what
        :meth:`hydrosim.session.Session.signals` gives, read in place from the pipeline arrays by one compiled
        gather, :func:`hydrosim.envs.kernels.gather`): (have (N,): the world has that row, command (N, joints)
        ``u``, torque (N, joints) ``applied``, N m; pressures {servo_valve joint: (N, 2) [p_A, p_B], Pa}).
        ``applied`` (N,): the worlds' applied rows (-1: none) when the caller has them as an array
        (:class:`hydrosim.observations.BatchObservation`), else read from each Session's ``applied_row``.
        ``located``: the caller located every world's run at its reset (:meth:`start`), so no world is looked at
        in Python for a new run (the vector environment, whose every reset goes through :meth:`start`)."""
        n, m = self.n, self.task.n
        runs = () if located else [s.run for s in sessions]
        if not located and any(map(operator.is_not, runs, self._runs)):  # a world's run is not the one located
            for i, run in enumerate(runs):
                if run is not None and run is not self._runs[i]:
                    self._locate(i, run)
        # no step, or no row: no signals (as Session.signals' {})
        if applied is None:
            rows = np.array([k if go and k is not None and k < end else -1 for k, go, end in
                             zip([s.applied_row for s in sessions], moved.tolist(), self._rows, strict=True)],
                            dtype=np.int64)
        else:
            rows = np.where(moved & (applied < self._rows), applied, -1)
        vals = np.zeros((n, self._lc.shape[1] + self._pc.shape[1]))
        gather(self._lanes, self._physes, rows, self._lj, self._lc, self._pj, self._pc, vals)
        pressures = {name: vals[:, 2 * m + 2 * v: 2 * m + 2 * v + 2] for v, name in enumerate(self.valves)}
        return rows >= 0, vals[:, :m], vals[:, m: 2 * m], pressures

    def _locate(self, i: int, run) -> None:
        """Where world ``i``'s trace signals are in its ``run``'s pipeline arrays (Session.signals' row): ``u``
        in LANE; ``applied``, ``p1``, ``p2`` in PHYS."""
        prog = run.prog
        index = {j.name: k for k, j in prog.external_joints}
        valves = tuple(name for name in self.task.external if "p1" in prog.phys_names[index[name]])
        if self.valves is None:
            self.valves = valves
            m, p = self.task.n, self.task.n + 2 * len(valves)
            self._lj, self._lc = np.zeros((self.n, m), dtype=np.int64), np.zeros((self.n, m), dtype=np.int64)
            self._pj, self._pc = np.zeros((self.n, p), dtype=np.int64), np.zeros((self.n, p), dtype=np.int64)
        elif valves != self.valves:
            raise ValueError(f"worlds: expected the same servo_valve joints in every world ({self.valves}), "
                             f"got {valves}")
        joints = [index[name] for name in self.task.external]
        self._lj[i] = joints
        self._lc[i] = [prog.lane_names[j].index("u") for j in joints]
        self._pj[i] = joints + [index[name] for name in valves for _ in (0, 1)]
        self._pc[i] = ([prog.phys_names[j].index("applied") for j in joints]
                       + [prog.phys_names[index[name]].index(col) for name in valves for col in ("p1", "p2")])
        self._lanes[i], self._physes[i], self._runs[i], self._rows[i] = prog.LANE, prog.PHYS, run, prog.n_rows

    def info(self, t: np.ndarray, status: np.ndarray, sessions, moved: np.ndarray,
             applied: np.ndarray | None = None, located: bool = False) -> dict[str, Any]:
        """The step's ``info`` of every world in Gymnasium's vector form (an array per key, its ``_key`` mask):
        ``t`` (s), ``status``, ``error`` (rad, per joint, at ``t``) for the worlds ``moved``; of the sample the
        action was applied at (the trace's row there): ``torque`` (N m per joint, the actuator's torque at the
        joint), ``command`` (N m per joint, what was sent), ``pressures`` (Pa: servo_valve joint -> [p_A, p_B])."""
        have, command, torque, pressures = self.signals(sessions, moved, applied, located)  # zeros where not have
        every = moved.all()
        # every key's mask its own array (Gymnasium's vector form: a wrapper's _add_info writes into them)
        out: dict[str, Any] = {
            "t": t if every else np.where(moved, t, 0.0), "_t": moved.copy(),
            "status": status if every else np.where(moved, status, None), "_status": moved.copy(),
            "error": self.error.copy() if every else np.where(moved[:, None], self.error, 0.0),
            "_error": moved.copy(),
        }
        if have.any():
            out["torque"], out["_torque"] = torque, have.copy()
            out["command"], out["_command"] = command, have.copy()
            p: dict[str, np.ndarray] = {}
            for name, arr in pressures.items():
                p[name], p[f"_{name}"] = arr, have.copy()
            out["pressures"], out["_pressures"] = p, have
        return out


def observation_arrays(o: Observation, columns: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """One Observation as the arrays of a batch's (1, joints, 5) observation and (1, joints) due mask."""
    obs = np.zeros((1, len(columns), 5))
    due = np.zeros((1, len(columns)), dtype=bool)
    for e, c in enumerate(columns):
        j = o.joints.get(c)
        if j is not None:
            obs[0, e] = (j.y, j.y_dot, j.ref, j.ref_d, j.ref_dd)
            due[0, e] = True
    return obs, due


def world_info(info: Mapping[str, Any], i: int) -> dict[str, Any]:
    """World ``i``'s ``info`` as a single environment's dict, from the vector form (its masks read, dropped)."""
    out: dict[str, Any] = {}
    for key, value in info.items():
        mask = info.get(f"_{key}")
        if key.startswith("_") or mask is None or not mask[i]:
            continue
        if isinstance(value, dict):
            out[key] = world_info(value, i)
        elif key == "t":
            out[key] = float(value[i])
        elif key == "status":
            out[key] = value[i]
        else:
            out[key] = value[i].copy()
    return out
