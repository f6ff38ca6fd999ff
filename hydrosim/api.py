"""The Python API that scenario scripts and the command line share.

    import hydrosim
    sc = hydrosim.load("scenarios/elbow_step.toml", overrides={"joints.elbow.gains.kp": 4e4})
    result = hydrosim.run_scenario(sc, controllers={"base": "hold"}, out="runs/mine")
    result.trace.col("elbow", "error"), result.metrics["joints"]["elbow"]["rms_error"]

``controllers`` maps a joint to a controller name (swapped in the scenario, so it is validated and
recorded in scenario.toml) or to a controller object (any object with the
:class:`controllers.base.Controller` interface, used as is).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hydrosim.core.scenario import Scenario, load
from hydrosim.core.simulation import Simulation
from hydrosim.core.trace import Trace
from hydrosim.interrupts import deferred_signals
from hydrosim.outputs.live import LiveSink
from hydrosim.outputs.rundir import run_metrics, write_run
from hydrosim.session import Session


@dataclass(frozen=True)
class RunResult:
    """What a run gives back: the scenario as run, its trace, its metrics and where it was written."""

    scenario: Scenario
    trace: Trace
    metrics: dict
    run_dir: Path | None
    interrupt: BaseException | None = None  # the Ctrl-C / SIGTERM that stopped the run, if any


def run_scenario(scenario: Scenario | str | Path, *, overrides: Mapping[str, Any] | None = None,
                 controllers: Mapping[str, Any] | None = None, out: str | Path | None = None,
                 record: bool = True, live: Any = None, progress: Any = None, allow_code: bool = False
                 ) -> RunResult:
    """Run a scenario (a Scenario or a path) and optionally write its outputs to ``out``.

    ``live``: stream the trace to a Rerun viewer in chunks while the run goes on: ``"spawn"`` (a local
    viewer), a gRPC address (``"host:port"``; malformed: InputError; unreachable: a warning, the run goes
    on, :mod:`hydrosim.outputs.live`), or any object with ``send(rows)`` (it gets every row, in order).
    ``allow_code``: a scenario (file or Scenario) that names a ``"package.module:Class"`` controller is
    refused unless this is True; then that module is imported (it runs as code of yours). Controller
    objects passed in ``controllers`` are yours already and need no opt-in.
    ``progress``: a callable told the simulated time reached (s) as the run goes on.
    ``out``: after the run, its directory is written from the final trace, in this process, whole or not at
    all (:func:`hydrosim.outputs.rundir.write_run`); an existing directory there is replaced.
    """
    names = {j: c for j, c in (controllers or {}).items() if isinstance(c, str)}
    objects = {j: c for j, c in (controllers or {}).items() if not isinstance(c, str)}
    if isinstance(scenario, Scenario):
        if allow_code and not scenario.allow_code:
            scenario = dataclasses.replace(scenario, allow_code=True)
        if overrides or names:
            scenario = scenario.replace(overrides, names)
    else:
        scenario = load(scenario, overrides, names, allow_code=allow_code)
    for joint in objects:
        scenario.joint(joint)  # KeyError for an unknown joint
    sim = Simulation(scenario, objects)
    sink = LiveSink(None if live == "spawn" else live) if isinstance(live, str) else live
    try:
        trace = sim.run(on_chunk=sink.send if sink is not None else None, progress=progress)
    finally:
        if isinstance(sink, LiveSink):
            sink.close()
    metrics = run_metrics(scenario, trace, sim.wall_time_s)
    run_dir = None
    if out is not None:
        with deferred_signals():  # a run directory is finished before a pending Ctrl-C/SIGTERM is acted on
            run_dir = write_run(out, scenario, trace, metrics, record=record)
    return RunResult(scenario, trace, metrics, run_dir, sim.interrupt)


def open(scenario: Scenario | str | Path, external: Iterable[str], *, overrides: Mapping[str, Any] | None = None,
         command: str = "torque", out: str | Path | None = None, record: bool = True,
         allow_code: bool = False, worlds: int | None = None, threads: int = 1) -> Session:
    """A :class:`~hydrosim.session.Session` (the step API) on a scenario (a Scenario, a file or a bundled name)
    with ``external`` joints. ``worlds=N`` (or a list of scenarios): a
    :class:`hydrosim.batch_session.BatchSession` of N worlds (``threads``: how many threads step its worlds'
    shares at once; only with worlds)."""
    if worlds is not None or isinstance(scenario, (list, tuple)):
        from hydrosim.batch_session import open_worlds

        if out is not None:
            raise ValueError("out: a batch of worlds writes no run directory (close() returns the traces)")
        return open_worlds(scenario, external, worlds, overrides=overrides, command=command, allow_code=allow_code,
                           threads=threads)
    if threads != 1:
        raise ValueError(f"threads: only a batch of worlds (worlds=N) splits over threads, got threads={threads!r}")
    if not isinstance(scenario, Scenario):
        scenario = load(scenario, overrides, allow_code=allow_code)
    elif overrides:
        scenario = scenario.replace(overrides)
    return Session(scenario, external, command=command, out=out, record=record)
