"""Warm-up of a process that forks simulation workers (the sweep's forkserver,
:func:`hydrosim.studies.sweep.executors.process_pool`).

A fresh process pays ~0.45 s on its first compiled call: numba builds its compiler context and loads the
sample pipeline from its on-disk cache. Importing this module does that once, by a few samples of the unit
plant under SMCSPO (nothing is written), so that every worker forked afterwards starts warm; without numba
it does nothing. ``warm()`` may also be called directly.
"""

from __future__ import annotations

from controllers.jit import JIT
from hydrosim.core.scenario import from_dict
from hydrosim.core.simulation import Simulation
from hydrosim.step_warmup import SCENARIO  # the warm-up's scenario (the step API's warm-up runs it too)


def warm() -> bool:
    """Run the warm-up; whether the compiled pipeline ran (False without numba)."""
    if not JIT:
        return False
    sim = Simulation(from_dict(SCENARIO))
    sim.run()
    return sim.compiled


try:
    warm()
except Exception:  # noqa: BLE001 - a warm-up is an optimisation: a failure here must not break the pool
    pass
