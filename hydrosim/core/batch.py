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
from collections.abc import Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor, wait

from controllers.base import Controller
from hydrosim.core import model_cache
from hydrosim.core.faults import changes_model
from hydrosim.core.scenario import Scenario
from hydrosim.core.simulation import Simulation
from hydrosim.core.threads import cores
from hydrosim.core.trace import Trace
from hydrosim.interrupts import Interrupted, deferred_signals, interruptible


def _needs_own_model(scenario: Scenario) -> bool:
    return any(changes_model(j.faults, j.actuator.kind) for j in scenario.joints)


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
            model = None
            if not _needs_own_model(sc):
                key = model_cache.model_key(sc)
                model = shared.get(key)
                if model is None:
                    model = shared[key] = model_cache.build_model(sc)
            self.simulations.append(Simulation(sc, ctrl, model=model))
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
        return run.finish()

    def run(self) -> list[Trace]:
        """Run every world to its end (or its first failure); one Trace per world, in order."""
        self._stop = self.interrupt = None
        with deferred_signals():  # the worker threads inherit the blocked signals: only this one is interrupted
            if self.threads == 1:
                return self._serial()
            with ThreadPoolExecutor(self.threads, thread_name_prefix="hydrosim-world") as ex:
                futures = []
                try:  # a signal may land anywhere here (a thread of someone else's may have it unblocked)
                    with interruptible():
                        for i in range(len(self.simulations)):
                            futures.append(ex.submit(self._world, i))
                        wait(futures)
                except KeyboardInterrupt as exc:
                    self._stop = self.interrupt = exc
                    while True:  # the running worlds stop at their next segment; a second signal changes nothing
                        try:
                            wait(futures)
                            break
                        except KeyboardInterrupt:
                            continue
                done = [f.result() for f in futures]
            return done + [self._world(i) for i in range(len(done), len(self.simulations))]  # not submitted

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

