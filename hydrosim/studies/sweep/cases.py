"""The cases of a sweep: the expansion of grid points x draws x controller labels into :class:`Case` s, and
their ids.

Cases: for each grid point (in file order, the last axis fastest), for each draw, for each controller
label. Draws are made once, in the parent (:func:`hydrosim.core.distributions.draws`: the ``[mc]`` axes in file
order, each as one vector of ``samples`` draws, then with ``reseed`` ``samples`` integer seeds); the
same draws are used at every grid point and for every controller (paired comparisons). A case's id is
the first 16 hex digits of the sha256 of the canonical JSON of the base scenario document, the
overrides, the joint, the label, the controller and the case's values.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Case:
    index: int
    id: str
    label: str
    controller: str  # the controller that runs
    pd: str | None  # for a matched case: the PD law whose design is converted
    grid_point: int | None
    draw: int | None
    values: Mapping[str, Any]  # key path -> value, in axis order

    def payload(self, spec) -> dict:
        """What :func:`run_case` gets from ``spec`` (the :class:`~hydrosim.studies.sweep.spec.SweepSpec`): plain,
        picklable data."""
        return {"id": self.id, "source": spec.scenario_source, "document": spec.base_text,
                "plant_joints": list(spec.plant_joints), "joint": spec.joint, "controller": self.controller,
                "pd": self.pd, "overrides": dict(spec.overrides), "values": dict(self.values),
                "allow_code": spec.allow_code}



def expand(spec) -> list[Case]:
    """Every case of ``spec`` (a :class:`~hydrosim.studies.sweep.spec.SweepSpec`): for each grid point (the last
    axis fastest), for each draw, for each controller label."""
    all_draws = spec.draws()
    grid_points = list(itertools.product(*spec.grid.values()))
    out = []
    for g, point in enumerate(grid_points):
        grid_values = dict(zip(spec.grid, point, strict=True))
        for d, draw in enumerate(all_draws):
            values = {**grid_values, **draw}
            for label, controller, pd in spec.labels:
                cid = case_id(spec.base_doc, spec.overrides, spec.joint, label, controller, pd, values)
                out.append(Case(len(out), cid, label, controller, pd, g if spec.grid else None,
                                d if spec.samples else None, values))
    return out


def case_id(base_doc, overrides, joint: str, label: str, controller: str, pd: str | None,
            values: Mapping[str, Any]) -> str:
    doc = {"scenario": base_doc, "overrides": dict(overrides), "joint": joint, "label": label,
           "controller": controller, "pd": pd, "values": dict(values)}
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"), allow_nan=False, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]
