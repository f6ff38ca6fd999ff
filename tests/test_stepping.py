"""hydrosim.core.stepping.prepare: the array form's one-sample checks and spool conversion in one compiled pass,
against the same checks and arithmetic done with numpy (what BatchSession's general path does)."""

from __future__ import annotations

import numpy as np
import pytest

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
