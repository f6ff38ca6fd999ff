"""hydrosim: a MuJoCo testbed for robust control of hydraulic robot arms.

Flow: scenario file -> :func:`load` (validated, immutable :class:`Scenario`) -> :class:`Simulation`
-> :class:`Trace` -> outputs (metrics, parquet, Rerun recording). See README.md.
"""

from .api import RunResult, run_scenario
from .errors import InputError, RunError
from .scenario import Scenario, from_dict, load
from .simulation import Simulation, run
from .trace import Trace

__all__ = ["InputError", "RunError", "RunResult", "Scenario", "Simulation", "Trace", "from_dict", "load",
           "run", "run_scenario"]
