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

Bad commands (NaN, an unknown or missing joint, not a number) raise before anything changes, and the
session stays usable; a session whose run has ended (``obs.done``: complete, diverged or failed) raises on
``step`` until ``reset``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hydrosim.core.scenario import Scenario, load
from hydrosim.core.simulation import Run, Simulation
from hydrosim.outputs.trace import Trace


@dataclass(frozen=True)
class JointObservation:
    """What one external joint's sensors give at a sample, and its reference.

    ``y``: the measured position (rad; noise, quantization and sensor faults applied); ``y_dot``: the
    measured velocity (rad/s; the joint velocity: the velocity sensor is ideal, as for the bundled laws);
    ``ref``, ``ref_d``, ``ref_dd``: the reference (rad, rad/s, rad/s^2)."""

    y: float
    y_dot: float
    ref: float
    ref_d: float
    ref_dd: float


@dataclass(frozen=True)
class Observation:
    """A sample of the run: its time (s), the due external joints' observations, and whether the run ended
    (``status``: running, complete, diverged, failed, partial; ``message`` says why)."""

    t: float
    joints: Mapping[str, JointObservation]
    due: tuple[str, ...]
    done: bool
    status: str
    message: str = ""


class Session:
    """A scenario run driven step by step (see the module docstring); made by :func:`open`."""

    def __init__(self, scenario: Scenario, external: Iterable[str], *, command: str = "torque",
                 out: str | Path | None = None, record: bool = True):
        self.external = tuple(external)
        if not self.external:
            raise ValueError("external: expected at least one joint")
        for name in self.external:
            scenario.joint(name)  # KeyError for an unknown joint
        if command not in ("torque", "spool"):
            raise ValueError(f"command: expected 'torque' or 'spool', got {command!r}")
        self.scenario, self.command_kind, self.out, self.record = scenario, command, out, record
        self._sim: Simulation | None = None
        self._run: Run | None = None
        self.trace: Trace | None = None

    # -- the loop ------------------------------------------------------------------------------------
    def reset(self, seed: int | None = None) -> Observation:
        """Start a new run (``seed``: the scenario's seed for every random draw, else the scenario's own)."""
        if seed is not None and seed != self.scenario.seed:
            self.scenario = self.scenario.replace({"seed": int(seed)})
            self._sim = None
        if self._sim is None:
            self._sim = Simulation(self.scenario)
        self.trace = None
        self._run = self._sim.start(external=self.external)
        self._run.advance()
        return self._observe()

    def step(self, commands: Mapping[str, float] | Iterable[float]) -> Observation:
        """Apply the due external joints' commands at this sample and run to the next one."""
        run = self._require()
        run.command(self._commands(run, commands))
        run.advance()
        return self._observe()

    def check(self, commands: Mapping[str, float] | Iterable[float]) -> None:
        """Raise what :meth:`step` would raise for these commands; nothing changes (a batch of worlds checks
        every world's commands before it steps any)."""
        run = self._require()
        run.prog.set_external(run.k, self._commands(run, commands))  # sets nothing unless valid; step sets it again

    def _commands(self, run: Run, commands: Mapping[str, float] | Iterable[float]) -> dict[str, Any]:
        if run.ended:
            raise RuntimeError(f"the run has ended ({run.status}); reset() starts a new one")
        due = run.prog.due_external(run.k)
        if not isinstance(commands, Mapping):
            values = list(commands)
            if len(values) != len(due):
                raise ValueError(f"expected {len(due)} command(s), for {', '.join(due)}; got {len(values)}")
            commands = dict(zip(due, values, strict=True))
        return self._to_torque(commands)

    def stop(self, message: str = "stopped") -> None:
        """End the run at the current sample (status "partial"; the rows before it are kept)."""
        if self._run is not None:
            self._run.stop("partial", message)

    def close(self) -> Trace | None:
        """End the run where it is; write the run directory when ``out`` was given. Returns the trace."""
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

    def _require(self) -> Run:
        if self._run is None:
            raise RuntimeError("reset() first")
        return self._run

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


def open(scenario: Scenario | str | Path, external: Iterable[str], *, overrides: Mapping[str, Any] | None = None,
         command: str = "torque", out: str | Path | None = None, record: bool = True,
         allow_code: bool = False, worlds: int | None = None) -> Session:
    """A :class:`Session` on a scenario (a Scenario, a file or a bundled name) with ``external`` joints.
    ``worlds=N`` (or a list of scenarios): a :class:`hydrosim.batch_session.BatchSession` of N worlds."""
    if worlds is not None or isinstance(scenario, (list, tuple)):
        from hydrosim.batch_session import open_worlds

        if out is not None:
            raise ValueError("out: a batch of worlds writes no run directory (close() returns the traces)")
        return open_worlds(scenario, external, worlds, overrides=overrides, command=command, allow_code=allow_code)
    if not isinstance(scenario, Scenario):
        scenario = load(scenario, overrides, allow_code=allow_code)
    elif overrides:
        scenario = scenario.replace(overrides)
    return Session(scenario, external, command=command, out=out, record=record)
