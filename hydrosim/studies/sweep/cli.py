"""The ``hydrosim sweep`` command line: its arguments, exit codes and messages; :func:`main` standalone.

    hydrosim sweep SWEEP.toml [--workers N] [--scheduler ADDRESS | --dask-local N] [--out DIR] [--resume | --force]
"""

from __future__ import annotations

import argparse
import sys

from hydrosim.errors import InputError
from hydrosim.studies.sweep.run import SweepInterrupted, run_sweep


def configure_parser(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the ``sweep`` arguments to a (sub)parser."""
    p.add_argument("sweep", help="sweep TOML file")
    p.add_argument("--workers", type=int, metavar="N", help="process-pool workers (default: every core)")
    dask = p.add_mutually_exclusive_group()
    dask.add_argument("--scheduler", metavar="ADDRESS", help="run on a dask.distributed scheduler (hydrosim[dask])")
    dask.add_argument("--dask-local", type=int, metavar="N",
                      help="run on a local dask.distributed cluster of N worker processes (hydrosim[dask])")
    p.add_argument("--out", help="output directory (default runs/<name>_sweep/)")
    again = p.add_mutually_exclusive_group()  # an existing DIR needs one of them
    again.add_argument("--resume", action="store_true", help="skip the cases already in DIR/results.parquet")
    again.add_argument("--force", action="store_true",
                       help="replace an existing DIR (deleted before the sweep starts; through a symlink, the "
                            "directory it points to)")
    p.add_argument("--allow-code", action="store_true",
                   help="import the Python code the sweep or its scenario names (controllers package.module:Class)")
    return p


def run_sweep_cli(args) -> int:
    """The ``sweep`` subcommand: 0 done (failed cases are results), 1 some cases lost by the executor,
    128 + the signal (130 Ctrl-C, 143 SIGTERM) interrupted, the finished cases kept; InputError propagates
    (the caller prints it and exits 2)."""
    from hydrosim.interrupts import stop_on_signals

    def log(msg):
        print(msg, file=sys.stderr)

    try:
        with stop_on_signals():
            res = run_sweep(args.sweep, workers=args.workers, scheduler=args.scheduler,
                            dask_local=args.dask_local, out=args.out, resume=args.resume, progress=True, log=log,
                            allow_code=args.allow_code, force=getattr(args, "force", False))
    except SweepInterrupted as exc:
        print(f"{exc}; finish with: hydrosim sweep {args.sweep} --resume"
              + (f" --out {args.out}" if args.out else ""), file=sys.stderr)
        return 128 + exc.signum
    counts = ", ".join(f"{k} {v}" for k, v in res.counts.items())
    rate = f", {res.ran / res.run_wall_s:.3g} cases/s" if res.ran and res.run_wall_s > 0 else ""
    print(f"{res.total} cases ({res.skipped} from an earlier run, {res.ran} run in {res.run_wall_s:.1f} s{rate}): "
          f"{counts}")
    print(f"outputs: {res.out}/ (results.parquet, summary.md, plots/)")
    if res.counts.get("lost"):
        print(f"error: {res.counts['lost']} cases were lost by the executor; rerun with --resume", file=sys.stderr)
        return 1
    return 0


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        self.exit(2, f"error: {self.prog}: {message}\n")


def main(argv: list[str] | None = None) -> int:
    """The ``sweep`` subcommand as a standalone entry point: ``main(["SWEEP.toml", "--workers", "2"])``."""
    package_doc = sys.modules[__package__].__doc__  # the first line of hydrosim.studies.sweep's
    p = configure_parser(_Parser(prog="hydrosim sweep", description=package_doc.splitlines()[0]))
    try:
        args = p.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    try:
        return run_sweep_cli(args)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
