"""Parameter sweeps and Monte Carlo studies: many runs of one scenario, in parallel, into one table.

    hydrosim sweep SWEEP.toml [--workers N] [--scheduler ADDRESS | --dask-local N] [--out DIR] [--resume | --force]

One concept per module:

- :mod:`~hydrosim.studies.sweep.spec`: the sweep file (its schema is that module's docstring), its loading
  and validation into a :class:`SweepSpec`;
- :mod:`~hydrosim.studies.sweep.cases`: the expansion into cases (grid points x seeded draws x controller
  labels), the case ids (the distributions are :mod:`hydrosim.core.distributions`);
- :mod:`~hydrosim.studies.sweep.case`: one case in a worker: its scenario and its run;
- :mod:`~hydrosim.studies.sweep.executors`: the process pool (forkserver) and dask.distributed;
- :mod:`~hydrosim.studies.sweep.run`: running the cases, checkpoints, Ctrl-C, a broken pool, ``--resume``;
- :mod:`~hydrosim.studies.sweep.results`: results.parquet;
- :mod:`~hydrosim.studies.sweep.report`: summary.md and the plots, pure functions of results.parquet;
- :mod:`~hydrosim.studies.sweep.cli`: the ``hydrosim sweep`` command line.

This package exposes their public names.
"""

from __future__ import annotations

from hydrosim.core.distributions import DISTRIBUTIONS, Distribution
from hydrosim.core.overrides import set_path as set_key_path  # the key-path setter (its former name here)
from hydrosim.studies.sweep.case import build_case_scenario, run_case, run_cases
from hydrosim.studies.sweep.cases import Case, case_id
from hydrosim.studies.sweep.cli import configure_parser, main, run_sweep_cli
from hydrosim.studies.sweep.executors import default_workers, process_pool
from hydrosim.studies.sweep.report import summary_markdown, write_plots, write_report
from hydrosim.studies.sweep.results import META_KEY, RESULTS, STATUSES, read_results, results_table, write_results
from hydrosim.studies.sweep.run import CHECKPOINT_S, SweepInterrupted, SweepOutcome, batches, run_sweep, sweep
from hydrosim.studies.sweep.spec import DEFAULT_METRICS, KNOWN_METRICS, MAX_CASES, TOP_KEYS, SweepSpec, load_sweep

__all__ = [
    "CHECKPOINT_S", "DEFAULT_METRICS", "DISTRIBUTIONS", "KNOWN_METRICS", "MAX_CASES", "META_KEY", "RESULTS",
    "STATUSES", "TOP_KEYS", "Case", "Distribution", "SweepInterrupted", "SweepOutcome", "SweepSpec",
    "batches", "build_case_scenario", "case_id", "configure_parser", "default_workers", "load_sweep", "main",
    "process_pool", "read_results", "results_table", "run_case", "run_cases", "run_sweep", "run_sweep_cli",
    "set_key_path", "summary_markdown", "sweep", "write_plots", "write_report", "write_results",
]
