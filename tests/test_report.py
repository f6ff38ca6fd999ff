"""hydrosim report: the quick report end to end (every claim, its numbers, the figures, the Bode points)."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import time

import numpy as np
import pytest
from tests_support import rerun_cli

from hydrosim.errors import InputError
from hydrosim.studies.report import CLAIM_IDS, VERDICTS, eq48, generate

pytestmark = pytest.mark.slow  # make check leaves this module out; make test runs it

QUICK_BUDGET_S = 60.0  # the requirement for `hydrosim report --quick` on this 2-core machine
PNG = b"\x89PNG\r\n\x1a\n"
FIGURES = ("fig03_spo_bode.png", "fig04_surface_bode.png", "fig05_error_bode.png", "fig06_07_chattering.png",
           "fig08_break_frequency.png", "fig09_11_table3.png", "fig12_step.png", "fig13_surface.png",
           "fig14_sine_error.png", "fig15_sine_surface.png", "fig16_17_hydraulic_error.png",
           "table2_switching_gain.png")


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "report"
    t0 = time.perf_counter()
    doc = generate(out, quick=True)
    yield {"out": out, "doc": doc, "wall_s": time.perf_counter() - t0}
    shutil.rmtree(out / "recordings", ignore_errors=True)  # ~240 MB: not left in pytest's kept temp dirs


def test_recordings_of_the_runs_are_complete_files(quick):
    rrds = sorted((quick["out"] / "recordings").glob("*.rrd"))
    assert len(rrds) >= 5
    verify = subprocess.run([rerun_cli(), "rrd", "verify", str(rrds[0]), str(rrds[-1])], capture_output=True,
                            text=True)
    assert verify.returncode == 0, verify.stderr


def test_quick_report_runs_within_its_time_budget(quick):
    assert quick["wall_s"] < QUICK_BUDGET_S, f"quick report took {quick['wall_s']:.1f} s"


def test_every_claim_has_a_verdict_backed_by_a_number(quick):
    doc = json.loads((quick["out"] / "claims.json").read_text())
    assert doc["claims"] == quick["doc"]["claims"]
    assert list(doc["claims"]) == list(CLAIM_IDS)
    for cid, c in doc["claims"].items():
        assert set(c) >= {"statement", "verdict", "evidence", "scenarios", "gains", "note"}, cid
        assert c["verdict"] in VERDICTS, cid
        assert c["gains"] in ("paper", "matched", "both"), cid
        assert isinstance(c["statement"], str) and c["statement"], cid
        assert isinstance(c["note"], str) and c["note"], cid
        numbers = [v for v in c["evidence"].values() if isinstance(v, int | float) and math.isfinite(v)]
        assert len(numbers) >= 1 and len(numbers) == len(c["evidence"]), cid
        assert c["scenarios"] and all(s.startswith("scenarios/paper/") and s.endswith(".toml")
                                      for s in c["scenarios"]), cid


def test_report_md_opens_with_the_summary_table(quick):
    text = (quick["out"] / "report.md").read_text()
    summary = text.split("## Summary", 1)[1].split("## ", 1)[0]
    verdicts = quick["doc"]["claims"]
    for cid in CLAIM_IDS:
        row = next(line for line in summary.splitlines() if f"`{cid}`" in line)
        assert row.startswith("|") and f"**{verdicts[cid]['verdict']}**" in row
        assert row.count("|") == 5, row  # claim, statement, verdict, numbers: no stray pipes
        assert f"## {cid}" in text
    assert "## How claims are judged" in text
    for fig in FIGURES:
        assert f"]({fig})" in text, fig


def test_figures_are_real_pngs(quick):
    for fig in FIGURES:
        data = (quick["out"] / fig).read_bytes()
        assert data[:8] == PNG and len(data) > 20_000, fig


def test_recordings_of_every_scenario(quick):
    rec = quick["out"] / "recordings"
    names = {p.stem for p in rec.glob("*.rrd")}
    for c in quick["doc"]["claims"].values():
        for s in c["scenarios"]:
            stem = s.rsplit("/", 1)[1].removesuffix(".toml")
            assert any(n.startswith(stem) for n in names), stem
    assert not list(quick["out"].parent.glob(".report.*"))  # no temporary directory left behind


def test_spo_estimate_points_agree_with_eq48_within_half_a_db(quick):
    points = json.loads((quick["out"] / "bode_points.json").read_text())["fig03_spo_bode"]
    applies = [s for s in points.values() if s["theory_applies"]]
    assert len(applies) >= 3  # unit plant lam = 30, lam = 50, Table 1 plant with the plant-aware design
    for series in applies:
        for p in series["points"]:
            theory = 20 * np.log10(abs(eq48(1j * p["omega"], series["lam"])))
            assert p["analytic_db"] == pytest.approx(theory, abs=1e-9)
            assert abs(p["measured_db"] - theory) < 0.5, (series, p)
    # where the theory does not apply (Eq. 47's observer on the J = 303, B = 15,355 plant) the gap shows
    gap = points["table1_paper_design"]["points"]
    assert max(abs(p["measured_db"] - p["analytic_db"]) for p in gap) > 3.0
    assert all(abs(p["measured_db"] - p["model_db"]) < 0.5 for p in gap)
    assert quick["doc"]["claims"]["spo_estimate_lowpass"]["verdict"] == "holds"


def test_pd_against_matched_conventional_law_is_identical(quick):
    # the matched comparison is what separates holds from holds_only_unmatched: the matched law must give
    # the PD law's numbers
    ev = quick["doc"]["claims"]["pdsmcspo_faster_step"]["evidence"]
    assert ev["max_abs_u_difference_pd_vs_matched_Nm"] < 1e-9
    assert ev["settling_time_2pct_pdsmcspo_s"] == pytest.approx(ev["settling_time_2pct_smcspo_matched_s"])
    ev = quick["doc"]["claims"]["pdsmc_lower_break_frequency"]["evidence"]
    assert ev["break_frequency_pdsmc_rad_s"] == pytest.approx(ev["break_frequency_smc_matched_rad_s"], rel=1e-6)


def test_out_path_that_is_a_file_is_bad_input(tmp_path):
    target = tmp_path / "taken"
    target.write_text("x")
    with pytest.raises(InputError):
        generate(target, quick=True)
    assert target.read_text() == "x"
    with pytest.raises(InputError):
        generate(target / "sub", quick=True)


def test_every_claim_has_a_verdict_map(quick):
    """claims.json: each claim's grid, the shares of its verdicts (summing to 1), its headline point on the grid
    with the verdict and margin there, and a map figure."""
    doc = json.loads((quick["out"] / "claims.json").read_text())
    for cid, c in doc["claims"].items():
        m = c["map"]
        assert m["points"] == len(m["cells"]) >= 1, cid
        assert sum(m["shares"].values()) == pytest.approx(1.0), cid
        assert set(m["shares"]) <= set(VERDICTS) | {"failed"}, cid
        head = [x for x in m["cells"] if all(x["point"][k] == v for k, v in m["headline_point"].items())]
        assert len(head) == 1, cid
        assert m["headline_verdict"] == head[0]["verdict"] and m["margin_at_headline"] == head[0]["margin"], cid
        assert c["verdict_region"] == m["headline"] and m["headline"].startswith(m["headline_verdict"]), cid
        for axis, values in m["grid"].items():
            assert sorted({str(x["point"][axis]) for x in m["cells"]}) == sorted(str(v) for v in values)
        data = (quick["out"] / f"map_{cid}.png").read_bytes()
        assert data[:8] == PNG, cid
        assert f"](map_{cid}.png)" in (quick["out"] / "report.md").read_text()


def test_map_cells_agree_with_their_own_numbers(quick):
    """A cell's verdict is recomputed from the numbers it carries (5% margin, the matched law)."""
    doc = quick["doc"]["claims"]
    for cell in doc["pdsmc_less_chattering"]["map"]["cells"]:
        n = cell["numbers"]
        if cell["verdict"] == "outside_domain":  # D above the switching gain: no sliding mode to judge
            assert cell["point"]["D"] > n["K_switch"]
            continue
        pd, smc, mt = (max(n[k], n["floor"]) for k in ("pdsmc", "smc", "smc_matched"))
        paper, matched = pd < 0.95 * smc, pd < 0.95 * mt
        expect = "does_not_hold" if not paper else ("holds" if matched else "holds_only_unmatched")
        assert cell["verdict"] == expect, cell
        assert n["pdsmc"] == n["smc_matched"]  # the matched SMC gives the PD law's torques
    for cell in doc["pdsmcspo_smaller_tracking_error"]["map"]["cells"]:
        n = cell["numbers"]
        assert (cell["margin"] > 0) == (n["pdsmcspo"] < 0.95 * n["smcspo"]), cell


def test_chattering_at_a_narrow_layer_is_seen_without_a_sign_gate(quick):
    """eps_c = 0.2 at Ts = 1 ms: SMC's layer loop is unstable (Ts K/eps_c = 2.75 > 2), PDSMC's is not
    (Ts K'/eps_c = 1.375): TV(u) after the transient tells them apart although a_sw never changes sign."""
    cells = quick["doc"]["claims"]["pdsmc_less_chattering"]["map"]["cells"]
    c = next(x for x in cells if x["point"] == {"eps_c": 0.2, "Ts": 1e-3, "D": 500.0, "window": "after",
                                                 "criterion": "tv"})
    assert c["numbers"]["smc"] > 1e4 > 1.0 > c["numbers"]["pdsmc"]
    assert c["verdict"] == "holds_only_unmatched"


def test_printed_forms_and_stress_search_are_reported(quick):
    doc = quick["doc"]
    cases = {r["point"]["case"]: r for r in doc["printed_forms"]}
    ref = cases["unit_corrected"]["metrics"]["smcspo.after.rms_e"]
    # Eq. 11 and Eq. 47 as printed make the tracking error orders of magnitude larger
    for name in ("unit_eq11", "unit_eq47"):
        assert cases[name]["metrics"]["smcspo.after.rms_e"] > 100 * ref, name
    text = (quick["out"] / "report.md").read_text()
    assert "## The printed equations, tried" in text and "## The experiment's analogue" in text
    assert "## Assumptions the paper does not state" in text and "## The paper's figures and their counterparts" in text
    assert doc["stress_search"] and all(r["metrics"] for r in doc["stress_search"])
    rec = quick["out"] / "recordings"
    for r in doc["stress_search"]:
        assert (rec / f"stress_{r['point']['stress']}_{r['point']['design']}.rrd").is_file()


def test_each_claim_states_where_it_holds_its_margin_with_its_unit_and_equal_effort(quick):
    text = (quick["out"] / "report.md").read_text()
    maps_table = text.split("## Verdict maps: where each claim holds", 1)[1].split("\n## ", 1)[0]
    for cid, c in quick["doc"]["claims"].items():
        m = c["map"]
        assert m["margin_unit"] and m["holds_region"], cid
        row = next(line for line in maps_table.splitlines() if f"[`{cid}`]" in line)
        assert f"({m['margin_unit']})" in row, cid
        assert row.count("|") == 8, row  # seven columns, the last the equal-effort verdict
        section = text.split(f"## {cid}\n", 1)[1].split("\n## ", 1)[0]
        assert "**Where it holds:**" in section and m["margin_unit"] in section, cid
    for head in ("## The Fig. 16 question", "## Equal effort", "## Mechanisms", "### The sampled boundary layer",
                 "### Table 3 at one control period per row"):
        assert head in text, head


def test_the_audit_studies_are_in_claims_json_and_agree_with_their_predictions(quick):
    doc = json.loads((quick["out"] / "claims.json").read_text())
    mech = doc["mechanisms"]
    assert mech["delay_check"] and all(r["agrees"] for r in mech["delay_check"])
    assert mech["map_agreement"]["agree"] == mech["map_agreement"]["cells"] > 0
    assert {r["delay"] for r in mech["band"]} == {0, 1, 2, 3}
    rows = {r["regime"]: r for r in doc["fig16_regimes"]}
    assert rows["paper_analogue"]["gap_smcspo.whole.outcome"] == "same"
    off = next(r for name, r in rows.items() if name.startswith("offset_"))
    assert off["gap_smcspo.whole.outcome"] == "smaller" and off["gap_smcspo_matched.whole.outcome"] == "same"
    assert set(doc["equal_effort"]["equal_effort"]) == {"unit", "elbow"}
