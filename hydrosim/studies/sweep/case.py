"""One case, in a worker process: its scenario (:func:`build_case_scenario`) and its run (:func:`run_case`).

Both are top-level functions of plain, picklable data (:meth:`hydrosim.studies.sweep.cases.Case.payload`), so
any executor can ship them to a worker. The controller swap, the overrides and the matched equivalent are
:func:`hydrosim.studies.compare.controller_scenario` (the rule is in :mod:`hydrosim.studies.sweep.spec`'s
docstring, "Gains").
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from typing import Any

from hydrosim.errors import InputError


def build_case_scenario(payload: Mapping[str, Any]):
    """The Scenario of a case: the base document, the joint's controller swapped, then the axis values."""
    from hydrosim.studies.compare import controller_scenario

    pd = payload["pd"]
    return controller_scenario(tomllib.loads(payload["document"]), payload["joint"],
                               payload["controller"] if pd is None else pd, payload["source"],
                               tuple(payload["plant_joints"]),
                               [*payload["overrides"].items(), *payload["values"].items()], matched=pd is not None,
                               allow_code=payload.get("allow_code", False))


def run_case(payload: Mapping[str, Any]) -> dict:
    """Run one case; never raises for a failing case. Returns status, error, warnings and flat metrics."""
    from hydrosim.api import run_scenario

    try:
        scenario = build_case_scenario(payload)
        result = run_scenario(scenario, record=False)
    except InputError as exc:
        return {"status": "invalid", "error": str(exc)}
    except Exception as exc:  # noqa: BLE001 - any failure of a case is data
        return {"status": "error", "error": f"{type(exc).__name__}: {exc}"}
    m = result.metrics
    out = {"status": m["status"], "error": m.get("message") or None,
           "warnings": "; ".join(m.get("warnings", [])) or None, "t_end": m.get("duration")}
    out["metrics"] = _flat_metrics(m["joints"].get(payload["joint"], {}))
    return out


def _flat_metrics(entry: Mapping[str, Any], prefix: str = "") -> dict:
    out = {}
    for key, value in entry.items():
        if not prefix and key == "controller":
            continue
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(_flat_metrics(value, f"{name}."))
        elif isinstance(value, bool) or value is None:
            continue
        elif isinstance(value, (int, float)):
            out[name] = float(value)
        elif isinstance(value, str):
            out[name] = value
    return out
