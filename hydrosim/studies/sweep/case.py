"""One case, in a worker process: its scenario (:func:`build_case_scenario`) and its run (:func:`run_case`);
several cases as one batch of worlds (:func:`run_cases`, what a sweep submits).

All three are top-level functions of plain, picklable data (:meth:`hydrosim.studies.sweep.cases.Case.payload`), so
any executor can ship them to a worker. The controller swap, the overrides and the matched equivalent are
:func:`hydrosim.studies.compare.controller_scenario` (the rule is in :mod:`hydrosim.studies.sweep.spec`'s
docstring, "Gains").
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping, Sequence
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
    return _result(result.metrics, payload)


def run_cases(payloads: Sequence[Mapping[str, Any]]) -> list[dict]:
    """Run several cases as one batch of worlds in this worker (:class:`hydrosim.core.batch.Batch`, one thread:
    a worker process per core already); each result is what :func:`run_case` returns for that case (the
    same trace: the same metrics). Cases whose scenario is rejected are "invalid" without running; if the
    batch cannot be built or raises, its cases run one by one through :func:`run_case`."""
    from hydrosim.core.batch import Batch
    from hydrosim.outputs.rundir import run_metrics

    out: list[dict | None] = [None] * len(payloads)
    scenarios = {}
    for i, payload in enumerate(payloads):
        try:
            scenarios[i] = build_case_scenario(payload)
        except InputError as exc:
            out[i] = {"status": "invalid", "error": str(exc)}
        except Exception as exc:  # noqa: BLE001 - any failure of a case is data
            out[i] = {"status": "error", "error": f"{type(exc).__name__}: {exc}"}
    index = list(scenarios)
    try:
        batch = Batch([scenarios[i] for i in index], threads=1) if index else None
        traces = batch.run() if batch is not None else []
    except Exception:  # noqa: BLE001 - e.g. one case's controller cannot be built: each alone says which
        return [r if r is not None else run_case(p) for r, p in zip(out, payloads, strict=True)]
    if batch is not None and batch.interrupt is not None:
        raise batch.interrupt
    for i, trace, wall in zip(index, traces, batch.wall_times_s if batch else [], strict=True):
        out[i] = _result(run_metrics(scenarios[i], trace, wall), payloads[i])
    return out


def _result(m: Mapping[str, Any], payload: Mapping[str, Any]) -> dict:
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
