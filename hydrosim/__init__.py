"""hydrosim: a MuJoCo testbed for robust control of hydraulic robot arms.

Flow: scenario file -> :func:`load` (validated, immutable :class:`Scenario`) -> :class:`Simulation`
-> :class:`Trace` -> outputs (metrics, parquet, Rerun recording). See README.md and docs/design.md.

Layers (one folder each):

- :mod:`hydrosim.core`: the scenario (format, validation, plants, signals), the components (actuators, the
  valve-cylinder's hydraulics, faults), the simulation with its compiled sample pipeline, and its product,
  the trace (:mod:`hydrosim.core.trace`);
- :mod:`hydrosim.outputs`: what is written from a trace: its metrics, trace.parquet, the Rerun recording
  and the run directory;
- :mod:`hydrosim.studies`: what is built from runs: comparisons, identification, sweeps, the paper's report;
- at the top: the Python API (:mod:`hydrosim.api`), the command line (:mod:`hydrosim.cli`), errors,
  signal handling and the bundled data (:mod:`hydrosim.bundled`).

The names below are imported on first use (PEP 562), so that ``import hydrosim.<module>`` of a light
module (e.g. :mod:`hydrosim.outputs.parquet` or :mod:`hydrosim.outputs.recording`) does not load MuJoCo.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "Batch": ".core.batch",
    "run_batch": ".core.batch",
    "InputError": ".errors",
    "RunError": ".errors",
    "RunResult": ".api",
    "run_scenario": ".api",
    "Scenario": ".core.scenario",
    "from_dict": ".core.scenario",
    "load": ".core.scenario",
    "Simulation": ".core.simulation",
    "run": ".core.simulation",
    "Trace": ".core.trace",
    "open": ".api",
    "Session": ".session",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'hydrosim' has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
