"""Tests of hydrosim.warmup: the sweep's forkserver loads the compiled kernels once, for every worker."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from controllers.jit import JIT
from hydrosim.studies.sweep import process_pool

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.skipif(not JIT, reason="numba is not installed")


def _loaded_signatures() -> int:
    """How many compiled versions of the sample pipeline's loop this process holds."""
    from hydrosim.core import pipeline

    return len(pipeline.advance.signatures)


@pytest.mark.slow  # seconds of a real process or many runs: make test, not make check
def test_importing_warmup_loads_the_pipeline():
    code = ("from hydrosim.core import pipeline; n0 = len(pipeline.advance.signatures); import hydrosim.warmup; "
            "print(n0, len(pipeline.advance.signatures), hydrosim.warmup.warm())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.split() == ["0", "1", "True"]


def test_pool_workers_start_with_the_kernel_loaded():
    # a worker's first task runs before any case: what it sees loaded came from the forkserver
    with process_pool(2) as ex:
        assert [f.result() for f in [ex.submit(_loaded_signatures) for _ in range(2)]] == [1, 1]
