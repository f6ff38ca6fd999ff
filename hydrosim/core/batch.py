"""Batched worlds: N runs of a scenario (or of N variants of it) advanced by one call, on every core.

    from hydrosim.core.batch import Batch
    worlds = [sc.replace({"seed": s, "joints.elbow.gains.lam": lam}) for s, lam in ...]
    traces = Batch(worlds).run()        # one Trace per world, in order

Each world is a :class:`~hydrosim.core.simulation.Simulation` of its own scenario: the worlds may differ in
anything a sweep varies (gains, plant and valve parameters, faults, seeds, initial state, the duration);
each world's trace is bit-identical to ``Simulation(scenario).run()`` of the same scenario
(tests/test_batch.py), because it is that run: the same sample pipeline on the world's own arrays.

How it runs (docs/design.md, "Batched worlds"):

- The worlds' models come from the compiled-model cache (:mod:`hydrosim.core.model_cache`): worlds with the
  same model key share one copy, read only, unless a fault of theirs writes the model
  (:func:`hydrosim.core.faults.changes_model`: a payload, MuJoCo's friction); those get a copy each.
- ``threads`` worker threads (default: the CPUs this process may use, at most N) take the worlds in order;
  each runs its world's whole run (start, the compiled loop, the trace). The compiled loop releases Python's
  lock (:func:`hydrosim.core.threads.jit_nogil`), so the worlds' loops run in parallel, and one thread's
  Python work (building a run's arrays, the trace) overlaps the others' loops. MuJoCo's own batch
  (``mujoco.batch``) was not used: it steps worlds in C and runs no code of ours between ``mj_step1`` and
  ``mj_step2`` (the laws, sensors, valve-cylinders and trace rows of the pipeline) except as a MuJoCo
  plugin.
- Ctrl-C (or SIGTERM, SIGHUP) while a batch runs: every running world stops at its next segment of rows
  (at most 5,000; a world with a Python controller runs on to its end, as its run reports progress only
  there), the worlds not started are not run; each world's trace keeps its rows, with status "partial".
  :attr:`Batch.interrupt` holds the signal's exception.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Mapping, Sequence

from controllers.base import Controller
from hydrosim.core import model_cache
from hydrosim.core.faults import changes_model
from hydrosim.core.scenario import Scenario
from hydrosim.core.simulation import Simulation
from hydrosim.core.threads import cores
from hydrosim.core.trace import Trace
from hydrosim.interrupts import Interrupted, deferred_signals, interruptible

#: how often the caller's thread looks for a stop signal while the worlds run, s
_POLL_S = 0.05


def _needs_own_model(scenario: Scenario) -> bool:
    return any(changes_model(j.faults, j.actuator.kind) for j in scenario.joints)


def shared_model(scenario: Scenario, shared: dict[tuple, object]):
    """The compiled model a world of ``scenario`` runs on, read only, shared with the other worlds of its model
    key (built once per key into ``shared``); None when a fault of the world writes its model (it takes a copy
    of its own). The batch of whole runs and the step API's worlds (:mod:`hydrosim.batch_session`) share so:
    one model's arrays in the cache for all worlds, not one copy per world (the hydraulic elbow's is 4.9 MB;
    docs/performance.md, "Batched worlds")."""
    if _needs_own_model(scenario):
        return None
    key = model_cache.model_key(scenario)
    model = shared.get(key)
    if model is None:
        model = shared[key] = model_cache.build_model(scenario)
    return model


class Batch:
    """N worlds (one scenario each), run together by :meth:`run` (see the module docstring).

    ``controllers``: per world, a mapping joint -> controller object as for :class:`Simulation` (or None).
    ``threads``: worker threads (default: this process's CPUs, at most the number of worlds)."""

    def __init__(self, scenarios: Sequence[Scenario], controllers: Sequence[Mapping[str, Controller] | None]
                 | None = None, *, threads: int | None = None):
        scenarios = list(scenarios)
        if not scenarios:
            raise ValueError("scenarios: expected at least one world")
        for i, sc in enumerate(scenarios):
            if not isinstance(sc, Scenario):
                raise TypeError(f"scenarios[{i}]: expected a Scenario, got {type(sc).__name__}")
        given = list(controllers) if controllers is not None else [None] * len(scenarios)
        if len(given) != len(scenarios):
            raise ValueError(f"controllers: expected one entry per world ({len(scenarios)}), got {len(given)}")
        if threads is not None and (isinstance(threads, bool) or not isinstance(threads, int) or threads < 1):
            raise ValueError(f"threads: expected a whole number >= 1, got {threads!r}")
        self.scenarios = scenarios
        self.threads = min(threads or cores(), len(scenarios))
        shared: dict[tuple, object] = {}
        self.simulations: list[Simulation] = []
        for sc, ctrl in zip(scenarios, given, strict=True):
            self.simulations.append(Simulation(sc, ctrl, model=shared_model(sc, shared)))
        self.interrupt: BaseException | None = None
        self._stop: BaseException | None = None

    def __len__(self) -> int:
        return len(self.simulations)

    def _world(self, i: int) -> Trace:
        runs = []

        def check(_t: float) -> None:  # after every segment of the world's rows: a stop ends a world not at its end
            if self._stop is not None and runs[0].k < runs[0].prog.n_rows:
                raise Interrupted(getattr(self._stop, "signum", signal.SIGINT))

        run = self.simulations[i].start(progress=check)
        runs.append(run)
        if self._stop is None:
            run.advance()
        else:
            run.stop("partial", f"interrupted by {type(self._stop).__name__} before this world started")
        trace = self._traces[i] = run.finish()  # kept by the world itself: no signal in the caller can lose it
        return trace

    def run(self) -> list[Trace]:
        """Run every world to its end (or its first failure); one Trace per world, in order."""
        self._stop = self.interrupt = None
        n = len(self.simulations)
        self._traces: list[Trace | None] = [None] * n
        self._errors: list[BaseException | None] = [None] * n
        self._next = 0
        self._lock = threading.Lock()
        with deferred_signals():  # the worker threads inherit the blocked signals: only this one is interrupted
            if self.threads == 1:
                return self._serial()
            # the threads are started while the stop signals are held (a signal landing inside a pool's start
            # can lose a started thread), and the caller waits on an event, not on Thread.join: a join that a
            # KeyboardInterrupt interrupts can mark a running thread as ended (CPython 3.11), so the batch would
            # take its world for one not started. Each world keeps its own trace in self._traces.
            self._running = self.threads
            self._all_done = threading.Event()
            workers = [threading.Thread(target=self._worker, name=f"hydrosim-world-{w}", daemon=True)
                       for w in range(self.threads)]
            for w in workers:
                w.start()
            try:
                with interruptible():
                    while not self._all_done.wait(_POLL_S):  # a signal taken by a thread not ours (a BLAS
                        pass  # pool's, created with the signals unblocked) wakes no wait: look every _POLL_S
            except KeyboardInterrupt as exc:
                self._stop = self.interrupt = exc
            while True:  # the running worlds stop at their next segment; a second signal changes nothing
                try:
                    self._all_done.wait()
                    for w in workers:  # each has set its world's trace: only its exit is left
                        w.join()
                    break
                except KeyboardInterrupt:
                    continue
            for err in self._errors:
                if err is not None:
                    raise err  # a world's error is the batch's
            return [tr if tr is not None else self._world(i) for i, tr in enumerate(self._traces)]  # not started

    def _worker(self) -> None:
        """A worker thread: the next world not taken, until none is left or a stop signal came."""
        try:
            while self._stop is None:
                with self._lock:
                    i = self._next
                    if i >= len(self.simulations):
                        break
                    self._next = i + 1
                try:
                    self._world(i)
                except BaseException as exc:  # noqa: BLE001 (re-raised by run() in the caller's thread)
                    self._errors[i] = exc
        finally:
            with self._lock:
                self._running -= 1
                if self._running == 0:
                    self._all_done.set()

    def _serial(self) -> list[Trace]:
        out = []
        for i, sim in enumerate(self.simulations):  # a stop signal ends the running world's advance (partial)
            out.append(self._world(i))
            if self._stop is None and sim.interrupt is not None:
                self._stop = self.interrupt = sim.interrupt
        return out

    @property
    def wall_times_s(self) -> list[float]:
        """Each world's wall time in its compiled loop and Python laws, s (as ``Simulation.wall_time_s``)."""
        return [s.wall_time_s for s in self.simulations]


def run_batch(scenarios: Sequence[Scenario], controllers=None, *, threads: int | None = None) -> list[Trace]:
    """``Batch(scenarios, controllers, threads=threads).run()``."""
    return Batch(scenarios, controllers, threads=threads).run()

