"""``hydrosim report``: the paper's claims tested through the testbed, written as a report.

:func:`generate` runs the fixed set of scenarios in ``scenarios/paper/`` (scenario file -> Scenario, with
``Scenario.replace`` overrides for frequency sweeps, control periods and gain sweeps -> :func:`run_scenario`
-> Trace -> numbers), judges each claim of the paper by rules written down below (and in report.md,
"How claims are judged"), and writes to ``out`` (atomically: a temporary directory renamed into place):

- ``report.md``: a summary table, how claims are judged, then a section per claim (figures, scenarios,
  gains, evidence, note);
- ``claims.json``: ``{"claims": {<id>: {"statement", "verdict", "evidence": {<name>: <number>},
  "scenarios", "gains": "paper" | "matched" | "both", "note", "verdict_region", "map": {"grid", "points",
  "judged_points", "shares", "excluded", "excluded_reasons", "not_testable_reasons", "headline_point",
  "headline_verdict", "margin_at_headline", "margin_unit", "headline", "holds_region", "slices", "cells"}}},
  "printed_forms": [...], "stress_search": [...], "fig16_regimes": [...], "equal_effort": {...},
  "mechanisms": {...}, "meta": {...}}``;
- ``bode_points.json``: every measured frequency-response point beside its analytic value;
- one PNG per paper figure reproduced, ``map_<claim>.png`` per claim, ``printed_forms.png``,
  ``stress_search.png``;
- ``recordings/``: the Rerun recording of every run, overlaid per scenario (``<label>`` prefixes).

Every PD-versus-conventional comparison runs the conventional law twice: with the paper's gains and with
the matched gains of the PD design (:func:`hydrosim.studies.compare.compare_scenarios` with ``matched=True``,
label ``<law>_matched``). Everything is deterministic: the same numbers every run.

The package, one concept a module:

- :mod:`~hydrosim.studies.report.claims`: the claim ids, the verdicts, the judging rules, :class:`Claim`;
- :mod:`~hydrosim.studies.report.runs`: the paper's scenarios, the :class:`Plan` of a report, the runner;
- :mod:`~hydrosim.studies.report.bode`: frequency responses (phasor fit, first-order fit) and the paper's
  analytic transfer functions (Eqs. 48-52);
- :mod:`~hydrosim.studies.report.signals`: time-domain measures (window, total variation, switching rate,
  settling);
- :mod:`~hydrosim.studies.report.claims_pdsmc`, :mod:`~hydrosim.studies.report.claims_spo`,
  :mod:`~hydrosim.studies.report.claims_response`: each claim measured and judged (SMC vs PDSMC; the
  observer and the SPO laws' Bode plots; step and sine tracking);
- :mod:`~hydrosim.studies.report.rules`: one judging rule per claim (the headline and every map cell call it),
  and the domain a claim speaks of;
- :mod:`~hydrosim.studies.report.maps`: the verdict maps' grids and their runs (each claim over a grid of what the
  paper leaves unstated, run on the sweep package's process pool), the printed equations tried, the elbow's stress
  search; :mod:`~hydrosim.studies.report.mapjudge`: the maps judged and summarised;
- :mod:`~hydrosim.studies.report.regimes`: the Fig. 16 question over regimes that leave the boundary layer, with
  the seeded run-to-run spread; :mod:`~hydrosim.studies.report.effort`: equal-effort fronts and the laws at gains
  that meet the reaching conditions; :mod:`~hydrosim.studies.report.mechanisms`: the sampled-layer bound and its
  delay check, the printed forms as a rate or a pole, Table 3 per control period;
  :mod:`~hydrosim.studies.report.audit`: all of them in one pass of the process pool;
- :mod:`~hydrosim.studies.report.figures`: the PNG figures; :mod:`~hydrosim.studies.report.mapfigs`: the
  map figures; :mod:`~hydrosim.studies.report.audit_md`: the audit's sections of report.md;
- :mod:`~hydrosim.studies.report.markdown`: report.md;
- :mod:`~hydrosim.studies.report.build`: :func:`generate` and the ``hydrosim report`` command
  (:func:`main_report`).

``rms`` and ``db`` are :func:`hydrosim.outputs.metrics.rms` and :func:`hydrosim.outputs.metrics.db`.
"""

from hydrosim.studies.report.bode import eq48, eq49, eq50, eq51, eq52, first_order
from hydrosim.studies.report.build import DEFAULT_OUT, generate, main_report
from hydrosim.studies.report.claims import CLAIM_IDS, GAINS, VERDICTS, Claim, classify, smaller
from hydrosim.studies.report.runs import PAPER_DIR, Plan

__all__ = ["CLAIM_IDS", "DEFAULT_OUT", "GAINS", "PAPER_DIR", "VERDICTS", "Claim", "Plan", "classify", "eq48", "eq49",
           "eq50", "eq51", "eq52", "first_order", "generate", "main_report", "smaller"]
