"""hydrosim: a MuJoCo testbed for robust control of hydraulic robot arms.

Flow: scenario file -> :func:`load` (validated, immutable :class:`Scenario`) -> :class:`Simulation`
-> :class:`Trace` -> outputs (metrics, parquet, Rerun recording). See README.md.

The names below are imported on first use (PEP 562), so that ``import hydrosim.<module>`` of a light
module (e.g. :mod:`hydrosim.parquet` or :mod:`hydrosim.recording`) does not load MuJoCo.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "InputError": ".errors",
    "RunError": ".errors",
    "RunResult": ".api",
    "run_scenario": ".api",
    "Scenario": ".scenario",
    "from_dict": ".scenario",
    "load": ".scenario",
    "Simulation": ".simulation",
    "run": ".simulation",
    "Trace": ".trace",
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
