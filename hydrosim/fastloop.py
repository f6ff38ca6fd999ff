"""The fast path of the control loop: one compiled call per sample for every joint of a run.

When every joint runs a bundled law (:class:`controllers.base.KernelController`: hold, pid, smc, pdsmc,
smcspo, pdsmcspo, spo) on an ideal actuator (``torque``, or ``servo_motor`` without a current loop),
without an attached observer, and numba is installed, :class:`hydrosim.simulation.Simulation` replaces its
per-joint Python sample function by :func:`sample_all`. It runs inside the same control callback at the
same instants and calls the same law functions of :mod:`controllers.kernels` (one implementation of each
law), so the trace is the same as the plain path's; a test compares them. What it saves is Python's
per-joint, per-signal overhead (the measurement, the law call, the trace row, the actuator command and the
body poses are written from compiled code into preallocated arrays).
"""

from __future__ import annotations

import math

from controllers import kernels
from controllers.kernels import jit, law_update


def _sample_all(k, tk, qpos, qvel, ctrl, ispec, fspec, refs, noise, P, X, SIG, lanes, held,
                xpos, xquat, body_pos, body_quat, qfrc_actuator, qacc, phys, record_prev):
    """Sample k at time tk for every joint: measure, update the due laws, command the actuators, log.

    ispec[i] = (law, qpos address, dof, every, ctrl index, number of signals); fspec[i] = (quantization
    step, torque limit or inf); refs[i] = (x_d, x_d', x_d'') per row; noise[i, sample]; P, X, SIG: the
    laws' parameter/state/signal rows; lanes[i, k] = (q, qd, y, u, signals...). Returns 0, or 1 + the
    index of a joint whose law returned a non-finite torque. With ``record_prev`` (one physics step per
    row), ``phys[k - 1]`` gets the previous step's applied torque and acceleration of every joint: at the
    control callback of a step MuJoCo still holds the previous step's qfrc_actuator and qacc.
    """
    nj = ispec.shape[0]
    if record_prev and k > 0:
        for i in range(nj):
            phys[k - 1, 0, i] = qfrc_actuator[ispec[i, 2]]
            phys[k - 1, 1, i] = qacc[ispec[i, 2]]
    for i in range(nj):
        law, qa, dof, every, cid, nsig = ispec[i, 0], ispec[i, 1], ispec[i, 2], ispec[i, 3], ispec[i, 4], ispec[i, 5]
        q = qpos[qa]
        qd = qvel[dof]
        lanes[i, k, 0] = q
        lanes[i, k, 1] = qd
        if k % every != 0:
            for c in range(2, 4 + nsig):
                lanes[i, k, c] = lanes[i, k - 1, c]
            continue
        y = q + noise[i, k // every]
        quant = fspec[i, 0]
        if quant > 0:
            y = quant * round(y / quant)
        u = law_update(law, P[i], X[i], SIG[i], y, refs[i, 0, k], refs[i, 1, k], refs[i, 2, k], qd)
        if not math.isfinite(u):
            return i + 1
        held[i] = u
        lanes[i, k, 2] = y
        lanes[i, k, 3] = u
        for c in range(nsig):
            lanes[i, k, 4 + c] = SIG[i, c]
        lim = fspec[i, 1]
        ctrl[cid] = -lim if u < -lim else (lim if u > lim else u)
    for b in range(body_pos.shape[1]):
        for c in range(3):
            body_pos[k, b, c] = xpos[b + 1, c]
        for c in range(4):
            body_quat[k, b, c] = xquat[b + 1, c]
    return 0


sample_all = jit(_sample_all)
AVAILABLE = kernels.JIT
