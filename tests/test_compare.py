"""hydrosim compare: one run per controller, matched equivalents, one overlaid recording."""

from __future__ import annotations

import json

import numpy as np
import pytest
from rerun.chunk import RrdReader
from tests_support import ROOT

import hydrosim
from hydrosim.cli import main
from hydrosim.errors import InputError
from hydrosim.studies.compare import compare, compare_scenarios, matched_gains

STEP = ROOT / "scenarios" / "paper_spo_step.toml"
TABLE2 = ROOT / "scenarios" / "paper_smc_vs_pdsmc.toml"


def test_matched_gains_of_table4_pd_design():
    sc = hydrosim.load(STEP, controllers={"link": "pdsmcspo"})
    g = matched_gains(sc.joint("link").gains)
    # SMC(K'/kd, kp/kd, eps_c/kd) with the same observer
    assert g["K"] == 60.0 and g["c"] == 30.0 and g["eps_c"] == 2.0
    assert g["k1"] == 90.0 and g["k2"] == 2700.0 and g["alpha3"] == pytest.approx(np.sqrt(10.0))


@pytest.mark.parametrize("path, pd, conventional", [(STEP, "pdsmcspo", "smcspo"), (TABLE2, "pdsmc", "smc")])
def test_pd_law_and_its_matched_equivalent_give_the_same_torques_through_mujoco(path, pd, conventional):
    runs = compare_scenarios(hydrosim.load(path, {"duration": 0.6}), "link", [pd], matched=True)
    assert list(runs) == [pd, f"{conventional}_matched"]
    a, b = (hydrosim.run(sc) for sc in runs.values())
    assert np.max(np.abs(a.col("link", "u") - b.col("link", "u"))) <= 1e-9
    np.testing.assert_allclose(a.col("link", "s") / runs[pd].joint("link").gains.kd, b.col("link", "s"),
                               atol=1e-9)


def test_table4_gains_are_not_matched():
    # Table 4 gives both laws K/eps_c = 30 and eps_c = 1: outside the boundary layer the PD law switches
    # with K'/kd = 60 against SMCSPO's 30, so the two step responses differ
    runs = compare_scenarios(hydrosim.load(STEP, {"duration": 0.6}), "link", ["smcspo", "pdsmcspo"])
    a, b = (hydrosim.run(sc) for sc in runs.values())
    assert np.max(np.abs(a.col("link", "u") - b.col("link", "u"))) > 1.0


def test_compare_writes_one_overlaid_recording(tmp_path):
    out = tmp_path / "cmp"
    results = compare(hydrosim.load(STEP, {"duration": 0.3}), "link", ["smcspo", "pdsmcspo"], matched=True, out=out)
    doc = json.loads((out / "compare.json").read_text())
    assert list(doc["runs"]) == ["smcspo", "pdsmcspo", "smcspo_matched"]
    for label in doc["runs"]:
        assert (out / label / "trace.parquet").is_file() and (out / label / "scenario.toml").is_file()
    reader = RrdReader(out / "recording.rrd")
    assert reader.recordings()[0].recording_id == doc["recording_id"]
    for label, r in results.items():
        times, values = [], []
        for chunk in reader.stream().filter(content=f"/{label}/joints/link/angle"):  # q, one line per run
            batch = chunk.to_record_batch()
            if "Scalars:scalars" in batch.schema.names:
                values += [v[0] for v in batch.column("Scalars:scalars").to_pylist()]
                times += batch.column("sim_time").cast("int64").to_pylist()
        # rows inside runs of equal values are left out: each repeats the row kept before it
        rows = np.rint(np.array(times) / 1e6).astype(int)
        held = np.array(values)[np.searchsorted(rows, np.arange(len(r.trace)), side="right") - 1]
        np.testing.assert_array_equal(held, r.trace.col("link", "q"))
    assert doc["identical_runs"] == [] or all(len(p) == 2 for p in doc["identical_runs"])


def test_compare_bad_input():
    sc = hydrosim.load(STEP)
    with pytest.raises(InputError, match="unknown joint 'elbow'"):
        compare_scenarios(sc, "elbow", ["smcspo"])
    with pytest.raises(InputError, match="unknown controller 'smcpso'"):
        compare_scenarios(sc, "link", ["smcpso"])


def test_cli_compare_prints_side_by_side(tmp_path, capsys):
    out = tmp_path / "cmp"
    argv = ["compare", str(STEP), "--joint", "link", "--controllers", "smcspo,pdsmcspo", "--matched", "--out",
            str(out), "--set", "duration=0.3", "--no-record"]
    assert main(argv) == 0
    captured = capsys.readouterr()
    header = next(line for line in captured.out.splitlines() if line.startswith("metric"))
    assert header.split() == ["metric", "smcspo", "pdsmcspo", "smcspo_matched"]
    assert "Eq. 26 reaching condition violated" in captured.err
    assert not (out / "recording.rrd").exists()
    assert main(["compare", str(STEP), "--joint", "link", "--controllers", "nope"]) == 2


def test_a_controller_given_twice_is_bad_input(tmp_path, capsys):
    sc = hydrosim.load(STEP)
    with pytest.raises(InputError, match="expected each controller once .given more than once: smcspo."):
        compare_scenarios(sc, "link", ["smcspo", "pdsmcspo", "smcspo"])
    out = tmp_path / "cmp"
    assert main(["compare", str(STEP), "--joint", "link", "--controllers", "smcspo,smcspo", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: --controllers") and not out.exists()


def test_compare_flags_indistinguishable_runs_on_the_terminal(tmp_path, capsys):
    """SMCSPO and PDSMCSPO with these gains drive the hydraulic elbow identically (q, qd, applied bit-identical)
    though their s columns differ (the PD law's is kd times): flagged, not left to look like a broken compare."""
    out = tmp_path / "cmp"
    argv = ["compare", "elbow_hydraulic_sine", "--joint", "elbow", "--controllers", "smcspo,pdsmcspo", "--out",
            str(out), "--set", "duration=0.3", "--no-record"]
    assert main(argv) == 0
    captured = capsys.readouterr()
    row = next(line for line in captured.out.splitlines() if line.startswith("indistinguishable"))
    assert row.split()[-2:] == ["pdsmcspo", "smcspo"]
    assert ("warning: pdsmcspo is indistinguishable from smcspo: the same outputs (q, qd, applied of every joint "
            "bit-identical; other columns differ) (tolerance 0.0001)") in captured.err
    doc = json.loads((out / "compare.json").read_text())
    (pair,) = doc["indistinguishable_runs"]
    assert pair["runs"] == ["smcspo", "pdsmcspo"] and pair["largest_difference"] == 0.0
