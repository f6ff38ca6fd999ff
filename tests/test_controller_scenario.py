"""The shared helpers of compare and the sweeps: key paths (``set_path``) and the controller swap
(``controller_scenario``), each in one place, giving both callers the same scenarios."""

from __future__ import annotations

import pytest
from tests_support import ROOT

import hydrosim
from hydrosim.core.overrides import set_path
from hydrosim.errors import InputError
from hydrosim.studies import sweep
from hydrosim.studies.compare import compare_scenarios, controller_scenario
from hydrosim.studies.sweep import build_case_scenario, load_sweep

SINE = ROOT / "scenarios" / "paper_spo_sine.toml"
TABLE2 = ROOT / "scenarios" / "paper_smc_vs_pdsmc.toml"


def test_one_key_path_setter():
    assert sweep.set_key_path is set_path


def test_set_path_indexes_arrays_for_overrides_too():
    sc = hydrosim.load(SINE)
    terms = sc.data()["joints"]["link"]["disturbance"]["terms"]
    new = sc.replace(overrides={"joints.link.disturbance.terms.1.amplitude": 7.0})
    assert new.data()["joints"]["link"]["disturbance"]["terms"][1]["amplitude"] == 7.0
    assert terms[1]["amplitude"] != 7.0
    with pytest.raises(InputError, match=rf"terms\.{len(terms)}: expected an array index 0\.\.{len(terms) - 1}"):
        sc.replace(overrides={f"joints.link.disturbance.terms.{len(terms)}.amplitude": 7.0})


def test_set_path_errors():
    doc = {"name": "x", "a": [1, 2]}
    with pytest.raises(InputError) as info:
        set_path(doc, "name.first", 1, "s")
    assert str(info.value) == "s: name: cannot set name.first: this key is not a table"
    with pytest.raises(InputError, match=r"^s: a\.x: expected an array index 0\.\.1 in a\.x\.y$"):
        set_path(doc, "a.x.y", 1, "s")
    with pytest.raises(InputError, match=r"^s: a\.0: cannot set a\.0\.y: this key is not a table$"):
        set_path(doc, "a.0.y", 1, "s")
    set_path(doc, "a.1", 5, "s")
    set_path(doc, "b.c.d", 5, "s")
    assert doc == {"name": "x", "a": [1, 5], "b": {"c": {"d": 5}}}


@pytest.mark.parametrize("path, controllers", [(SINE, ["smcspo", "pdsmcspo"]), (TABLE2, ["pdsmc", "smc"])])
def test_compare_and_a_sweep_give_the_same_scenario_per_label(path, controllers, tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(f'name = "s"\nscenario = "{path.as_posix()}"\njoint = "link"\ncontrollers = {controllers!r}\n'
                 'matched = true\n'.replace("'", '"'))
    spec = load_sweep(f)
    cases = {c.label: build_case_scenario(c.payload(spec)) for c in spec.cases()}
    runs = compare_scenarios(hydrosim.load(path), "link", controllers, matched=True)
    assert list(cases) == list(runs) and len(runs) == 3
    for label, sc in runs.items():
        assert cases[label].document == sc.document, label


def test_controller_scenario_gains_for_override_reads_as_the_running_controllers_gains():
    sc = hydrosim.load(SINE)
    doc = sc.given()
    pd = controller_scenario(doc, "link", "pdsmcspo", sc.source, sc.plant.joints,
                             {"joints.link.gains_for.pdsmcspo.kd": 0.25, "joints.link.gains_for.smcspo.lam": 25.0})
    assert pd.joint("link").controller == "pdsmcspo" and pd.joint("link").gains.kd == 0.25
    assert pd.joint("link").gains_for["smcspo"]["lam"] == 25.0
    m = controller_scenario(doc, "link", "pdsmcspo", sc.source, sc.plant.joints,
                            {"joints.link.gains_for.pdsmcspo.kd": 0.25}, matched=True)
    assert m.joint("link").controller == "smcspo"
    assert m.joint("link").gains.K == pytest.approx(pd.joint("link").gains.K / 0.25)
    assert doc == sc.given()  # the document is not changed
