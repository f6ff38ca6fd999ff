"""The ``hydrosim`` command line: run, view, list.

A scenario (``run``, ``compare``, ``identify --scenario``) or sweep (``sweep``) argument is a file, or the name
of a bundled one (``elbow_step``, ``faults/sensor_faults`` or ``sensor_faults``; ``hydrosim list`` shows them):
an existing file wins (see hydrosim.bundled).

Exit status: 0 success; 1 a run that diverged or failed (its outputs are written, marked with their
status); 2 bad input (one line ``error: ...`` on stderr, nothing written); 130 / 143 interrupted by Ctrl-C
(SIGINT) / SIGTERM (the outputs up to that sample are written, marked partial).
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
from pathlib import Path

from hydrosim.bundled import SCENARIO, SWEEP, bundled, description, resolve, scenarios_dir
from hydrosim.errors import InputError
from hydrosim.interrupts import (
    Interrupted,
    child_signal_defaults,
    deferred_signals,
    interruptible,
    signal_name,
    stop_on_signals,
)


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no usage dump
        self.exit(2, f"error: {self.prog}: {message}\n")


#: the one-line help of the commands whose options are defined only when they run (see _parser)
_LAZY_HELP = {"serve": "serve a scenario in real time: external joints commanded over UDP",
              "sweep": "parameter sweeps and Monte Carlo studies on all cores or Dask"}

_FORCE_HELP = ("replace an existing output directory (swapped whole once the new one is complete; through a "
               "symlink, the directory it points to)")


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("hydrosim")
    except PackageNotFoundError:  # a checkout used without installing
        return "(not installed)"


def _parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser; the options of ``serve`` and ``sweep`` are defined only when ``command`` is that one,
    so that another command, ``--help``, ``--version`` or ``list`` does not import what those need."""
    p = _Parser(prog="hydrosim", description="A MuJoCo testbed for robust control of hydraulic robot arms.")
    p.add_argument("--version", action="version", version=f"hydrosim {_version()}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser, metavar="COMMAND",
                           title="commands (hydrosim COMMAND --help for one)")

    run = sub.add_parser("run", help="run a scenario file and write its outputs")
    run.add_argument("scenario", help="scenario TOML file, or a bundled scenario's name (hydrosim list)")
    run.add_argument("--out", help="output directory (default runs/<name>/)")
    run.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY.PATH=VALUE",
                     help="override a scenario value, e.g. joints.elbow.gains.kp=40 (repeatable)")
    run.add_argument("--controller", dest="swaps", action="append", default=[], metavar="JOINT=NAME",
                     help="swap a joint's controller, e.g. elbow=pid (its gains become that controller's defaults)")
    run.add_argument("--no-record", action="store_true", help="do not write recording.rrd")
    run.add_argument("--allow-code", action="store_true",
                     help="import the Python code the scenario names (controller = \"package.module:Class\"): it "
                          "runs with your rights; without it such a name is refused and nothing is imported")
    run.add_argument("--force", action="store_true", help=_FORCE_HELP)
    run.add_argument("--live", nargs="?", const="spawn", metavar="ADDRESS",
                     help="also stream the run to a Rerun viewer: spawned, or at a gRPC address")
    run.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                     help="show the simulated time on stderr as the run goes (default: when stderr is a terminal)")

    if command == "serve":
        from hydrosim.serve import configure_parser as serve_parser

        serve_parser(sub)
    else:
        sub.add_parser("serve", help=_LAZY_HELP["serve"])

    cmp = sub.add_parser("compare", help="run a scenario once per controller on one joint, overlaid in one recording")
    cmp.add_argument("scenario", help="scenario TOML file, or a bundled scenario's name (hydrosim list)")
    cmp.add_argument("--joint", required=True, help="the joint whose controller changes")
    cmp.add_argument("--controllers", required=True, help="comma-separated controller names, e.g. smcspo,pdsmcspo")
    cmp.add_argument("--matched", action="store_true",
                     help="also run the matched SMC equivalent of each PD law (K'/kd, kp/kd, eps_c/kd)")
    cmp.add_argument("--out", help="output directory (default runs/<name>_compare/)")
    cmp.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY.PATH=VALUE",
                     help="override a scenario value for every run (repeatable)")
    cmp.add_argument("--no-record", action="store_true", help="do not write recording.rrd")
    cmp.add_argument("--allow-code", action="store_true",
                     help="import the Python code the scenario or --controllers name (package.module:Class)")
    cmp.add_argument("--force", action="store_true", help=_FORCE_HELP)
    cmp.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                     help="show the simulated time of each run on stderr (default: when stderr is a terminal)")

    ident = sub.add_parser("identify", help="identify J and B of a joint from its frequency response")
    ident.add_argument("--joint", default="elbow", help="the joint to excite (default elbow)")
    ident.add_argument("--method", default="tsp", help="tsp (time-stretched pulse, the paper's) or chirp")
    ident.add_argument("--scenario", help="scenario file (default: the arm, elbow on its default actuator)")
    ident.add_argument("--band", help="fit band in Hz, LOW,HIGH (default 0.1,3)")
    ident.add_argument("--amplitude", type=float, help="excitation peak torque, N m")
    ident.add_argument("--out", help="output directory (default runs/identify_<joint>_<method>/)")
    ident.add_argument("--force", action="store_true", help=_FORCE_HELP)
    ident.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                       help="show the simulated time on stderr (default: when stderr is a terminal)")

    rep = sub.add_parser("report", help="reproduce the paper's results and audit every claim (report.md, claims.json)")
    rep.add_argument("--out", help="output directory (default runs/report/; the committed one: docs/report)")
    rep.add_argument("--force", action="store_true", help=_FORCE_HELP)
    rep.add_argument("--quick", action="store_true", help="fewer frequencies and shorter runs (under a minute)")

    sweep = sub.add_parser("sweep", help=_LAZY_HELP["sweep"])
    if command == "sweep":
        from hydrosim.studies.sweep import configure_parser

        configure_parser(sweep)

    from hydrosim.validation import configure_parser as configure_validate

    configure_validate(sub.add_parser("validate", help="compare the hydraulics with Hopsan's reference traces "
                                                       "(report, figures; exit 1 when a case fails)"))

    view = sub.add_parser("view", help="open the Rerun viewer on a run directory or an .rrd file")
    view.add_argument("path")

    sub.add_parser("list", help="list joints, controllers, actuators, signal kinds and bundled scenarios")
    return p


def main(argv: list[str] | None = None) -> int:
    from hydrosim.outputs.places import command_scope  # light: no MuJoCo, no numpy

    # first thing: every thread created from here on (BLAS, numba, Rerun, pyarrow) inherits the blocked
    # stop signals, so only hydrosim's watcher takes them (hydrosim.interrupts)
    with stop_on_signals(), command_scope():
        return _main(argv)


def _command(argv: list[str]) -> str | None:
    """The command ``argv`` names (its first word that is not an option), or None when it names none."""
    return next((a for a in argv if not a.startswith("-")), None)


def _prepare() -> None:
    """Compile or load the pipeline before the first run, announced on stderr when it compiles."""
    from hydrosim.precompile import prepare

    prepare()


def _main(argv: list[str] | None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv:  # bare `hydrosim`: what it does and its commands, not just "a command is required"
        _parser().print_help()
        return 2
    try:
        args = _parser(_command(argv)).parse_args(argv)
    except SystemExit as exc:  # --help, or a usage error already printed as one line
        return int(exc.code or 0)
    try:
        if getattr(args, "scenario", None) is not None:  # run, compare, identify --scenario
            args.scenario = str(resolve(args.scenario, SCENARIO))
        if args.command == "sweep":
            args.sweep = str(resolve(args.sweep, SWEEP))
        if args.command == "run":
            return _run(args)
        if args.command == "compare":
            return _compare(args)
        if args.command in ("identify", "report", "serve"):  # sweep: its forkserver warms the workers
            _prepare()
        if args.command == "identify":
            return _identify(args)
        if args.command == "report":
            from hydrosim.studies.report import main_report

            return main_report(args)
        if args.command == "sweep":
            from hydrosim.studies.sweep import run_sweep_cli

            return run_sweep_cli(args)
        if args.command == "validate":
            from hydrosim.validation.validate import main_validate

            return main_validate(args)
        if args.command == "view":
            return _view(args)
        if args.command == "serve":
            from hydrosim.serve import run_serve

            return run_serve(args)
        return _list()
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. `hydrosim list | head -1`: the reader left; stay quiet
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except KeyboardInterrupt as exc:  # outside a run's loop: nothing half-written (outputs are atomic)
        signum = exc.signum if isinstance(exc, Interrupted) else signal.SIGINT
        print(f"interrupted ({signal.Signals(signum).name})", file=sys.stderr)
        return 128 + signum


def _check_out(out: Path, force: bool) -> None:
    """Claim the output directory for the rest of the command (hydrosim.outputs.rundir.claim_for_command)."""
    from hydrosim.outputs.rundir import claim_for_command

    claim_for_command(out, force)


def _run(args) -> int:
    from hydrosim.core.overrides import parse_controller_swap, parse_override
    from hydrosim.core.scenario import load

    overrides = dict(parse_override(s) for s in args.overrides)
    swaps = dict(parse_controller_swap(s) for s in args.swaps)
    scenario = load(args.scenario, overrides, swaps, allow_code=args.allow_code)
    out = Path(args.out) if args.out else Path("runs") / scenario.name
    _check_out(out, args.force)
    _freeze_heap()
    if not args.no_record:  # the input is good: the writer imports Rerun while this process prepares and runs
        _start_recording_writer()
    from hydrosim.api import run_scenario  # the simulation, once the input is known to be good
    from hydrosim.outputs.rundir import write_run

    _prepare()
    live = args.live
    if live is not None and live != "spawn":
        from hydrosim.outputs.live import LiveSink, parse_address

        parse_address(live)  # a malformed address is bad input, before the run
        live = LiveSink(live, warn=lambda msg: print(f"warning: {msg}", file=sys.stderr))
    show = sys.stderr.isatty() if args.progress is None else args.progress
    progress = _Progress(scenario.duration, sys.stderr.isatty()) if show else None
    late = None  # a stop signal that arrived while the outputs were written (they are complete)
    try:
        # from the start of the run to the last file, a signal is held, except in the simulation loop
        with deferred_signals():
            result = run_scenario(scenario, record=not args.no_record, live=live, progress=progress)
            if progress is not None:
                progress.close()
                print(f"writing the outputs to {out}/", file=sys.stderr, flush=True)
            write_run(out, result.scenario, result.trace, result.metrics, record=not args.no_record)
    except Interrupted as exc:
        late = exc
    _print_metrics(result.metrics)
    for w in result.metrics.get("warnings", []):
        print(f"warning: {w}", file=sys.stderr)
    print(f"outputs: {out}/")
    if not args.no_record:
        print(f"open the recording: hydrosim view {out}")
    status = result.trace.status
    if status == "partial":
        print(f"interrupted: {result.trace.message}; outputs up to that sample written", file=sys.stderr)
        return 128 + getattr(result.interrupt, "signum", signal.SIGINT)
    if late is not None:
        print(f"interrupted ({signal_name(late)}) after the run: its outputs are complete", file=sys.stderr)
        return 128 + late.signum
    if status != "complete":
        print(f"error: {result.trace.message}", file=sys.stderr)
        return 1
    return 0


class _Progress:
    """``simulated T of D s`` on stderr: overwritten in place on a terminal, a line at most every 0.5 s
    otherwise (the first as soon as the loop has run its first rows)."""

    def __init__(self, duration: float, tty: bool):
        import time

        self.duration, self.tty, self.clock, self.last = duration, tty, time.monotonic, None

    def __call__(self, t: float) -> None:
        now = self.clock()
        if self.last is not None and now - self.last < 0.5 and t < self.duration:
            return
        self.last = now
        text = f"simulated {t:.1f} of {self.duration:g} s"
        sys.stderr.write(f"\r{text}" if self.tty else f"{text}\n")
        sys.stderr.flush()

    def close(self) -> None:
        if self.tty and self.last is not None:
            sys.stderr.write("\n")


def _freeze_heap() -> None:
    """The command's objects so far (its modules, the scenario) out of the cyclic collector's reach
    (``gc.freeze``), with or without a recording: they live until the command ends anyway. The collector then
    no longer walks them at each full collection (the imports of numba and the pipeline that follow trigger
    several), and a writer forked next (hydrosim.outputs.recording.forking) shares their memory pages without
    this process copying them (a collection writes into every object it walks, and each write to a shared page
    copies it). Measured: docs/recordings.md, "Writing, threads and cost". A command only: a library caller's
    objects are never frozen."""
    import gc

    gc.freeze()


def _start_recording_writer() -> None:
    """The recording's writer process imports Rerun while the pipeline is prepared and the run simulates
    (hydrosim.outputs.recording.sinks), started once the input is known good; one never sent a recording (a
    failure before the outputs) is killed at exit."""
    from hydrosim.outputs.recording.sinks import start_writer

    start_writer()


def _compare(args) -> int:
    from hydrosim.core.overrides import parse_override
    from hydrosim.core.scenario import load
    from hydrosim.studies.compare import closeness_lines, compare, interrupted, metrics_table

    overrides = dict(parse_override(s) for s in args.overrides)
    scenario = load(args.scenario, overrides, allow_code=args.allow_code)
    names = [n.strip() for n in args.controllers.split(",") if n.strip()]
    out = Path(args.out) if args.out else Path("runs") / f"{scenario.name}_compare"
    _check_out(out, args.force)
    _freeze_heap()
    if not args.no_record:  # the input is good: the writer imports Rerun while this process prepares and runs
        _start_recording_writer()
    _prepare()
    show = sys.stderr.isatty() if args.progress is None else args.progress
    progress = _Progress(scenario.duration, sys.stderr.isatty()) if show else None
    results = compare(scenario, args.joint, names, matched=args.matched, out=out, record=not args.no_record,
                      progress=progress)
    if progress is not None:
        progress.close()
    stop = interrupted(results)
    if not results:  # stopped before the first run had a row: nothing to write
        raise stop
    rows = metrics_table(results, args.joint)
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    print(f"{scenario.name}: joint {args.joint}")
    for r in rows:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)))
    for line in closeness_lines(results):
        print(f"warning: {line}", file=sys.stderr)
    for label, r in results.items():
        for w in r.metrics.get("warnings", []):
            print(f"warning: {label}: {w}", file=sys.stderr)
    print(f"outputs: {out}/")
    if not args.no_record:
        print(f"open the recording: hydrosim view {out}")
    if stop is not None:
        label = next((label for label, r in results.items() if r.interrupt is not None), None)
        done = sum(r.trace.status == "complete" for r in results.values())
        where = (f"in the run {label} ({results[label].trace.message}); the {done} complete run(s) before it and "
                 f"its rows so far" if label else f"after the runs; the {done} complete runs")
        print(f"interrupted by {signal_name(stop)} {where} are written to {out}/", file=sys.stderr)
        return 128 + getattr(stop, "signum", signal.SIGINT)
    return 0 if all(r.trace.status == "complete" for r in results.values()) else 1


def _identify(args) -> int:
    from hydrosim.studies.identify import IdentifyInterrupted, identify

    if args.out:
        out = Path(args.out)
    else:
        for option, value in (("--joint", args.joint), ("--method", args.method)):  # they name runs/<dir>
            if not value or "/" in value or value.startswith("."):
                raise InputError(option, value, "expected a name (no '/', not starting with '.')")
        out = Path("runs") / f"identify_{args.joint}_{args.method}"
    _check_out(out, args.force)
    kwargs = {"band_hz": args.band} if args.band else {}
    if args.amplitude is not None:
        kwargs["amplitude"] = args.amplitude
    if sys.stderr.isatty() if args.progress is None else args.progress:
        kwargs["progress"] = lambda t: print(f"simulated {t:.1f} s of the excitation", file=sys.stderr, flush=True)
    try:
        doc = identify(args.scenario, joint=args.joint, method=args.method, out=out, **kwargs)
    except IdentifyInterrupted as exc:
        print(f"interrupted: {exc}", file=sys.stderr)
        return 128 + exc.signum
    lo, hi = doc["band_hz"]
    print(f"identified {args.joint} ({doc['method']}, {lo:g}-{hi:g} Hz): J = {doc['J']:.4g} kg m^2, "
          f"B = {doc['B']:.5g} N m s/rad, K = {doc['K']:.4g} N m/rad, tau = J/B = {doc['tau_s'] * 1e3:.3g} ms, "
          f"residual {doc['residual'] * 100:.2g} %")
    print(f"outputs: {out}/ (identify.json, bode.png)")
    return 0


def _print_metrics(metrics: dict) -> None:
    rows = [("joint", "controller", "rms_err rad", "max_err rad", "ss_err rad", "overshoot %", "settle s",
             "u_rms N m", "u_peak N m")]

    def f(v, fmt):
        return "-" if v is None else format(v, fmt)

    for joint, m in metrics["joints"].items():
        rows.append((joint, m["controller"], f(m.get("rms_error"), ".3e"), f(m.get("max_abs_error"), ".3e"),
                     f(m.get("steady_state_error"), ".2e"), f(m.get("overshoot_pct"), ".2f"),
                     f(m.get("settling_time_s"), ".3f"), f(m.get("u_rms"), ".4g"), f(m.get("u_peak"), ".4g")))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    print(f"{metrics['scenario']}: {metrics['status']}, {metrics['duration']:.4g} s simulated "
          f"in {metrics['wall_time_s']:.3g} s")
    for r in rows:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)))


def _view(args) -> int:
    path = Path(args.path)
    rrd = path / "recording.rrd" if path.is_dir() else path
    if not rrd.is_file():
        if path.is_dir() and (path / "metrics.json").is_file():
            raise InputError(str(path), "", "this run has no recording.rrd: it was run with --no-record "
                                            "(run it again without --no-record to get one)")
        raise InputError(str(path), "", "expected a run directory with recording.rrd, or an .rrd file")
    exe = Path(sys.executable).with_name("rerun")
    cmd = [str(exe) if exe.exists() else "rerun", str(rrd)]
    if os.environ.get("HYDROSIM_VIEW_DRY_RUN"):
        print(" ".join(cmd))
        return 0
    with interruptible():  # the viewer is a child with the usual signals; Ctrl-C here stops the wait
        return subprocess.call(cmd, preexec_fn=child_signal_defaults)


def _list() -> int:
    import controllers
    from hydrosim.core.actuators import ACTUATORS
    from hydrosim.core.plants import PLANTS
    from hydrosim.core.signals import KINDS

    for name, plant in PLANTS.items():
        params = ", ".join(f"{k} = {v}" for k, v in plant.params.items())
        print(f"plant {name}: joints {', '.join(plant.joints)}; parameters {params}")
    listed = [n if kind == "bundled" else f"{n} ({kind})" for n, kind in controllers.names().items()]
    print(f"controllers: {', '.join(listed)} (or package.module:Class)")
    print(f"actuators: {', '.join(ACTUATORS)}")
    print(f"signal kinds: {', '.join(KINDS)}")
    root = scenarios_dir()
    for kind, title in ((SCENARIO, "bundled scenarios (hydrosim run NAME)"),
                        (SWEEP, "bundled sweeps (hydrosim sweep NAME)")):
        files = bundled(kind)
        print(f"{title}, in {root}:")
        width = max(map(len, files), default=0)
        for name, path in files.items():
            print(f"  {name:<{width}}  {path.relative_to(root).as_posix()}: {description(path)}".rstrip(": "))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
