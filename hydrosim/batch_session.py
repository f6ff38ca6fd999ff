"""The step API over N worlds at once: ``hydrosim.open(..., worlds=N)`` (or :class:`BatchSession` of N scenarios).

    import hydrosim
    with hydrosim.open("elbow_hydraulic_sine", external=["elbow"], worlds=8) as b:
        obs = b.reset(seed=range(8))                  # one Observation per world; world i seeded i
        while not all(o.done for o in obs):
            obs = b.step([{"elbow": 5e4 * (o.joints["elbow"].ref - o.joints["elbow"].y)} if not o.done else {}
                          for o in obs])
        b.reset(seed=42, world=3)                     # one world starts again, the others go on

Each world is a :class:`hydrosim.session.Session` of its own scenario (the worlds may differ: pass a list of
scenarios), with the same rules: ``step`` takes one command set per world (a mapping or a sequence, as
``Session.step``), applies each at its world's current sample and runs that world to its next sample where an
external joint is due. A world whose run has ended is left as it is (its last observation is returned, its
commands are ignored) until ``reset(world=i)`` restarts it. Every world's trace is the one its Session alone
would give (tests/test_batch.py). Bad commands raise before any world is stepped.

The list form steps one world after the other, each through its Session's step boundary. The array form
(``step(U)`` with U of shape (N, joints), or (N, k, joints) for k samples; ``skip=`` worlds that stay;
``arrays=True`` for a :class:`BatchObservation` of arrays) checks every world's commands at once, writes them
straight into the worlds' pipeline arrays and advances every world in one compiled loop over the worlds
(:func:`hydrosim.core.stepping.hold`), with no per-world Python object; a world's fault edge, end or failure
is then handled by its Run in Python. ``threads=N`` splits the worlds into N shares stepped at once (the
calling thread and helper threads; it gains only where cores are free: docs/serving.md, docs/performance.md).
A world whose scenario has a Python law on another joint steps through its Session (Python runs at its
samples). The worlds of one model key run on one compiled model, read only (:func:`hydrosim.core.batch.shared_model`;
docs/serving.md, "The step boundary"). Every world's trace is its lone Session's, bit for bit (tests/test_batch.py).
A BatchSession is driven from one thread at a time (the array form steps the worlds' runs itself, not
through each Session's lock).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hydrosim.core import pipeline as pl
from hydrosim.core import stepping
from hydrosim.core import threads as threads_mod
from hydrosim.core.batch import shared_model
from hydrosim.core.scenario import Scenario
from hydrosim.core.timer import keep_timer, timer_off
from hydrosim.core.trace import Trace
from hydrosim.interrupts import deferring, interruptible
from hydrosim.observations import BatchObservation, Observation, batch_observation
from hydrosim.session import Session, policy_array


def _stay(skip, ended: np.ndarray) -> np.ndarray | None:
    """The worlds a step leaves where they are: ``skip`` (N booleans, as step checks them) or ended; None when
    ``skip`` is not N booleans (step's checks then raise)."""
    stay = np.asarray(skip)
    return stay | ended if stay.shape == ended.shape and stay.dtype == np.bool_ else None


class BatchSession:
    """N worlds driven step by step together (see the module docstring)."""

    def __init__(self, scenarios: Sequence[Scenario], external: Iterable[str], *, command: str = "torque",
                 threads: int = 1):
        scenarios = list(scenarios)
        if not scenarios:
            raise ValueError("worlds: expected at least one")
        if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
            raise ValueError(f"threads: expected a whole number >= 1, got {threads!r}")
        # the array form's worlds split into this many contiguous shares, each stepped by one thread (the calling
        # one and persistent helpers): faster only where the cores are free (docs/serving.md, "Threads")
        self.threads = min(threads, len(scenarios))
        self._helpers: list[threads_mod.Helper] = []
        external = tuple(external)
        self._models: dict[tuple, object] = {}  # the worlds' shared compiled models, one per model key
        self.sessions = [Session(sc, external, command=command, record=False,
                                 model=shared_model(sc, self._models)) for sc in scenarios]
        if len({s.columns for s in self.sessions}) > 1:
            raise ValueError("worlds: expected scenarios whose external joints come in the same order")
        n = len(scenarios)
        self._last: list[Observation | None] = [None] * n
        self._buffers = stepping.buffers(n, len(self.sessions[0].columns))
        self._ended = np.zeros(n, dtype=bool)  # world i's run has ended
        self._observed = np.zeros(n, dtype=bool)  # the arrays hold world i's current observation
        self._fresh = np.zeros(n, dtype=bool)  # world i moved in the compiled boundary: _last[i] is stale
        self._list: tuple | None = None  # (the runs, their shares' world lists, the entry, the timer)
        self._lohi = self._spools = None
        self._start0 = np.zeros(n, dtype=np.int64)
        self._slow, self._chunk = False, 1
        self._ready = False
        self._status = np.full(n, "running", dtype=object)
        self._applied = np.full(n, -1, dtype=np.int64)  # world i's Session.applied_row (-1: None)

    def __len__(self) -> int:
        return len(self.sessions)

    def reset(self, seed: int | Iterable[int] | None = None, world: int | None = None, *,
              scenario: Scenario | None = None):
        """Start every world again (``seed``: one for all, or one per world), or only ``world`` (its seed an int;
        ``scenario``: that world runs this scenario from now on, e.g. one with other parameters).
        Returns the list of every world's observation (``world`` given: that world's observation)."""
        n = len(self.sessions)
        if world is not None:
            if isinstance(world, bool) or not isinstance(world, int) or not 0 <= world < n:
                raise ValueError(f"world: expected 0 .. {n - 1}, got {world!r}")
            if seed is not None and not isinstance(seed, int):
                raise TypeError("seed: one world takes one int seed")
            if scenario is not None:
                old = self.sessions[world]
                self.sessions[world] = Session(scenario, old.external, command=old.command_kind, record=False,
                                               model=shared_model(scenario, self._models))
                old.close()
            self._last[world] = self.sessions[world].reset(seed)
            self._changed(world)
            return self._last[world]
        if scenario is not None:
            raise ValueError("scenario: only with world= (one world's scenario)")
        seeds = [seed] * n if seed is None or isinstance(seed, int) else list(seed)
        if len(seeds) != n:
            raise ValueError(f"seed: expected one per world ({n}), got {len(seeds)}")
        self._last = [s.reset(sd) for s, sd in zip(self.sessions, seeds, strict=True)]
        self._changed(None)
        return list(self._last)

    def _changed(self, world: int | None) -> None:
        """World ``world`` (None: every world) was reset: its observation and its bounds are new."""
        sel = slice(None) if world is None else world
        self._observed[sel] = False
        self._fresh[sel] = False
        self._ended[sel] = [o.done for o in self._last] if world is None else self._last[world].done
        for i in range(len(self.sessions)) if world is None else (world,):
            self._applied_of(i)
        self._lohi = self._spools = self._list = None
        self._ready = all(o is not None for o in self._last)  # every world was reset

    def step(self, commands: Sequence[Mapping[str, float] | Iterable[float] | None] | np.ndarray,
             k: int | None = None, *, skip: Sequence[bool] | np.ndarray | None = None,
             arrays: bool = False) -> list[Observation] | BatchObservation:
        """One command set per world; every running world goes to its next external sample (a world given
        None instead of commands stays where it is).

        ``commands`` may instead be an array of torques (or spool commands) of shape (N, len(columns)), or
        (N, k, len(columns)) for k samples: then every world runs ``k`` samples (held, or row s at the s-th)
        in one compiled call (:func:`hydrosim.core.stepping.hold`); ``skip`` (N booleans) names worlds that
        stay where they are; ``arrays=True`` returns a :class:`BatchObservation` (arrays over the worlds, no
        per-world objects) instead of the list of Observations."""
        if not self._ready:
            raise RuntimeError("reset() first")
        if isinstance(commands, np.ndarray):
            return self._step_array(commands, k, skip, arrays)
        if skip is not None or k not in (None, 1):
            raise ValueError("k and skip: only with an array of commands")
        commands = list(commands)
        if self._fresh.any():
            self.observations()  # worlds the array form moved: their Observations
        if len(commands) != len(self.sessions):
            raise ValueError(f"commands: expected one entry per world ({len(self.sessions)}), got {len(commands)}")
        for i, (s, c) in enumerate(zip(self.sessions, commands, strict=True)):  # every world's commands valid
            if c is not None and not self._last[i].done:
                s.check(c)
        for i, (s, c) in enumerate(zip(self.sessions, commands, strict=True)):
            if c is not None and not self._last[i].done:
                self._last[i] = s.step(c)
                self._ended[i], self._observed[i] = self._last[i].done, False
                self._applied_of(i)
        return self.arrays() if arrays else list(self._last)

    @property
    def columns(self) -> tuple[str, ...]:
        """The external joints in the order of a command array's last axis (the scenario's joint order)."""
        return self.sessions[0].columns

    def step_policy(self, gain: Any, k: int, offset: Any = None, *, skip: Sequence[bool] | np.ndarray | None = None,
                    arrays: bool = False) -> list[Observation] | BatchObservation:
        """Every world runs ``k`` samples under the linear law of :meth:`hydrosim.session.Session.step_policy`,
        computed in the compiled loop; ``gain`` of shape (joints, 5 joints) for all worlds or (N, joints,
        5 joints) one per world, ``offset`` (joints,) or (N, joints). Torques only."""
        if self.sessions[0].command_kind != "torque":
            raise ValueError("step_policy: only with command='torque' (the law's output is a torque, N m)")
        n_w, n_e = len(self.sessions), len(self.columns)
        g = np.asarray(gain, dtype=np.float64)
        o = np.zeros(n_e) if offset is None else np.asarray(offset, dtype=np.float64)
        g = np.broadcast_to(g, (n_w, *g.shape)) if g.ndim == 2 else g
        o = np.broadcast_to(o, (n_w, *o.shape)) if o.ndim == 1 else o
        if g.shape[:1] != (n_w,) or o.shape[:1] != (n_w,):
            raise ValueError(f"gain, offset: expected one for all worlds or one per world ({n_w})")
        policy = np.stack([policy_array(g[i], o[i], n_e) for i in range(n_w)])
        if self._slow and any(not s.run.holdable for s in self.sessions if not s.run.ended):
            raise RuntimeError("step_policy: a Python law runs at some world's samples; step it with step()")
        if not self._ready:
            raise RuntimeError("reset() first")
        return self._step_array(np.zeros((n_w, n_e)), k, skip, arrays, policy)

    def _step_array(self, commands: np.ndarray, k: int | None, skip, arrays: bool,
                    policy: np.ndarray = stepping.NO_POLICY):
        one = k is None or type(k) is int and k == 1
        if one and policy is stepping.NO_POLICY and commands.dtype == np.float64 and \
                commands.shape == self._buffers[0].shape[:2] and commands.flags.c_contiguous:
            runs, groups, hold, timer = self._world_list()
            if not self._slow:  # the common call: one sample per world, every world holdable
                stay = self._ended if skip is None else _stay(skip, self._ended)
                prepare, lo, hi, x0, g, valve, U, count = self._prepared
                if stay is not None and prepare(commands, lo, hi, stay, x0, g, valve, U, count) < 0:  # else the
                    use = ~stay  # checks below raise
                    return self._run_held(runs, groups, hold, timer, U, 1, use, use, arrays, policy, commands, count)
        n_w, n_e = len(self.sessions), len(self.columns)
        if commands.dtype.kind not in "fiu":
            raise TypeError(f"commands: expected an array of numbers, got dtype {commands.dtype}")
        if commands.ndim == 2 and commands.shape == (n_w, n_e):
            U = np.array(commands, dtype=np.float64, order="C")[:, None, :]  # C: the typed entry reads C arrays
            n = 1 if k is None else k
        elif commands.ndim == 3 and commands.shape[0] == n_w and commands.shape[2] == n_e and commands.shape[1] >= 1:
            U = np.array(commands, dtype=np.float64, order="C")
            n = U.shape[1] if k is None else k
            if n != U.shape[1]:
                raise ValueError(f"commands: expected {n} samples (k) on axis 1, got {U.shape[1]}")
        else:
            raise ValueError(f"commands: expected shape ({n_w}, {n_e}) or ({n_w}, k, {n_e}) (worlds, [samples,] "
                             f"external joints {', '.join(self.columns)}), got {commands.shape}")
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"k: expected a whole number of samples >= 1, got {k!r}")
        if skip is None:
            use = ~self._ended
        else:
            stay = np.asarray(skip)
            if stay.shape != (n_w,) or stay.dtype != np.bool_:
                raise ValueError(f"skip: expected {n_w} booleans, one per world")
            use = ~(stay | self._ended)
        lo, hi, bounded = self._bounds()
        unit = "spool command" if self.sessions[0].command_kind == "spool" else "command"
        if not np.isfinite(U).all() and (bad := ~np.isfinite(U) & use[:, None, None]).any():
            w, s, e = np.argwhere(bad)[0]
            raise ValueError(f"world {w}: {self.columns[e]}: expected a finite {unit}, got {U[w, s, e]}")
        if bounded and (bad := ((U < lo[:, None, :]) | (U > hi[:, None, :])) & use[:, None, None]).any():
            w, s, e = np.argwhere(bad)[0]
            raise ValueError(f"world {w}: {self.columns[e]}: expected a {unit} in [{lo[w, e]:g}, {hi[w, e]:g}] "
                             f"(the spool's range), got {U[w, s, e]:g}")
        raw = U
        spool = self._spool()
        if spool is not None:
            x0, g, valve = spool
            U = np.where(valve[:, None, :], (U - x0[:, None, :]) * g[:, None, :], U)
        if not U.flags.c_contiguous:  # the typed entry (_world_list) reads C arrays
            U = np.ascontiguousarray(U)
        policy = policy if policy.flags.c_contiguous else np.ascontiguousarray(policy)
        runs, groups, hold, timer = self._world_list()
        fast = np.array([use[i] and r.holdable for i, r in enumerate(runs)]) if self._slow else use
        return self._run_held(runs, groups, hold, timer, U, n, use, fast, arrays, policy, raw, fast * np.int64(n))

    def _run_held(self, runs, groups, hold, timer, U, n, use, fast, arrays, policy, raw, todo):
        """The worlds ``fast`` through the compiled boundary, ``todo`` samples each (in chunks of at most
        ``self._chunk``), then the worlds ``use & ~fast`` through their Sessions; the observations."""
        obs, due, t, out = self._buffers
        start = self._start0  # read by the compiled loop only for k commands per world (U of k rows)
        chunk = self._chunk
        while True:
            count = todo if n <= chunk else np.minimum(todo, chunk)
            try:
                if deferring():
                    with interruptible(), timer:
                        stopped = self._hold(hold, groups, U, start, count, policy)
                else:
                    with timer:
                        stopped = self._hold(hold, groups, U, start, count, policy)
            except KeyboardInterrupt as exc:  # between two chunks: every world stops where it is
                for i in np.flatnonzero(todo):
                    runs[i].interrupted(exc)
                    self._last[i] = self.sessions[i].observe()
                    self._ended[i], self._fresh[i], self._observed[i] = True, False, False
                break
            if not stopped and n <= chunk and not self._slow:  # every world given samples ran them all and
                # waits at its next one, its observation in the arrays
                np.copyto(self._applied, out[:, stepping.D_APPLIED], where=fast)
                for session, a in zip(self.sessions, self._applied.tolist(), strict=True):
                    session.applied_row = None if a < 0 else a
                self._observed |= fast
                self._fresh |= fast
                return self.arrays() if arrays else self.observations()
            ran = count > 0
            done = out[:, stepping.D_SAMPLES] * ran
            start = start + done
            todo = todo - done
            other = out[:, stepping.D_CODE] != pl.NEED_PYTHON  # compared once per chunk
            odd = np.flatnonzero(ran & other) if other.any() else ()
            for i in odd:  # a fault edge, the end or a failure: the run goes on (or ends) in Python
                runs[i].settle(int(out[i, stepping.D_CODE]))
                if not runs[i].waiting:
                    todo[i] = 0
                self._ended[i] = runs[i].ended
                self._observed[i] = False
            np.copyto(self._applied, out[:, stepping.D_APPLIED], where=ran)
            if ran.all():
                for session, a in zip(self.sessions, out[:, stepping.D_APPLIED].tolist(), strict=True):
                    session.applied_row = a
            else:
                for i, a in zip(np.flatnonzero(ran).tolist(), out[ran, stepping.D_APPLIED].tolist(), strict=True):
                    self.sessions[i].applied_row = a
            if not todo.any():
                break
        moved = fast & (out[:, stepping.D_CODE] == pl.NEED_PYTHON)
        np.copyto(self._observed, moved, where=fast)  # the moved worlds' observation is in the arrays
        self._fresh |= fast
        for i in np.flatnonzero(use & ~fast) if self._slow else ():  # Python code at these worlds' samples:
            # their Sessions step them
            self._last[i] = self.sessions[i].step(raw[i, 0] if raw.shape[1] == 1 else raw[i], k=n)
            self._ended[i], self._observed[i] = self._last[i].done, False
            self._applied_of(i)
        if arrays:
            return self.arrays()
        return self.observations()

    def observations(self) -> list[Observation]:
        """Every world's observation at its current sample (as ``step`` returns them)."""
        for i in np.flatnonzero(self._fresh):
            s = self.sessions[i]
            self._last[i] = s.observe()
        self._fresh[:] = False
        return list(self._last)

    def arrays(self) -> BatchObservation:
        """Every world's observation at its current sample as arrays over the worlds (:class:`BatchObservation`)."""
        obs, due, t, _ = self._buffers
        # observed in Python (reset, an edge, the end, a Python law)
        for i in np.flatnonzero(~self._observed) if not self._observed.all() else ():
            o = self._last[i] if not self._fresh[i] else self.sessions[i].observe()
            self._last[i], self._fresh[i] = o, False
            t[i] = o.t
            for e, c in enumerate(self.columns):
                due[i, e] = c in o.joints
                if c in o.joints:
                    obs[i, e] = tuple(getattr(o.joints[c], f) for f in stepping.OBS)
            self._observed[i] = True
        done = self._ended.copy()
        status = self._status.copy()
        for i in np.flatnonzero(done) if done.any() else ():
            status[i] = self._last[i].status
        return batch_observation(t.copy(), obs.copy(), due.copy(), done, status, self._applied.copy())

    def _applied_of(self, i: int) -> None:
        """World ``i`` was reset or stepped by its Session: its applied row into the array."""
        row = self.sessions[i].applied_row
        self._applied[i] = -1 if row is None else row

    def _bounds(self) -> tuple[np.ndarray, np.ndarray, bool]:
        if self._lohi is None:
            pairs = [s.command_bounds for s in self.sessions]
            lo, hi = np.stack([p[0] for p in pairs]), np.stack([p[1] for p in pairs])
            self._lohi = (lo, hi, bool(np.isfinite(lo).any() or np.isfinite(hi).any()))
        return self._lohi

    def _spool(self):
        if self.sessions[0].command_kind != "spool":
            return None
        if self._spools is None:
            arrs = [s.spool_arrays() for s in self.sessions]
            self._spools = tuple(np.stack([a[c] for a in arrs]) for c in range(3))
        return self._spools

    def _world_list(self) -> tuple:
        """The worlds' runs, their world list, the compiled boundary's entry for it and the timer context; built
        again after a reset (:meth:`_changed`: a world's run is new)."""
        if self._list is None:
            runs = [s.run for s in self.sessions]
            cols = self.columns
            n_w, n_e = len(runs), len(cols)
            # the worlds in contiguous shares, one per thread (the first on the caller's; one share: every world)
            edges = np.linspace(0, n_w, self.threads + 1).round().astype(int).tolist()
            groups = [(lo, hi, stepping.world_list([r.world(cols) for r in runs[lo:hi]]))
                      for lo, hi in zip(edges[:-1], edges[1:], strict=True)]
            while len(self._helpers) < self.threads - 1:
                self._helpers.append(threads_mod.Helper(f"hydrosim-worlds-{len(self._helpers) + 1}"))
            # numba's dispatch types every argument per call; the arrays _step_array passes are float64 / int64
            # C arrays of these ranks (np.array(order="C"), np.stack, np.where of C arrays, np.zeros; made so
            # before each call if not), so the entry is typed once (every share's world list has one type)
            hold = stepping.entry(groups[0][2], np.zeros((n_w, 1, n_e)), np.zeros(n_w, dtype=np.int64),
                                  np.zeros(n_w, dtype=np.int64), *self._buffers, stepping.NO_POLICY)
            # the one-sample call's checks and conversion in one compiled pass (stepping.prepare), on buffers
            # of these types every call: the commands of a call are C float64 (n_w, n_e), as step checks
            lo, hi, _ = self._bounds()
            spool = self._spool()
            x0, g, valve = spool if spool is not None else (np.zeros((n_w, n_e)), np.ones((n_w, n_e)),
                                                            np.zeros((n_w, n_e), dtype=bool))
            U1, count = np.zeros((n_w, 1, n_e)), np.zeros(n_w, dtype=np.int64)
            prepare = stepping.prepare_entry(np.zeros((n_w, n_e)), lo, hi, self._ended, x0, g, valve, U1, count)
            self._prepared = (prepare, lo, hi, x0, g, valve, U1, count)
            # $HYDROSIM_MUJOCO_TIMER is read here, once per reset (the environment costs microseconds a step)
            self._list = (runs, groups, hold, timer_off(keep_timer()))
            self._slow = any(r.prog.python_joints or r.on_chunk is not None or r.progress is not None for r in runs)
            self._chunk = min(max(1, r.segment_rows // max(1, min(r.prog.every[i] for i, _ in r.prog.external_joints)))
                              for r in runs)
        return self._list

    def _hold(self, hold, groups, U, start, count, policy) -> int:
        """One compiled call over every world: on this thread, or each share of the worlds on its own thread
        (``threads``; every world's arrays are its own, so the shares run at once and each world's result is
        the one a single loop gives). Returns how many worlds stopped short (:func:`hydrosim.core.stepping.hold`)."""
        obs, due, t, out = self._buffers
        if len(groups) == 1:
            return hold(groups[0][2], U, start, count, obs, due, t, out, policy)
        per_world = policy.shape[0] > 1
        calls = [(g, U[lo:hi], start[lo:hi], count[lo:hi], obs[lo:hi], due[lo:hi], t[lo:hi], out[lo:hi],
                  policy[lo:hi] if per_world else policy) for lo, hi, g in groups]
        for helper, args in zip(self._helpers, calls[1:], strict=False):
            helper.start(lambda args=args: hold(*args))
        stopped = 0
        try:
            stopped += hold(*calls[0])
        finally:  # every share has finished before this call returns (or raises)
            for helper in self._helpers[:len(calls) - 1]:
                stopped += helper.join()
        return stopped

    def close(self) -> list[Trace | None]:
        """End every world where it is; their traces."""
        for helper in self._helpers:
            helper.close()
        self._helpers = []
        return [s.close() for s in self.sessions]

    def __enter__(self) -> BatchSession:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def open_worlds(scenario: Scenario | str | Path | Sequence[Scenario], external: Iterable[str], worlds: int | None,
                *, overrides: Mapping[str, Any] | None = None, command: str = "torque",
                allow_code: bool = False, threads: int = 1) -> BatchSession:
    """A :class:`BatchSession` of ``worlds`` copies of a scenario (a Scenario, a file or a bundled name), or of
    the given list of scenarios (``worlds`` None or their number); ``threads`` as BatchSession's."""
    from hydrosim.core.scenario import load

    if isinstance(scenario, (list, tuple)):
        scenarios = list(scenario)
        if worlds is not None and worlds != len(scenarios):
            raise ValueError(f"worlds: {worlds} given with {len(scenarios)} scenarios")
        if overrides:
            scenarios = [sc.replace(overrides) for sc in scenarios]
    else:
        if isinstance(worlds, bool) or not isinstance(worlds, int) or worlds < 1:
            raise ValueError(f"worlds: expected a whole number >= 1, got {worlds!r}")
        if not isinstance(scenario, Scenario):
            scenario = load(scenario, overrides, allow_code=allow_code)
        elif overrides:
            scenario = scenario.replace(overrides)
        scenarios = [scenario] * worlds
    return BatchSession(scenarios, external, command=command, threads=threads)
