"""The laws' kernels: compiled (numba) and plain Python give the same numbers."""

from __future__ import annotations

import numpy as np
import pytest

from controllers import kernels

pytestmark = pytest.mark.skipif(not kernels.JIT, reason="numba is not installed")


def _run(fns, law, p, nx, nsig, steps=400):
    """Drive a law with a deterministic pseudo-plant; return the torques and the signal rows."""
    x = np.zeros(nx)
    sig = np.zeros(nsig)
    rng = np.random.default_rng(3)
    y, v = 0.0, 0.0
    out = []
    for k in range(steps):
        t = k * 1e-3
        xd, xdd, xddd = np.sin(t), np.cos(t), -np.sin(t)
        if law == "pid":
            u = fns(p, x, sig, y, xd, xdd, v)
        elif law == "full":
            u = fns(p, sig, y, xd, xdd, xddd, v)
        elif law == "spo":
            u = fns(p, x, sig, y, 0.3 * k, 1.0)
        else:
            u = fns(p, x, sig, y, xd, xdd, xddd, v)
        v += 1e-3 * (np.tanh(u / 100.0) + rng.normal(0, 0.1))
        y += 1e-3 * v
        out.append((u, *sig))
    return np.array(out)


@pytest.mark.parametrize("law, fn, p, nx, nsig", [
    ("pid", kernels.pid_law, kernels.array((40.0, 10.0, 5.0, 0.01, 30.0, 0.0, 1e-3)), 4, 4),
    ("pid", kernels.pid_law, kernels.array((40.0, 10.0, 5.0, 0.0, None, 1.0, 1e-3)), 4, 4),
    ("full", kernels.full_state_law, kernels.array((1.0, 0.5, 8.0, 0.5, 16.0, 550.0, 0.0)), 0, 4),
    ("observer", kernels.observer_law, kernels.array((1.0, 0.0, 15.0, 0.5, 30.0, 60.0, 1.0, 90.0, 2700.0,
                                                      np.sqrt(10.0), 1.0, 2700.0 + 30 * 90, 2700.0 + 30 * 90 - 8100,
                                                      1e-3, 0.0, 0.0)), 3, 14),
    # the printed forms (docs/paper.md): Eq. 11 without + psi_hat, Eq. 24 linear in x1_err
    ("observer", kernels.observer_law, kernels.array((1.0, 0.0, 15.0, 0.5, 30.0, 60.0, 1.0, 90.0, 2700.0,
                                                      np.sqrt(10.0), 1.0, 2700.0 + 30 * 90, 2700.0 + 30 * 90 - 8100,
                                                      1e-3, 1.0, 1.0)), 3, 14),
    ("spo", kernels.spo_observe, kernels.array((2.0, 0.3, 90.0, 2700.0, np.sqrt(10.0), 0.5, 1e-3, 0.0)), 3, 8),
    ("spo", kernels.spo_observe, kernels.array((2.0, 0.3, 90.0, 2700.0, np.sqrt(10.0), 0.5, 1e-3, 1.0)), 3, 8),
])
def test_compiled_and_plain_kernels_agree_bitwise(law, fn, p, nx, nsig):
    compiled = _run(fn, law, p, nx, nsig)
    plain = _run(fn.py_func, law, p, nx, nsig)
    np.testing.assert_array_equal(compiled, plain)
    assert np.all(np.isfinite(compiled))
