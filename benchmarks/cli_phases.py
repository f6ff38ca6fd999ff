"""Where the time of one ``hydrosim`` command goes (not a test): the command run in this fresh process, with a
timestamp before and after each phase, printed as one line ``PHASES {json}`` on stderr at exit.

    python benchmarks/cli_phases.py run scenarios/three_joint_demo.toml --out DIR [--no-record]

The functions timed are wrapped right after their module is imported (an import hook), so the order and the cost
of the imports stay those of the real command. benchmarks/bench_outputs.py runs it (``--cli``) and reports the
medians of :data:`PHASES`; the interpreter's own start and end are the wall time less the last mark.
"""

from __future__ import annotations

import atexit
import importlib.abc
import importlib.util
import json
import sys
import time
from pathlib import Path

T0 = time.perf_counter()
ROOT = Path(__file__).resolve().parents[1]

#: module -> the functions (or ``Class.method``) whose calls are marked ``name>`` (start) and ``name<`` (end)
WRAP = {
    "hydrosim.core.scenario": ["load"],
    "hydrosim.cli": ["_prepare"],
    "hydrosim.api": ["run_scenario"],
    "hydrosim.outputs.rundir": ["write_run", "write_parquet", "write_json"],
    "hydrosim.outputs.recording.sinks": ["begin_recording", "PendingRecording.result"],
}

#: (phase, from mark, to mark): marks missing in a run (no recording) give 0; "start" is this script's start
PHASES = [
    ("start, parse, load the scenario", "start", "load<"),
    ("import the simulation", "load<", "_prepare>"),
    ("prepare (compiled cache)", "_prepare>", "_prepare<"),
    ("simulate", "run_scenario>", "run_scenario<"),
    ("send the recording to its writer", "begin_recording>", "begin_recording<"),
    ("write trace.parquet, scenario.toml", "write_parquet>", "write_parquet<"),
    ("wait for the recording", "result>", "result<"),
    ("write metrics.json", "write_json>", "write_json<"),
    ("end (the writer's end waited for)", "main<", "exit"),
]

marks: list[tuple[str, float]] = []


def mark(name: str) -> None:
    marks.append((name, time.perf_counter() - T0))


def durations(found: dict[str, float]) -> dict[str, float]:
    """phase -> s, from one run's marks (name -> s after the start)."""
    found = {"start": 0.0, **found}
    return {name: found[b] - found[a] if a in found and b in found else 0.0 for name, a, b in PHASES}


def _wrap(owner, name: str, label: str) -> None:
    f = getattr(owner, name)

    def timed(*args, **kwargs):
        mark(label + ">")
        try:
            return f(*args, **kwargs)
        finally:
            mark(label + "<")

    setattr(owner, name, timed)


class _Hook(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path, target=None):
        if fullname not in WRAP:
            return None
        sys.meta_path.remove(self)
        try:
            spec = importlib.util.find_spec(fullname)
        finally:
            sys.meta_path.insert(0, self)
        run = spec.loader.exec_module

        def exec_module(module):
            run(module)
            for name in WRAP[fullname]:
                owner, _, attr = name.rpartition(".")
                owner = getattr(module, owner, None) if owner else module
                if hasattr(owner, attr):  # (an older tree may lack it: its phase is then 0)
                    _wrap(owner, attr, attr)

        spec.loader.exec_module = exec_module
        return spec


def main() -> int:
    sys.path.insert(0, str(ROOT))
    atexit.register(lambda: (mark("exit"), print("PHASES " + json.dumps(dict(marks)), file=sys.stderr)))
    sys.meta_path.insert(0, _Hook())
    import hydrosim.cli as cli  # the recording's writer registers its at-exit stop after the line above: it runs first

    rc = cli.main(sys.argv[1:])
    mark("main<")
    return rc


if __name__ == "__main__":
    sys.exit(main())
