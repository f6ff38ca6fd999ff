"""The orifice law's fourth root as two square roots (issue 23; docs/design.md, "The valve arithmetic"), and the
committed record of what that re-baselining moved (docs/valve_arithmetic.json / .md)."""

from __future__ import annotations

import hashlib
import json
import math
import sys
import warnings
from pathlib import Path

import numba
import numpy as np
import pytest

import hydrosim
from hydrosim.core.hydraulics.params import ValveCylinderParams
from hydrosim.core.hydraulics.physics import orifice_flow, orifice_flow_and_slope, orifice_flow_slope

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "docs" / "tools"))
import valve_arithmetic  # noqa: E402

P = ValveCylinderParams.elbow()
KV, PCR = P.valve_coefficient, P.transition_pressure
# pressure drops over the valves' range and beyond: 0, the transition region, up to 400 bar, both signs
DPS = np.concatenate([[0.0], np.geomspace(1e-3, 4e7, 400)])
DPS = np.concatenate([-DPS[::-1], DPS])


def _ulps(x: float, ref: float) -> float:
    return abs(x - ref) / math.ulp(ref) if ref else abs(x)


def test_the_fourth_root_is_as_accurate_as_pow_against_extended_precision():
    """Two correctly rounded square roots (and one division) stay within 2 ulp of r^(-1/4) evaluated in extended
    precision, as pow does: the two forms differ only in the last bits."""
    worst_new = worst_pow = 0.0
    for dp in DPS:
        r = dp * dp + PCR * PCR
        exact = float(np.longdouble(r) ** np.longdouble(-0.25)) * float(dp)
        if dp == 0.0:
            assert orifice_flow(1.0, 1.0, dp, PCR) == 0.0
            continue
        worst_new = max(worst_new, _ulps(orifice_flow(1.0, 1.0, dp, PCR), exact))
        worst_pow = max(worst_pow, _ulps(dp * r ** -0.25, exact))
    assert worst_new <= 2.0 and worst_pow <= 2.0, (worst_new, worst_pow)


def test_flow_and_slope_together_are_the_two_functions():
    """The slope bit for bit; the flow to 2 ulp (K_v o / root, then times dp, against K_v o dp / root: the two
    association orders of the same product, as before the change)."""
    for o in (0.0, 1e-4, 0.37, 1.0):
        for dp in DPS:
            q, g = orifice_flow_and_slope(KV, o, dp, PCR * PCR)
            q1 = orifice_flow(KV, o, dp, PCR)
            assert (q == q1 == 0.0) if q1 == 0.0 else _ulps(q, q1) <= 2.0
            assert g == orifice_flow_slope(KV, o, dp, PCR) and g >= 0.0


def test_the_compiled_law_is_the_plain_law_bit_for_bit():
    """The kernel compiles these same functions (KERNEL_CALLEES): numba's sqrt and division are IEEE's, so the
    compiled and the plain path give the same bits."""
    both = numba.njit(orifice_flow_and_slope)
    for dp in DPS[::7]:
        assert both(KV, 0.37, dp, PCR * PCR) == orifice_flow_and_slope(KV, 0.37, dp, PCR * PCR)


def test_the_page_is_rendered_from_the_committed_json():
    assert valve_arithmetic.PAGE.read_text() == valve_arithmetic.render()
    doc = json.loads(valve_arithmetic.JSON.read_text())
    moved = [n for n, s in doc["scenarios"].items() if s["changed"]]
    assert moved and all(doc["scenarios"][n]["valves"] for n in moved)
    # the figure docs/design.md's re-baselining paragraph relies on: every move is in the last bits' drift
    assert max(v["max_rel"] for n in moved for v in doc["scenarios"][n]["changed"].values()) < 1e-7


def test_the_committed_after_md5_is_what_the_code_gives_now():
    """The JSON's trace digest after the change is today's trace (bits moving again need a new re-baselining)."""
    name = "elbow_hydraulic_sine"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tr = hydrosim.run_scenario(hydrosim.load(str(ROOT / "scenarios" / f"{name}.toml")), record=False).trace
    cols = {"t": np.asarray(tr.t), **{k: np.asarray(v) for k, v in tr.columns.items()}}
    md5s = {k: hashlib.md5(np.ascontiguousarray(v).tobytes()).hexdigest() for k, v in cols.items()}
    doc = json.loads(valve_arithmetic.JSON.read_text())
    assert valve_arithmetic.columns_md5(md5s) == doc["scenarios"][name]["md5_after"]


@pytest.mark.parametrize("bad", [["save"], ["compare", "a.npz"], ["nope"]])
def test_the_tool_refuses_a_wrong_command_line(bad, capsys):
    assert valve_arithmetic.main(bad) == 2
    assert "valve_arithmetic.py save" in capsys.readouterr().err
