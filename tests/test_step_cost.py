"""The compiled loop's cost cuts (docs/design.md, "The loop's cost"): what each one promises, checked."""

from __future__ import annotations

import pytest

from controllers.jit import JIT
from hydrosim.core import pipeline as pl

needs_jit = pytest.mark.skipif(not JIT, reason="the compiled pipeline (numba) is off")


@needs_jit
def test_the_loop_is_compiled_without_reference_counts():
    # numba's reference counting of arrays was ~12 % of a hydraulic elbow run (~330 atomic operations per
    # physics step, perf); the loop allocates nothing, so it is compiled without it
    assert pl.advance.targetoptions.get("_nrt") is False
    assert pl.advance.targetoptions.get("nogil") is True  # and still releases the GIL for batches
