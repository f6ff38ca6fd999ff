"""Compile (or load) the sample pipeline before a command simulates, and say so when it compiles.

The first run after an install, or after an edit of a compiled source, compiles the pipeline with numba: tens
of seconds on one core, once (the result is cached: :mod:`controllers.jit`). A command that simulates calls
:func:`prepare` after its input is validated and before its first run, so that a compile is announced on one
line and is not counted as simulation time. ``python -m hydrosim.precompile`` does it on its own (``make setup``
runs it, so that ``make demo`` starts warm).
"""

from __future__ import annotations

import json
import sys
import time

#: the compiled units a run needs (controllers.jit's cache directories)
UNITS = ("hydrosim.core.hydraulics.kernel", "hydrosim.core.pipeline")
_RECORD = "last-compile.json"
_done = False


def _last_compile_s() -> float | None:
    from controllers.jit import cache_root

    try:
        return float(json.loads((cache_root() / _RECORD).read_text())["seconds"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _record(seconds: float) -> None:
    from controllers.jit import cache_root

    try:
        (cache_root() / _RECORD).write_text(json.dumps({"seconds": round(seconds, 1)}) + "\n")
    except OSError:
        pass


def prepare(say=None) -> float:
    """Load the compiled pipeline, compiling it first where no cache entry is fresh; the seconds compiling took.

    ``say(line)`` (default: a line on stderr) is told before a compile starts and when it ends. Returns 0.0 when
    everything came from the cache, numba is off (``HYDROSIM_NO_JIT``), or this process prepared already.
    """
    global _done
    from controllers.jit import JIT, is_cached

    if _done or not JIT:
        _done = True
        return 0.0
    if say is None:
        def say(line):
            print(line, file=sys.stderr, flush=True)
    cold = [u for u in UNITS if not is_cached(u)]
    if cold:
        last = _last_compile_s()
        guess = f"~{last:.0f} s last time here" if last else "~20-60 s, more on a busy machine"
        say(f"compiling the pipeline, once: {guess} (later runs load it from the cache)")
    t0 = time.perf_counter()
    import hydrosim.warmup  # noqa: F401 - importing it compiles or loads the pipeline and runs a few samples

    seconds = time.perf_counter() - t0
    _done = True
    if cold:
        _record(seconds)
        say(f"compiled in {seconds:.0f} s")
        return seconds
    return 0.0


if __name__ == "__main__":  # pragma: no cover - python -m hydrosim.precompile
    prepare()
