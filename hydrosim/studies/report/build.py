"""Writing a report: :func:`generate` runs every claim, then writes claims.json, bode_points.json, the figures,
report.md and the recordings into ``out`` atomically; :func:`main_report` is the ``hydrosim report`` command.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

from hydrosim.outputs.rundir import atomic_directory, claim_output
from hydrosim.studies.report.audit import run_audit
from hydrosim.studies.report.claims import (
    AFFECT_DB,
    BODE_TOL_DB,
    CHATTER_FLOOR,
    CHATTER_WINDOW,
    CLAIM_IDS,
    MARGIN,
    SINE_WINDOW,
    Claim,
)
from hydrosim.studies.report.claims_pdsmc import chattering_claim, surface_bode_claims, switching_gain_claim
from hydrosim.studies.report.claims_response import step_claims, tracking_claims
from hydrosim.studies.report.claims_spo import spo_claim, spo_laws_bode_claims
from hydrosim.studies.report.figures import write_report_figures
from hydrosim.studies.report.mapfigs import map_figure, outcome_figure
from hydrosim.studies.report.maps import HF_CUTOFF_HZ
from hydrosim.studies.report.markdown import claims_markdown
from hydrosim.studies.report.runs import Plan, Runner

DEFAULT_OUT = Path("runs") / "report"


def _plain(x):
    """claims.json's values: non-finite floats as null, numpy scalars as Python numbers, tuples as lists."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_plain(v) for v in x]
    if hasattr(x, "item") and not isinstance(x, str):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def generate(out: str | Path = DEFAULT_OUT, quick: bool = False, *, record: bool = True, workers: int = 2,
             progress: bool = True) -> dict:
    """Run every claim's scenarios, judge them, and write the report to ``out``; return the claims.json doc.

    ``quick``: fewer frequencies, shorter fits and searches (every claim still produced). ``record``: write
    the Rerun recordings (``recordings/``). ``workers``: processes for the verdict maps
    (:mod:`~hydrosim.studies.report.maps`, run on the sweep package's process pool); ``progress``: their
    progress on stderr. ``out`` is replaced whole or left as it was (an existing one is
    replaced: the command line's ``--force``). A path that is a file, or a place no output goes
    (:func:`~hydrosim.outputs.rundir.check_output_path`), raises :class:`~hydrosim.errors.InputError`.
    """
    out = Path(out)
    t0 = time.perf_counter()
    with atomic_directory(out) as tmp:
        plan = Plan.make(bool(quick))
        runner = Runner(tmp, plan, record)
        figs: dict = {}
        made: dict[str, Claim] = {}
        for c in (chattering_claim(runner, figs), switching_gain_claim(runner, figs),
                  *surface_bode_claims(runner, figs), spo_claim(runner, figs)):
            made[c.id] = c
        track, lam, sine = tracking_claims(runner, figs)
        step, surface = step_claims(runner, figs)
        surf_att, err_att = spo_laws_bode_claims(runner, figs, sine)
        for c in (surf_att, err_att, step, surface, track, lam):
            made[c.id] = c
        claims = {cid: made[cid] for cid in CLAIM_IDS}
        write_report_figures(tmp, figs, plan)
        audit = run_audit(plan.quick, workers=workers, progress=progress,
                          record_dir=runner.rec_dir if record else None)
        for cid, entry in audit["maps"].items():
            map_figure(tmp / f"map_{cid}.png", cid, entry)
            claims[cid].figures = (*claims[cid].figures, f"map_{cid}.png")
        outcome_figure(tmp / "printed_forms.png", "The printed equations, tried: RMS error after the transient",
                       audit["printed"], "case")
        outcome_figure(tmp / "stress_search.png", "The elbow under stress: RMS error after the transient",
                       audit["stress"], "stress")
        doc = {"claims": {cid: {**c.doc(), "verdict_region": audit["maps"][cid]["headline"],
                                "map": audit["maps"][cid]} for cid, c in claims.items()},
               "printed_forms": audit["printed"], "stress_search": audit["stress"], "fig16_regimes": audit["regimes"],
               "equal_effort": audit["equal_effort"], "mechanisms": audit["mechanisms"],
               "meta": {"quick": plan.quick, "margin": MARGIN, "bode_tolerance_db": BODE_TOL_DB,
                        "affect_db": AFFECT_DB, "chatter_window_s": list(CHATTER_WINDOW),
                        "sine_window_from_s": SINE_WINDOW, "runs": runner.runs, "map_points": audit["points"],
                        "map_windows": {"whole": "the whole run", "after": "the claim's own window (t >= "
                                        f"{CHATTER_WINDOW[0]:g} s for chattering, t >= {SINE_WINDOW:g} s for "
                                        "tracking and the outcome rows), the same as the headline's"},
                        "chatter_hf_cutoff_hz": HF_CUTOFF_HZ, "chatter_floor": CHATTER_FLOOR}}
        bode = {fig: {label: {**s, "points": [{k: (float(v) if isinstance(v, float | int) else v) for k, v in p.items()}
                                              for p in s["points"]]}
                      for label, s in series.items()} for fig, series in runner.bode.items()}
        (tmp / "bode_points.json").write_text(json.dumps(bode, indent=2, allow_nan=False) + "\n", encoding="utf-8")
        wall = time.perf_counter() - t0
        doc["meta"]["wall_s"] = round(wall, 1)
        doc = _plain(doc)
        (tmp / "claims.json").write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n", encoding="utf-8")
        (tmp / "report.md").write_text(claims_markdown(claims, plan, wall, runner.runs, runner.sim_s, audit=doc),
                                       encoding="utf-8")
    return doc


def main_report(args: Any = None, **kwargs) -> int:
    """The ``hydrosim report [--out DIR] [--quick] [--force]`` command: ``args`` an argparse namespace (``out``,
    ``quick``, ``force``) or keyword arguments. Prints the summary, returns the exit status (0). InputError
    (out is a file, or exists without ``force``, or another command writes there) propagates, for the
    command line's exit status 2."""
    values = dict(vars(args)) if args is not None else {}
    values.update(kwargs)
    out = values.get("out") or DEFAULT_OUT
    t0 = time.perf_counter()
    with claim_output(out, force=bool(values.get("force", False))):
        doc = generate(out, quick=bool(values.get("quick", False)))
    width = max(len(c) for c in doc["claims"])
    for cid, c in doc["claims"].items():
        print(f"{cid.ljust(width)}  {c['verdict']}")
    print(f"report: {Path(out) / 'report.md'} ({time.perf_counter() - t0:.0f} s)")
    return 0
