"""Running a sweep: submitting its cases, collecting the rows, checkpoints, Ctrl-C, a broken pool's cases
rerun one per process, and ``--resume``.

Running: the cases go in consecutive groups (:func:`batches`), each a call of :func:`run_cases` (a top-level
function of picklable plain data: per case the scenario document as TOML text, the swap and the overrides)
that runs its cases as one batch of worlds (:mod:`hydrosim.core.batch`; results as :func:`run_case` gives
them, case by case), on a ``concurrent.futures.Executor``: a process pool (forkserver, one group at a time per
process: MuJoCo's control callback is process-global) by default, or dask.distributed (``--dask-local N``
starts a LocalCluster of N single-threaded worker processes, ``--scheduler ADDRESS`` connects to a running
one; the workers need hydrosim installed). A case that fails is recorded (status ``failed`` / ``diverged`` for
a run that stopped, ``invalid`` for a case the loader rejects, e.g. a negative J drawn, ``error`` for an
exception) and the sweep goes on. A worker process that dies (a crash in native code, the OOM killer) breaks a
process pool and every case it held: those are then rerun one per process, and a case whose process dies even
alone is recorded as ``crashed``.
A case the executor lost otherwise (e.g. dask's KilledWorker) is recorded as ``lost`` and rerun by
``--resume``. Ctrl-C cancels the pending cases, keeps the finished ones in results.parquet and exits 130
(SIGTERM: the same, 143); on the process pool the running cases finish first (its workers ignore SIGINT;
SIGTERM sent to a worker ends it), on dask they are dropped. ``--resume`` skips every case of
results.parquet (by id) except the lost ones. results.parquet is also checkpointed (atomically) after the
first case, each time the finished cases have doubled, and at least every 30 s; without ``--resume`` an
existing one is replaced. An output that cannot be written (a read-only directory, a full disk) stops the
sweep with one line ``<path>: cannot write (<reason>)`` (:class:`WriteError`, an InputError: exit 2); the
last good results.parquet is kept and ``--resume`` continues from it. The workers and the forkserver end
when this process dies, even by SIGKILL (:mod:`hydrosim.children`). An existing output
directory needs ``--resume`` or ``--force`` (deleted before the sweep starts); a second command writing
there is refused (:func:`hydrosim.outputs.rundir.claim_output`).
"""

from __future__ import annotations

import signal
import sys
import time
from collections.abc import Mapping
from concurrent.futures import BrokenExecutor, CancelledError, Executor, Future, ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq

from hydrosim.errors import InputError
from hydrosim.outputs.rundir import claim_output
from hydrosim.studies.sweep.case import run_case, run_cases
from hydrosim.studies.sweep.cases import Case
from hydrosim.studies.sweep.executors import check_options, default_workers, open_executor, process_pool
from hydrosim.studies.sweep.report import write_report
from hydrosim.studies.sweep.results import RESULTS, STATUSES, WriteError, write_results, write_text_whole, writing
from hydrosim.studies.sweep.spec import SweepSpec, load_sweep

CHECKPOINT_S = 30.0


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM under :func:`hydrosim.interrupts.stop_on_signals`) during a sweep: the finished
    cases are in ``out/results.parquet``. ``signum`` is the signal's number."""

    def __init__(self, out: Path, done: int, total: int, signum: int = signal.SIGINT):
        name = signal.Signals(signum).name
        super().__init__(f"interrupted ({name}): {done} of {total} cases done in {out / RESULTS}")
        self.out, self.done, self.total, self.signum = out, done, total, int(signum)


@dataclass
class SweepOutcome:
    out: Path
    total: int
    skipped: int  # found in results.parquet (--resume)
    ran: int  # cases run (and recorded) by this call
    counts: dict  # status -> number of cases in results.parquet
    wall_s: float  # the whole call
    run_wall_s: float  # from the first submission to the last result
    executor: str = ""


def sweep(path, workers=None, scheduler=None, dask_local=None, out=None, resume=False, *,
          progress: bool = False, executor: Executor | None = None, allow_code: bool = False) -> Path:
    """Run a sweep file; returns the output directory. Raises :class:`SweepInterrupted` on Ctrl-C
    (after writing the finished cases) and :class:`InputError` for bad input."""
    return run_sweep(path, workers, scheduler, dask_local, out, resume, progress=progress, executor=executor,
                     allow_code=allow_code).out


def run_sweep(path, workers=None, scheduler=None, dask_local=None, out=None, resume=False, *,
              progress: bool = False, executor: Executor | None = None, log=None, report: bool = True,
              checkpoint_s: float = CHECKPOINT_S, allow_code: bool = False, force: bool = False) -> SweepOutcome:
    """:func:`sweep` with its counts and timings. ``executor``: an Executor of the caller's to run the cases
    on (the caller shuts it down). ``log``: a callable for progress messages (default: none). ``report``:
    write summary.md and plots/ (else only results.parquet; :func:`write_report` makes them later).

    ``out`` is claimed for the whole sweep (:func:`hydrosim.outputs.rundir.claim_output`, in place): an
    existing directory needs ``resume`` (continued) or ``force`` (deleted before the sweep starts), another
    command writing there is refused; all :class:`InputError` before any case runs."""
    t_start = time.perf_counter()
    log = log or (lambda msg: None)
    check_options(workers, scheduler, dask_local, executor)
    spec = load_sweep(path, allow_code=allow_code)
    out = Path(out) if out is not None else Path("runs") / f"{spec.name}_sweep"
    with claim_output(out, force=force, resume=resume, in_place=True, log=log):
        return _run_claimed(spec, out, workers, scheduler, dask_local, resume, progress=progress, executor=executor,
                            log=log, report=report, checkpoint_s=checkpoint_s, t_start=t_start)


def _run_claimed(spec: SweepSpec, out: Path, workers, scheduler, dask_local, resume: bool, *, progress: bool,
                 executor: Executor | None, log, report: bool, checkpoint_s: float, t_start: float) -> SweepOutcome:
    """The sweep into ``out``, claimed by :func:`run_sweep`."""
    cases = spec.cases()
    by_id = {c.id: c for c in cases}
    rows: dict[str, dict] = {}
    if resume:
        rows = _read_previous(out / RESULTS, by_id, log)
    todo = [c for c in cases if c.id not in rows]
    skipped = len(cases) - len(todo)
    with writing(out):
        out.mkdir(parents=True, exist_ok=True)
    write_text_whole(out / "sweep.toml", spec.text)
    write_text_whole(out / "base_scenario.toml", spec.base_text)

    saver = _Checkpoints(out / RESULTS, spec, cases, rows, checkpoint_s)
    interrupted: int | None = None  # the signal that stopped the sweep
    ran = 0
    run_wall = 0.0
    kind = ""
    if todo:
        with open_executor(workers, scheduler, dask_local, executor, len(todo)) as (ex, kind, cancel):
            log(f"{spec.name}: {len(cases)} cases, {skipped} already done, {len(todo)} to run on {kind}")
            t_run = time.perf_counter()
            futures: dict[Future, list[Case]] = {}
            bar = _progress_bar(len(todo), spec.name, progress)
            failed = 0
            try:
                for group in batches(todo, len(spec.labels), _workers_of(workers, dask_local)):
                    futures[ex.submit(run_cases, [case.payload(spec) for case in group])] = group
                for fut in as_completed(list(futures)):
                    group = futures.pop(fut)
                    for case, row in zip(group, _collect(fut, group), strict=True):
                        if row is not None:
                            rows[case.id] = row
                            ran += row["status"] != "lost"
                            failed += row["status"] != "complete"
                    saver.maybe()  # before the progress bar shows the cases
                    bar.update(len(group))
                    if failed:
                        bar.set_postfix(failed=failed, refresh=False)
            except KeyboardInterrupt as exc:
                interrupted = getattr(exc, "signum", signal.SIGINT)
                for f in futures:
                    f.cancel()
                ran += _collect_done(futures, rows)
                cancel()
                saver.write()
            except WriteError:
                for f in futures:
                    f.cancel()
                cancel()
                raise
            finally:
                bar.close()
                run_wall = time.perf_counter() - t_run
        if interrupted is not None:  # cases that finished while the executor shut down
            ran += _collect_done(futures, rows)
        elif executor is None and scheduler is None and dask_local is None:
            suspects = [c for c in todo if c.id in rows and rows[c.id]["status"] == "lost"
                        and rows[c.id]["error"].startswith("BrokenProcessPool")]
            if suspects:
                log(f"a worker process died: rerunning the {len(suspects)} cases it held, one per process")
                saver.write()
                t_iso = time.perf_counter()
                interrupted = _isolate(spec, suspects, rows, min(workers or default_workers(), len(suspects)),
                                       progress)
                ran += sum(rows[c.id]["status"] != "lost" for c in suspects)
                run_wall += time.perf_counter() - t_iso
    saver.write()
    counts = {s: n for s in STATUSES if (n := sum(r["status"] == s for r in rows.values()))}
    if interrupted is not None:
        raise SweepInterrupted(out, len(rows), len(cases), interrupted)
    if report:
        with writing(out):
            write_report(out)
    return SweepOutcome(out, len(cases), skipped, ran, counts, time.perf_counter() - t_start, run_wall, kind)


class _Checkpoints:
    """Writing results.parquet as cases finish: after the first case, then each time the number of rows has
    doubled since the last write, and at least every ``every_s`` seconds (so the writes cost O(cases) in
    all, and the file on disk holds at least half of the finished cases, or those of ``every_s`` ago). A
    write that fails (a full disk) leaves the last good file; :meth:`write` then raises a
    :class:`WriteError` that says how many cases it keeps."""

    def __init__(self, path: Path, spec: SweepSpec, cases: list[Case], rows: dict, every_s: float):
        self.path, self.spec, self.cases, self.rows, self.every_s = path, spec, cases, rows, every_s
        self.saved = len(rows) if path.exists() else 0  # --resume: those rows are in the file already
        self.last = time.monotonic()

    def maybe(self) -> None:
        if len(self.rows) >= 2 * max(self.saved, 1) or time.monotonic() - self.last > self.every_s:
            self.write()

    def write(self) -> None:
        try:
            write_results(self.path, self.spec, self.cases, self.rows)
        except WriteError as exc:
            kept = (f"{self.path} keeps the {self.saved} cases of the last checkpoint ({len(self.rows)} done); "
                    if self.saved else "")
            raise WriteError(exc.path, exc.reason, f"{kept}finish with --resume where there is room") from None
        self.saved, self.last = len(self.rows), time.monotonic()


def _run_alone(payload: dict) -> dict:
    """One case in a process of its own (called from a parent thread)."""
    with process_pool(1) as ex:
        try:
            return ex.submit(run_case, payload).result()
        except BrokenExecutor:
            return {"status": "crashed", "error": "the worker process died running this case, also alone"}


def _isolate(spec: SweepSpec, suspects: list[Case], rows: dict, n: int, progress: bool) -> int | None:
    """Rerun the cases of a broken pool, each in its own process, n at a time. The signal if interrupted."""
    bar = _progress_bar(len(suspects), f"{spec.name} (one per process)", progress)
    pool = ThreadPoolExecutor(n)
    futures = {pool.submit(_run_alone, c.payload(spec)): c for c in suspects}
    try:
        for fut in as_completed(list(futures)):
            case = futures.pop(fut)
            rows[case.id] = _row(case, fut.result())
            bar.update(1)
    except KeyboardInterrupt as exc:
        pool.shutdown(wait=True, cancel_futures=True)
        for fut, case in futures.items():
            if fut.done() and not fut.cancelled():
                rows[case.id] = _row(case, fut.result())
        return getattr(exc, "signum", signal.SIGINT)
    finally:
        bar.close()
        pool.shutdown(wait=True)
    return None


def _progress_bar(total: int, name: str, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, desc=name, unit="case", file=sys.stderr, disable=not enabled, dynamic_ncols=True,
                mininterval=0.5, smoothing=0.1)


def _collect(fut: Future, group: list[Case]) -> list[dict | None]:
    """The rows of a finished future's cases (None: cancelled or interrupted inside the run, not recorded)."""
    try:
        results = fut.result()
    except CancelledError:
        return [None] * len(group)
    except Exception as exc:  # noqa: BLE001 - the executor lost the cases (a worker died, ...)
        results = [{"status": "lost", "error": f"{type(exc).__name__}: {exc}"}] * len(group)
    return [None if result.get("status") == "partial" else _row(case, result)
            for case, result in zip(group, results, strict=True)]


def _collect_done(futures: dict[Future, list[Case]], rows: dict) -> int:
    n = 0
    for f, group in list(futures.items()):
        if f.done() and not f.cancelled():
            futures.pop(f)
            for case, row in zip(group, _collect(f, group), strict=True):
                if row is not None and row["status"] != "lost":
                    rows[case.id] = row
                    n += 1
    return n


#: cases per submitted batch at most (a batch's cases finish together: progress and checkpoints go by batch)
BATCH_CASES = 8


def _workers_of(workers, dask_local) -> int:
    return workers or dask_local or default_workers()


def batches(cases: list[Case], labels: int, workers: int) -> list[list[Case]]:
    """The cases in consecutive groups, each run as one batch of worlds by a worker (:func:`run_cases`): about
    four groups per worker (so the workers stay busy to the end), at most :data:`BATCH_CASES` cases, a multiple
    of the number of controller labels where it can be (a draw's labels share the plant: one compiled model)."""
    size = max(1, min(BATCH_CASES, -(-len(cases) // (4 * max(1, workers)))))
    if labels > 1 and size >= labels:
        size -= size % labels
    return [cases[i: i + size] for i in range(0, len(cases), size)]


def _row(case: Case, result: Mapping[str, Any]) -> dict:
    row = {"case": case.index, "case_id": case.id, "controller": case.label, "law": case.controller,
           "grid_point": case.grid_point, "draw": case.draw, **case.values,
           "status": result["status"], "error": result.get("error"), "warnings": result.get("warnings"),
           "t_end": result.get("t_end")}
    row["metrics"] = dict(result.get("metrics") or {})
    return row


def _read_previous(path: Path, by_id: Mapping[str, Case], log) -> dict[str, dict]:
    """The rows of an earlier results.parquet that are cases of this sweep (lost ones are rerun)."""
    if not path.exists():
        log(f"--resume: no {path}; running every case")
        return {}
    try:
        table = pq.read_table(str(path))
    except Exception as exc:  # noqa: BLE001
        raise InputError(str(path), "", f"cannot read it to resume ({type(exc).__name__}: {exc}); "
                                        "delete it or run without --resume") from None
    fixed = {"case", "case_id", "controller", "law", "grid_point", "draw", "status", "error", "warnings", "t_end"}
    rows, foreign = {}, 0
    for rec in table.to_pylist():
        case = by_id.get(rec.get("case_id"))
        if case is None:
            foreign += 1
            continue
        if rec.get("status") not in STATUSES or rec["status"] == "lost":
            continue
        axes = set(case.values)
        metrics = {k: v for k, v in rec.items() if k not in fixed and k not in axes and v is not None}
        rows[case.id] = _row(case, {"status": rec["status"], "error": rec.get("error"),
                                    "warnings": rec.get("warnings"), "t_end": rec.get("t_end"),
                                    "metrics": metrics})
    if foreign:
        log(f"--resume: {foreign} rows of {path} are not cases of this sweep and are dropped")
    return rows
