"""The audit's runs in one pass of the process pool: the verdict maps (:mod:`~hydrosim.studies.report.maps`,
judged by :mod:`~hydrosim.studies.report.mapjudge`), the printed forms, the stress search, the Fig. 16 regimes
(:mod:`~hydrosim.studies.report.regimes`), the equal-effort fronts (:mod:`~hydrosim.studies.report.effort`) and
the delay check of the sampled-layer bound (:mod:`~hydrosim.studies.report.mechanisms`)."""

from __future__ import annotations

from hydrosim.studies.report import effort, mechanisms, regimes
from hydrosim.studies.report.mapjudge import judge, judge_outcomes, summarize
from hydrosim.studies.report.maps import groups, printed_group, run_groups, stress_group


def run_audit(quick: bool, workers: int = 2, progress: bool = True, record_dir=None) -> dict:
    """Run every group and judge it: ``{"maps": claim id -> map entry, "printed", "stress", "regimes",
    "equal_effort", "mechanisms", "points"}``."""
    gs = [*groups(quick), printed_group(quick), stress_group(quick, record_dir), regimes.group(quick),
          effort.group(quick), mechanisms.delay_group(quick)]
    results = run_groups(gs, workers, progress)
    cells = judge(results)
    maps = {cid: summarize(cid, c) for cid, c in cells.items()}
    printed = judge_outcomes(results["printed"])
    mech = {"band": mechanisms.band_rows(), "delay_check": mechanisms.judge_delay(results["delay_check"]),
            "map_agreement": mechanisms.map_agreement(cells["pdsmc_less_chattering"]),
            "printed": mechanisms.printed_mechanisms(printed),
            "table3": mechanisms.table3_per_period(cells["table3_frequency_cases"])}
    return {"maps": maps, "printed": printed, "stress": judge_outcomes(results["stress"]),
            "regimes": regimes.judge(results["regimes"]), "equal_effort": effort.judge(results["effort"]),
            "mechanisms": mech, "points": sum(len(v) for v in results.values())}
