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

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .interrupts import deferred_signals
from .outputs import run_metrics
from .scenario import Scenario, load
from .simulation import Simulation
from .trace import Trace
from .writer import RunWriter, prestart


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
                 record: bool = True, live: Any = None) -> RunResult:
    """Run a scenario (a Scenario or a path) and optionally write its outputs to ``out``.

    ``live``: stream the trace to a Rerun viewer in chunks while the run goes on: ``"spawn"`` (a local
    viewer), a gRPC address (``"host:port"``), or any object with ``send(rows)``.
    """
    if out is not None and record:
        prestart()  # the output writer's helper imports Rerun while the scenario loads and the model compiles
    names = {j: c for j, c in (controllers or {}).items() if isinstance(c, str)}
    objects = {j: c for j, c in (controllers or {}).items() if not isinstance(c, str)}
    if isinstance(scenario, Scenario):
        if overrides or names:
            scenario = scenario.replace(overrides, names)
    else:
        scenario = load(scenario, overrides, names)
    for joint in objects:
        scenario.joint(joint)  # KeyError for an unknown joint
    sim = Simulation(scenario, objects)
    sink = _LiveSink(None if live == "spawn" else live) if isinstance(live, str) else live
    # with an output directory, the recording is streamed to a helper process during the run
    writer = RunWriter(out, record=record) if out is not None else None
    receivers = [r.send for r in (writer, sink) if r is not None and getattr(r, "streaming", True)]
    try:
        try:
            trace = sim.run(on_chunk=_fan_out(receivers))
        finally:
            if isinstance(sink, _LiveSink):
                sink.close()
        metrics = run_metrics(scenario, trace, sim.wall_time_s)
    except BaseException:
        if writer is not None:
            writer.abort()
        raise
    with deferred_signals():  # a run directory is finished before a pending Ctrl-C/SIGTERM is acted on
        run_dir = writer.finish(scenario, trace, metrics) if writer is not None else None
    return RunResult(scenario, trace, metrics, run_dir, sim.interrupt)


def _fan_out(receivers: list) -> Any:
    """One ``on_chunk`` callback for several receivers (None for none)."""
    if not receivers:
        return None
    if len(receivers) == 1:
        return receivers[0]

    def send(rows: Trace) -> None:
        for r in receivers:
            r(rows)

    return send


class _LiveSink:
    """Opens a :class:`~hydrosim.recording.LiveViewer` on the first chunk (it needs the trace's columns)."""

    def __init__(self, address: str | None):
        self.address = address
        self.viewer = None

    def send(self, rows: Trace) -> None:
        if self.viewer is None:
            from .recording import LiveViewer

            self.viewer = LiveViewer(rows, address=self.address)
        self.viewer.send(rows)

    def close(self) -> None:
        if self.viewer is not None:
            self.viewer.close()
