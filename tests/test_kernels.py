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


_OBSERVER = dict(J=1.0, B=0.0, kp=15.0, kd=0.5, c=30.0, K_over_kd=60.0, eps_c=1.0, k1=90.0, k2=2700.0,
                 alpha3=np.sqrt(10.0), eps0=1.0, g_out=2700.0 + 30 * 90, g_in=2700.0 + 30 * 90 - 8100, dt=1e-3)
_SPO = dict(J=2.0, B=0.3, k1=90.0, k2=2700.0, alpha3=np.sqrt(10.0), eps0=0.5, dt=1e-3)


def _case(law, fn, params, state, signals, **values):
    """A kernel's case, its vectors packed by name from the law's own layouts (a layout change cannot slip by)."""
    return law, fn, params.pack(values), len(state), len(signals)


@pytest.mark.parametrize("law, fn, p, nx, nsig", [
    _case("pid", kernels.pid_law, kernels.PID_PARAMS, kernels.PID_STATE, kernels.PID_SIGNALS,
          kp=40.0, ki=10.0, kd=5.0, tf=0.01, u_max=30.0, velocity_feedback=0.0, dt=1e-3),
    _case("pid", kernels.pid_law, kernels.PID_PARAMS, kernels.PID_STATE, kernels.PID_SIGNALS,
          kp=40.0, ki=10.0, kd=5.0, tf=0.0, u_max=None, velocity_feedback=1.0, dt=1e-3),
    _case("full", kernels.full_state_law, kernels.FULL_STATE_PARAMS, kernels.EMPTY, kernels.FULL_STATE_SIGNALS,
          J=1.0, B=0.5, kp=8.0, kd=0.5, c=16.0, K_over_kd=550.0, eps_c=0.0),
    _case("observer", kernels.observer_law, kernels.OBSERVER_PARAMS, kernels.SPO_STATE, kernels.OBSERVER_SIGNALS,
          **_OBSERVER, printed_eq11=0.0, printed_eq24=0.0),
    # the printed forms (docs/paper.md): Eq. 11 without + psi_hat, Eq. 24 linear in x1_err
    _case("observer", kernels.observer_law, kernels.OBSERVER_PARAMS, kernels.SPO_STATE, kernels.OBSERVER_SIGNALS,
          **_OBSERVER, printed_eq11=1.0, printed_eq24=1.0),
    _case("spo", kernels.spo_observe, kernels.SPO_PARAMS, kernels.SPO_STATE, kernels.SPO_SIGNALS,
          **_SPO, printed_eq11=0.0),
    _case("spo", kernels.spo_observe, kernels.SPO_PARAMS, kernels.SPO_STATE, kernels.SPO_SIGNALS,
          **_SPO, printed_eq11=1.0),
])
def test_compiled_and_plain_kernels_agree_bitwise(law, fn, p, nx, nsig):
    compiled = _run(fn, law, p, nx, nsig)
    plain = _run(fn.py_func, law, p, nx, nsig)
    np.testing.assert_array_equal(compiled, plain)
    assert np.all(np.isfinite(compiled))
