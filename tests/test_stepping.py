"""hydrosim.core.stepping.prepare: the array form's one-sample checks and spool conversion in one compiled pass,
against the same checks and arithmetic done with numpy (what BatchSession's general path does); the one-world
path's box (hydrosim.core.box) holds the caller's arrays, not copies."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from tests_support import ROOT

from controllers.jit import JIT
from hydrosim.core import stepping


def _numpy_prepare(C, lo, hi, stay, x0, g, valve):
    """The first bad command of a running world (world by world, joint by joint) or -1; the converted commands."""
    running = ~stay[:, None]
    bad = running & ~(np.isfinite(C) & (C >= lo) & (C <= hi))
    first = int(np.flatnonzero(bad.ravel())[0]) if bad.any() else -1
    return first, np.where(valve, (C - x0) * g, C)


@pytest.mark.parametrize("seed", range(6))
def test_prepare_checks_and_converts_as_numpy_does(seed):
    rng = np.random.default_rng(seed)
    n_w, n_e = 17, 3
    lo = np.where(rng.random((n_w, n_e)) < 0.5, -1.0, -np.inf)
    hi = np.where(np.isfinite(lo), 1.0, np.inf)
    valve = np.isfinite(lo)  # spool columns: a range and a conversion; torque columns: neither
    x0, g = rng.normal(0, 0.01, (n_w, n_e)), rng.uniform(1e3, 1e5, (n_w, n_e))
    stay = rng.random(n_w) < 0.3
    C = rng.uniform(-0.999, 0.999, (n_w, n_e)) * np.where(valve, 1.0, 1e4)
    if seed % 2:  # bad commands: in a staying world (ignored) and in running ones (the first is reported)
        for w, e, x in ((int(np.flatnonzero(stay)[0]), 0, np.nan), (11, 2, 2.0 if valve[11, 2] else np.inf),
                        (13, 1, -np.inf), (15, 0, np.nan)):
            C[w, e] = x
    U, count = np.full((n_w, 1, n_e), -7.0), np.full(n_w, -7, dtype=np.int64)
    prepare = stepping.prepare_entry(C, lo, hi, stay, x0, g, valve, U, count)
    got = prepare(C, lo, hi, stay, x0, g, valve, U, count)
    first, expect = _numpy_prepare(C, lo, hi, stay, x0, g, valve)
    assert got == first
    if first < 0:
        np.testing.assert_array_equal(count, (~stay).astype(np.int64))
        run = ~stay
        assert U[run, 0].tobytes() == expect[run].tobytes()  # the same bits as numpy's two operations
        assert (U[stay] == -7.0).all()  # a staying world's commands are not read or written


def test_a_box_holds_the_callers_arrays_and_compiled_code_reads_what_python_wrote():
    if not JIT:
        pytest.skip("the Box is numba's StructRef (without numba the one-world path takes a plain namespace)")
    from hydrosim.core.box import box

    a, b = np.zeros(3), np.arange(4, dtype=np.int64)
    held = box((a, b))
    a[1], b[3] = 2.5, 40  # written after boxing: the box refers to these very buffers
    got = held.items  # new array objects on the same memory
    assert np.shares_memory(got[0], a) and np.shares_memory(got[1], b)
    np.testing.assert_array_equal(got[0], a)
    np.testing.assert_array_equal(got[1], b)
    got[0][2] = -1.0  # and a write through what the box gives lands in the caller's array
    assert a[2] == -1.0


_CACHED_PROBE = """
import json, numpy as np, hydrosim
from hydrosim.core import box, stepping
with hydrosim.open("elbow_hydraulic_sine", ["elbow"], overrides={"duration": 0.01}) as s:
    s.reset()
    s.step(np.zeros(1))
print(json.dumps({f.__name__: [sum(f.stats.cache_hits.values()), sum(f.stats.cache_misses.values())]
                  for f in (stepping.step_one, box._make)}))
"""


@pytest.mark.skipif(not JIT, reason="numba is off")
def test_the_one_world_step_and_its_box_load_from_numbas_cache_in_a_new_process():
    """The Box's type is module-level, so numba's on-disk cache can name it: a second process compiles neither
    the box's constructor nor the one-world step (the first may, on a cold cache)."""
    for _ in range(2):
        proc = subprocess.run([sys.executable, "-c", _CACHED_PROBE], capture_output=True, text=True, timeout=900,
                              cwd=ROOT)
        assert proc.returncode == 0, proc.stderr
    counts = json.loads(proc.stdout.splitlines()[-1])
    assert counts == {"step_one": [counts["step_one"][0], 0], "_make": [counts["_make"][0], 0]}, counts
    assert counts["step_one"][0] >= 1 and counts["_make"][0] >= 1, counts
