"""Drive the arm from your own loop: a step API on the same compiled pipeline as a scenario run.

    import hydrosim
    with hydrosim.open("elbow_hydraulic_sine", external=["elbow"], out="runs/mine") as s:
        obs = s.reset(seed=0)
        while not obs.done:
            j = obs.joints["elbow"]
            obs = s.step({"elbow": 5e4 * (j.ref - j.y)})   # one control period's command, N m
    # the run directory is written on close, exactly as `hydrosim run` writes it

The external joints keep their scenario's actuators, sensors (noise, quantization, sensor faults) and
faults; the other joints keep their scenario controllers. ``step`` applies the commands at the current
sample of the external joints that are due there and runs the simulation to the next sample at which an
external joint is due (with several control periods, the due joints of each sample are in
``obs.due``). ``command="torque"`` (default): commands are joint torques in N m (for a ``servo_valve``
joint, the equivalent torque u of its linearisation: spool command x0 + u/g); ``command="spool"``: a
``servo_valve`` joint takes its normalised spool command (-1..1) instead, other joints stay in N m.

``step(commands, k=n)`` runs n samples in one call with the commands held (or an array of shape (n, joints),
row s at the s-th sample) and returns the observation at the last; a numpy array's columns are
:attr:`Session.columns`. Such a call runs in one compiled loop (:mod:`hydrosim.core.stepping`): the commands
are checked once and written straight into the pipeline's arrays, no dictionary or Observation per sample,
the traces bit for bit those of n single steps (tests/test_session.py). A run whose scenario has a Python law
on another joint steps one sample at a time in Python (its law runs at its samples). ``step(u)`` of one
float64 array of (joints,) takes the thinnest path: one compiled call checks the commands, runs the sample and
leaves the observation's numbers in one flat array (docs/serving.md, "The step boundary"). What a step returns
is in :mod:`hydrosim.observations`.

Bad arguments are one line naming the argument (:class:`hydrosim.errors.InputError`): ``external`` that is
a string, empty, repeats a joint or names one the scenario lacks; ``command`` other than torque or spool;
a ``seed`` that is not an integer >= 0 (``True`` and ``1.5`` included). Bad commands (not finite, out of
their range (:meth:`Session.command_range`), an unknown or missing joint, not a number) raise
``ValueError``, ``KeyError`` or ``TypeError`` before anything changes, and the session stays usable; a
session whose run has ended (``obs.done``: complete, diverged or failed) raises on ``step`` until
``reset``. A session may be used from several threads: its calls are serialised (one ``step`` at a time,
each applied whole; a step after the end raises as above).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from hydrosim.core import model_cache, stepping
from hydrosim.core import pipeline as pl
from hydrosim.core.batch import shared_model
from hydrosim.core.scenario import Scenario
from hydrosim.core.simulation import Run, Simulation
from hydrosim.core.timer import keep_timer, timer_off
from hydrosim.core.trace import Trace
from hydrosim.errors import InputError
from hydrosim.interrupts import deferring, interruptible
from hydrosim.observations import JointObservation, Observation, joint_observation, running
from hydrosim.step_warmup import warm_step_path

COMMANDS = ("torque", "spool")


def external_joints(scenario: Scenario, external: Any) -> tuple[str, ...]:
    """``external`` (an iterable of joint names of ``scenario``) as a tuple, checked: not a string, not
    empty, no repeats, every name a joint of the scenario; else :class:`InputError` naming the argument."""
    names = ", ".join(scenario.joint_names)
    if isinstance(external, (str, bytes)):
        raise InputError("external", repr(external), f"expected a list of joint names, not a string "
                         f"(e.g. [{external!r}]); joints of {scenario.name}: {names}")
    try:
        given = tuple(external)
    except TypeError:
        raise InputError("external", repr(external), f"expected a list of joint names of {scenario.name}: "
                         f"{names}") from None
    if not given:
        raise InputError("external", "[]", f"expected at least one joint of {scenario.name}: {names}")
    for name in given:
        if not isinstance(name, str) or name not in scenario.joint_names:
            raise InputError("external", repr(name), f"expected a joint of {scenario.name}: {names}")
    if len(set(given)) != len(given):
        raise InputError("external", repr(list(given)), "expected each joint once")
    return given


def check_seed(seed: Any, key: str = "seed") -> int | None:
    """``seed`` as an int (None stays None): an integer >= 0 (a bool, a float such as 1.5 or 1.0, a string
    are refused with :class:`InputError` naming ``key``)."""
    import numpy as np

    if seed is None:
        return None
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise InputError(key, repr(seed), "expected an integer >= 0 (or None)")
    if seed < 0:
        raise InputError(key, repr(seed), "expected an integer >= 0 (or None)")
    return int(seed)


#: numpy's float64 dtype (the builtin dtypes are singletons: ``is`` costs less than ``==`` on the step path;
#: another float64, as one of the other byte order, takes the ordinary path)
_F64 = np.dtype(np.float64)


class Session:
    """A scenario run driven step by step (see the module docstring); made by :func:`hydrosim.open`."""

    def __init__(self, scenario: Scenario, external: Iterable[str], *, command: str = "torque",
                 out: str | Path | None = None, record: bool = True, model: Any = None):
        if not isinstance(scenario, Scenario):
            raise InputError("scenario", repr(scenario), "expected a Scenario (hydrosim.open takes a file or a name)")
        self.external = external_joints(scenario, external)
        if not isinstance(command, str) or command not in COMMANDS:
            raise InputError("command", repr(command), "expected 'torque' or 'spool'")
        self.scenario, self.command_kind, self.out, self.record = scenario, command, out, record
        # a compiled model to run on, read only (``model``: a BatchSession's worlds share one, see
        # hydrosim.core.batch.shared_model), for the scenarios of its model key
        self._model = None if model is None else (model_cache.model_key(scenario), model, scenario)
        self._sim: Simulation | None = None
        self._run: Run | None = None
        self.applied_row: int | None = None
        self.trace: Trace | None = None
        # one call at a time: a step is measured, commanded and advanced whole (threads wait their turn)
        self._lock = threading.RLock()
        self._columns = tuple(j.name for j in scenario.joints if j.name in self.external)
        self._command_ranges()
        self._data = None  # the MuJoCo data of a run no longer used, for the next Simulation on its model
        self._spool: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._worlds: tuple | None = None  # (the run, the compiled boundary's world list of it)
        self._buffers = stepping.buffers(1, len(self._columns))
        self._counts = (np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64))
        self._shape1 = (len(self._columns),)
        # where each external joint's numbers start in the one-sample path's flat record (stepping.IO_JOINT)
        self._io_joints = tuple((c, stepping.IO_JOINT + stepping.IO_PER_JOINT * e) for e, c in enumerate(self._columns))
        self._one: tuple | None = None  # (the run, what _step1 calls for it)
        warm_step_path(Session)

    # -- the loop ------------------------------------------------------------------------------------
    def _command_ranges(self) -> None:
        """The external joints' command ranges of this scenario (the spool's limits for ``command="spool"``)."""
        self._ranges = {name: self._range(name) for name in self.external}
        self._lo = np.array([self._ranges[c][0] for c in self._columns])
        self._hi = np.array([self._ranges[c][1] for c in self._columns])
        self._lo_list, self._hi_list = self._lo.tolist(), self._hi.tolist()

    def reset(self, seed: int | None = None, scenario: Scenario | None = None) -> Observation:
        """Start a new run (``seed``: an integer >= 0, the scenario's seed for every random draw; None: the
        scenario's own). ``scenario``: run it from now on (same external joints; an environment's next episode),
        the run in progress dropped untraced, the shared model and the MuJoCo data kept (docs/envs.md, "Speed")."""
        seed = check_seed(seed)
        with self._lock:
            if scenario is not None:
                self._renew(scenario)
            if seed is not None and seed != self.scenario.seed:
                self.scenario = self.scenario.replace({"seed": seed})
                self._sim = None
            if self._sim is None:
                shared = self._model
                # the model's key is known for the scenario the Session was made with (read once, not per reset);
                # another scenario shares it only if its key is the same and no fault of it writes the model
                model = None if shared is None else shared[1] if self.scenario is shared[2] else \
                    shared_model(self.scenario, {shared[0]: shared[1]})
                old, self._data = self._data, None
                data, spare = old[1:] if old is not None and model is old[0] else (None, None)  # the last run's
                self._sim = Simulation(self.scenario, model=model, data=data, spare=spare)  # on the same model
            self.trace = None
            self.applied_row = None
            self._run = self._sim.start(external=self.external, reuse=True)  # the run before it is dropped
            self._run.advance()
            self._spool = self._spool_arrays()
            return self._observe()

    def _renew(self, scenario: Scenario) -> None:
        """Take ``scenario`` for the next run (see :meth:`reset`); the run in progress is dropped."""
        if not isinstance(scenario, Scenario) or self.out is not None or \
                tuple(j.name for j in scenario.joints if j.name in self.external) != self._columns:
            raise InputError("scenario", getattr(scenario, "name", repr(scenario)), "expected a Scenario with the "
                             f"external joints {', '.join(self._columns)}, in a Session writing no run directory")
        if self._sim is not None:
            self._data = (self._sim.model, self._sim.data, self._sim.program)
        self._run, self._sim, self.scenario = None, None, scenario
        self._command_ranges()

    def step(self, commands: Mapping[str, float] | Iterable[float] | np.ndarray, k: int | None = None) -> Observation:
        """Apply the due external joints' commands at this sample and run to the next one; ``k`` samples: the
        commands held over k samples of the external joints (a mapping then names every external joint), or an
        array of shape (k, len(columns)), row s for the s-th sample. A numpy array's columns are
        :attr:`columns`; an array goes straight into the pipeline (no dictionaries per sample). Returns the
        observation at the last of the k samples (earlier if the run ends)."""
        if k is None and type(commands) is np.ndarray and commands.shape == self._shape1 and \
                commands.dtype is _F64 and (obs := self._step1(commands)) is not None:
            return obs
        with self._lock:
            run = self._require()
            if run.ended:
                raise RuntimeError(f"the run has ended ({run.status}); reset() starts a new one")
            U, n = self.command_array(run, commands, k)
            if not run.holdable:  # Python code runs at its samples: one sample at a time through Run.advance
                for s in range(n):
                    row = U[0 if U.shape[0] == 1 else s]
                    due = set(run.prog.due_external(run.k))
                    run.command({c: float(v) for c, v in zip(self.columns, row, strict=True) if c in due})
                    self.applied_row = run.k
                    run.advance()
                    if run.ended:
                        break
                return self._observe()
            return self._hold(run, U, n)

    @property
    def columns(self) -> tuple[str, ...]:
        """The external joints in the order of a command array's columns (and of the batch's observation
        arrays): the scenario's joint order."""
        return self._columns

    def command_array(self, run: Run, commands: Any, k: int | None = None) -> tuple[np.ndarray, int]:
        """``commands`` as an array of torques (N m) of shape (1 or k, len(columns)) and the sample count k,
        checked as :meth:`step` checks them (nothing is changed)."""
        if k is not None and (isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1):
            raise ValueError(f"k: expected a whole number of samples >= 1, got {k!r}")
        if isinstance(commands, np.ndarray) and commands.ndim in (1, 2) and commands.shape[-1] == len(self._columns):
            if commands.dtype.kind not in "fiu":
                raise TypeError(f"commands: expected an array of numbers, got dtype {commands.dtype}")
            U = np.array(commands, dtype=np.float64, ndmin=2)
            if commands.ndim == 2:
                if k is not None and k != U.shape[0]:
                    raise ValueError(f"commands: expected {k} rows (k), got {U.shape[0]}")
                if U.shape[0] < 1:
                    raise ValueError("commands: expected at least one row")
            n = U.shape[0] if commands.ndim == 2 else int(k or 1)
            self._check_array(U)
            return self._torque_array(U), n
        n = int(k or 1)
        torques = self._commands(run, commands)
        run.prog.set_external(run.k, torques)  # unknown, missing, non-numbers: raises, sets nothing unless valid
        if n > 1:
            missing = [c for c in self._columns if c not in torques]
            if missing:
                raise KeyError(f"k = {n}: expected a command for every external joint, none for {', '.join(missing)}")
        row = [float(torques[c]) if c in torques else 0.0 for c in self._columns]
        return np.array([row]), n

    def _check_array(self, U: np.ndarray) -> None:
        unit = {"spool": "spool command"}.get(self.command_kind, "command")
        if U.size <= 16:  # a few numbers: Python's scalar checks cost less than numpy's calls on tiny arrays
            cols, lo, hi = len(self._columns), self._lo_list, self._hi_list
            for n, x in enumerate(U.ravel().tolist()):
                e = n % cols
                if not math.isfinite(x):
                    raise ValueError(f"{self._columns[e]}: expected a finite {unit}, got {x}")
                if not lo[e] <= x <= hi[e]:
                    raise ValueError(f"{self._columns[e]}: expected a {unit} in [{lo[e]:g}, {hi[e]:g}] "
                                     f"(the spool's range), got {x:g}")
            return
        finite = np.isfinite(U)
        if not finite.all():
            s, e = np.argwhere(~finite)[0]
            raise ValueError(f"{self._columns[e]}: expected a finite {unit}, got {U[s, e]}")
        bad = (U < self._lo) | (U > self._hi)
        if bad.any():
            s, e = np.argwhere(bad)[0]
            raise ValueError(f"{self._columns[e]}: expected a {unit} in [{self._lo[e]:g}, {self._hi[e]:g}] "
                             f"(the spool's range), got {U[s, e]:g}")

    def _torque_array(self, U: np.ndarray) -> np.ndarray:
        if self._spool is None:
            return U
        x0, g, valve = self._spool
        return np.where(valve, (U - x0) * g, U)  # as _to_torque: u such that x0 + u/g is the spool command

    def step_policy(self, gain: Any, k: int, offset: Any = None) -> Observation:
        """Run ``k`` samples under a linear law computed in the compiled loop at each sample (no Python between
        them): external joint e's torque u_e = offset_e + sum_j gain[e, j] z_j, z the observation of every
        external joint in :attr:`columns` order, five numbers each (y, y_dot, ref, ref_d, ref_dd; rad, rad/s,
        rad, rad/s, rad/s^2). ``gain``: shape (joints, 5 joints), N m per unit of z; ``offset``: (joints,) N m
        (default 0). ``command="torque"`` only. Returns the observation after the k samples."""
        with self._lock:
            run = self._require()
            if run.ended:
                raise RuntimeError(f"the run has ended ({run.status}); reset() starts a new one")
            if self.command_kind != "torque":
                raise ValueError("step_policy: only with command='torque' (the law's output is a torque, N m)")
            _, n = self.command_array(run, np.zeros(len(self._columns)), k)
            policy = policy_array(gain, offset, len(self._columns))[None]
            if not run.holdable:
                raise RuntimeError("step_policy: a Python law runs at this run's samples (another joint's); "
                                   "step it with step()")
            return self._hold(run, np.zeros((1, len(self._columns))), n, policy)

    def _step1(self, u: np.ndarray) -> Observation | None:
        """``step(u)`` of one sample, ``u`` a float64 array of (joints,): the thin path (docs/serving.md, "The
        step boundary"): one compiled call (:func:`hydrosim.core.stepping.step_one`, without numba's type
        dispatch) checks the commands, writes them into the pipeline, runs the sample and leaves what the
        observation needs in one flat array. None (nothing changed) when it does not apply: no run, an ended run
        or one with Python code at its samples, an array not C-contiguous, or a bad command (then :meth:`step`'s
        checks raise as they always do)."""
        with self._lock:
            run = self._run
            one = self._one
            if one is None or one[0] is not run:
                one = self._one = (run, self._thin(run))
            thin = one[1]
            if thin is None or not run.waiting or not u.flags.c_contiguous:
                return None
            ep, box, io, timer = thin
            t0 = time.perf_counter()
            try:
                if deferring():
                    with interruptible(), timer:
                        code = ep(box, u)
                else:
                    with timer:
                        code = ep(box, u)
            except KeyboardInterrupt as exc:
                run.spent(time.perf_counter() - t0)
                run.interrupted(exc)
                return self._observe()
            run.spent(time.perf_counter() - t0)
            if code == stepping.BAD_COMMAND:
                return None
            v = io.tolist()
            self.applied_row = int(v[stepping.IO_APPLIED])
            if code != pl.NEED_PYTHON:
                run.settle(code)
                return self._observe()
            joints = {}
            for name, j in self._io_joints:  # a loop, not a comprehension (its own frame costs ~0.3 us)
                if v[j]:
                    joints[name] = joint_observation(v[j + 1: j + stepping.IO_PER_JOINT])
            return running(v[stepping.IO_T], joints)

    def _thin(self, run: Run | None) -> tuple | None:
        """What :meth:`_step1` calls for ``run``: the compiled entry, its box of arguments (one argument to unbox:
        :func:`hydrosim.core.stepping.one_world`: this session's buffers, the command ranges, the spool
        conversion), the flat array it writes, MuJoCo's timer switch; None when the run may not be held."""
        if run is None or not run.holdable:
            return None
        n = len(self._columns)
        args = (self._world_list(run)[0], np.zeros((1, 1, n)), np.zeros(1, dtype=np.int64),
                np.ones(1, dtype=np.int64), *self._buffers, stepping.NO_POLICY)
        x0, g, valve = self._spool if self._spool is not None else (np.zeros(n), np.ones(n), np.zeros(n, dtype=bool))
        # $HYDROSIM_MUJOCO_TIMER is read here, once per run (the environment costs microseconds a step)
        return (*stepping.one_world(args, self._lo, self._hi, x0, g, valve), timer_off(keep_timer()))

    def _world_list(self, run: Run) -> tuple[object, int]:
        """The compiled boundary's world list of ``run`` (built once per run) and its chunk of samples."""
        if self._worlds is None or self._worlds[0] is not run:
            chunk = max(1, run.segment_rows // max(1, min(run.prog.every[i] for i, _ in run.prog.external_joints)))
            self._worlds = (run, stepping.world_list([run.world(self._columns)]), chunk)
        return self._worlds[1], self._worlds[2]

    def _hold(self, run: Run, U: np.ndarray, n: int, policy: np.ndarray = stepping.NO_POLICY) -> Observation:
        """k samples in the compiled boundary (:func:`hydrosim.core.stepping.hold`), in chunks of about a
        segment's rows (a stop signal is seen between chunks)."""
        lst, chunk = self._world_list(run)
        obs, due, t, out = self._buffers
        start, count = self._counts
        s, code = 0, pl.NEED_PYTHON
        while s < n and run.waiting:
            start[0], count[0] = s, min(n - s, chunk)
            t0 = time.perf_counter()
            try:
                if deferring():
                    with interruptible(), timer_off():
                        stepping.hold(lst, U[None], start, count, obs, due, t, out, policy)
                else:
                    with timer_off():
                        stepping.hold(lst, U[None], start, count, obs, due, t, out, policy)
            except KeyboardInterrupt as exc:
                run.spent(time.perf_counter() - t0)
                run.interrupted(exc)
                return self._observe()
            run.spent(time.perf_counter() - t0)
            code, done, self.applied_row = (int(v) for v in out[0])
            s += done
            run.settle(code)
        if code != pl.NEED_PYTHON or not run.waiting:
            return self._observe()
        names = self._columns
        joints = {names[e]: JointObservation(*obs[0, e].tolist()) for e in range(len(names)) if due[0, e]}
        return Observation(float(t[0]), joints, tuple(joints), False, "running")

    def check(self, commands: Mapping[str, float] | Iterable[float] | np.ndarray, k: int | None = None) -> None:
        """Raise what :meth:`step` would raise for these commands; nothing changes (a batch of worlds checks
        every world's commands before it steps any)."""
        with self._lock:
            run = self._require()
            if run.ended:
                raise RuntimeError(f"the run has ended ({run.status}); reset() starts a new one")
            self.command_array(run, commands, k)  # sets nothing unless valid; step sets it again

    def _commands(self, run: Run, commands: Mapping[str, float] | Iterable[float]) -> dict[str, Any]:
        if run.ended:
            raise RuntimeError(f"the run has ended ({run.status}); reset() starts a new one")
        due = run.prog.due_external(run.k)
        if not isinstance(commands, Mapping):
            values = list(commands)
            if len(values) != len(due):
                raise ValueError(f"expected {len(due)} command(s), for {', '.join(due)}; got {len(values)}")
            commands = dict(zip(due, values, strict=True))
        self.check_commands(commands)
        return self._to_torque(commands)

    def command_range(self, joint: str) -> tuple[float, float]:
        """The closed interval a command of the external ``joint`` must lie in: for a ``servo_valve`` joint
        with ``command="spool"``, the spool's range (-spool_limit, spool_limit; normalised, 1 for the
        bundled valves); otherwise (torques, N m) every finite number (-inf, inf): the actuator saturates
        what it cannot apply (its ``limit``, ``pressure_limit`` or spool range)."""
        return self._ranges[joint]

    def check_commands(self, commands: Mapping[str, Any]) -> None:
        """Raise as :meth:`step` would for bad ``commands`` (joint -> command) of its known joints: a
        non-number (TypeError), a value that is not finite or outside :meth:`command_range` (ValueError)."""
        unit = {"spool": "spool command"}.get(self.command_kind, "command")
        for name, v in commands.items():
            if name not in self._ranges:
                continue  # the pipeline names unknown joints (KeyError)
            if isinstance(v, bool) or not isinstance(v, (int, float)) and not _is_np_number(v):
                raise TypeError(f"{name}: expected a number, got {type(v).__name__}")
            x = float(v)
            lo, hi = self._ranges[name]
            if not math.isfinite(x):
                raise ValueError(f"{name}: expected a finite {unit}, got {x}")
            if not lo <= x <= hi:
                raise ValueError(f"{name}: expected a {unit} in [{lo:g}, {hi:g}] (the spool's range), got {x:g}")

    def signals(self) -> dict[str, dict[str, float]]:
        """Per external joint, its trace columns at the sample the last ``step`` applied its commands (what
        the trace holds at that row: ``u`` the command, ``applied`` the actuator's torque at the joint, N m;
        a ``servo_valve`` joint's ``p1``, ``p2`` chamber pressures, Pa, ``spool``, ...); {} before a step."""
        with self._lock:
            run, k = self._run, self.applied_row
            if run is None or k is None or k >= run.prog.n_rows:
                return {}
            prog = run.prog
            out = {}
            for i, j in prog.external_joints:
                row = dict(zip(prog.lane_names[i], prog.LANE[i, :, k].tolist(), strict=False))
                row.update(zip(prog.phys_names[i], prog.PHYS[i, :, k].tolist(), strict=False))
                out[j.name] = row
            return out

    def stop(self, message: str = "stopped") -> None:
        """End the run at the current sample (status "partial"; the rows before it are kept)."""
        with self._lock:
            if self._run is not None:
                self._run.stop("partial", message)

    def close(self) -> Trace | None:
        """End the run where it is; write the run directory when ``out`` was given. Returns the trace."""
        with self._lock:
            if self._run is None:
                return self.trace
            run, self._run = self._run, None
            self.trace = run.finish()
            if self.out is not None:
                from hydrosim.interrupts import deferred_signals
                from hydrosim.outputs.rundir import run_metrics, write_run

                with deferred_signals():
                    write_run(self.out, self.scenario, self.trace,
                              run_metrics(self.scenario, self.trace, self._sim.wall_time_s), record=self.record)
            return self.trace

    def __enter__(self) -> Session:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- helpers -------------------------------------------------------------------------------------
    @property
    def simulation(self) -> Simulation | None:
        return self._sim

    @property
    def run(self) -> Run | None:
        """The run in progress (None before ``reset``; :mod:`hydrosim.batch_session` steps it compiled)."""
        return self._run

    def observe(self) -> Observation:
        """The observation at the run's current sample (what the last ``step`` or ``reset`` returned)."""
        with self._lock:
            self._require()
            return self._observe()

    def spool_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """Per :attr:`columns`, the run's (x0, g, is a servo_valve) that turn a spool command into the
        pipeline's torque u = (x - x0) g (``command="spool"``; None for torques)."""
        return self._spool

    @property
    def command_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Per :attr:`columns`, :meth:`command_range` as two arrays (low, high)."""
        return self._lo, self._hi

    def _require(self) -> Run:
        if self._run is None:
            raise RuntimeError("reset() first")
        return self._run

    def _range(self, name: str) -> tuple[float, float]:
        act = self.scenario.joint(name).actuator
        if self.command_kind == "spool" and act.kind == "servo_valve":
            lim = float(act.params["hydraulics"].spool_limit)
            return -lim, lim
        return -math.inf, math.inf

    def _spool_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """Per column (x0, g, is a servo_valve) of this run's actuators, for ``command="spool"``."""
        if self.command_kind != "spool":
            return None
        acts = [self._sim.actuators[c] for c in self._columns]
        valve = np.array([a.kind == "servo_valve" for a in acts])
        return (np.array([a.x0 if v else 0.0 for a, v in zip(acts, valve, strict=True)]),
                np.array([a.g if v else 1.0 for a, v in zip(acts, valve, strict=True)]), valve)

    def _to_torque(self, commands: Mapping[str, Any]) -> dict[str, Any]:
        if self.command_kind == "torque":
            return dict(commands)
        out = dict(commands)
        for name, x in commands.items():
            act = self._sim.actuators.get(name)
            if act is not None and act.kind == "servo_valve" and isinstance(x, (int, float)) and math.isfinite(x):
                out[name] = (float(x) - act.x0) * act.g  # u such that x0 + u/g is the spool command
        return out

    def _observe(self) -> Observation:
        run = self._run
        if run.ended:
            return Observation(run.time, {}, (), True, run.status, run.message)
        meas = run.prog.measurement(run.k)
        joints = {name: JointObservation(*v) for name, v in meas.items()}
        return Observation(run.time, joints, tuple(joints), False, "running")


def policy_array(gain: Any, offset: Any, n: int) -> np.ndarray:
    """A linear law's (gain, offset) for ``n`` external joints as the compiled loop's array (n, 1 + 5 n):
    column 0 the offset, then the gain; checked (shapes, finite numbers), else ValueError naming the argument."""
    try:
        g = np.array(gain, dtype=np.float64)
        o = np.zeros(n) if offset is None else np.array(offset, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"gain, offset: expected arrays of numbers of shapes ({n}, {5 * n}) and ({n},)") from None
    if g.shape != (n, 5 * n):
        raise ValueError(f"gain: expected shape ({n}, {5 * n}) (joints, 5 per joint: y, y_dot, ref, ref_d, ref_dd), "
                         f"got {g.shape}")
    if o.shape != (n,):
        raise ValueError(f"offset: expected shape ({n},), got {o.shape}")
    if not (np.isfinite(g).all() and np.isfinite(o).all()):
        raise ValueError("gain, offset: expected finite numbers")
    return np.concatenate([o[:, None], g], axis=1)


def _is_np_number(v: Any) -> bool:
    import numpy as np

    return isinstance(v, (np.floating, np.integer))
