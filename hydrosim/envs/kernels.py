"""The task's loops over N worlds, compiled: the observation (:func:`observe`) and the info's trace signals
(:func:`gather`), each one call for every world (:class:`hydrosim.envs.task.Worlds` calls them; docs/envs.md,
"Speed"). Plain Python without numba (``HYDROSIM_NO_JIT``): the same operations, so the same numbers.

A world's command ``u`` is in its pipeline's LANE array, its torque ``applied`` and a servo_valve's chamber
pressures ``p1``, ``p2`` in PHYS (:class:`hydrosim.core.program.Program`: (joint, signal, row) arrays; what
:meth:`hydrosim.session.Session.signals` reads, by name, into a dictionary per world). :func:`gather` reads
them for every world at its row by index (:class:`hydrosim.envs.task.Worlds` keeps where each world's are), so
the vector environment's ``info`` costs no Python per world.
"""

from __future__ import annotations

import numpy as np

from controllers.jit import JIT, jit

#: a batch observation's fields per joint (BatchObservation.obs: y, y_dot, ref, ref_d, ref_dd)
Y, Y_DOT, REF, REF_D = 0, 1, 2, 3
#: the environment's observation per joint, 4 numbers from 4 j: e, e_dot, ref, ref_d (docs/envs.md)
O_E, O_E_DOT, O_REF, O_REF_D = 0, 1, 2, 3


@jit
def observe(obs, due, moved, error, last, low, high, out):  # pragma: no cover - compiled
    """For each world w that ``moved`` and each joint j ``due`` there: error[w, j] = y - ref and the held
    observation last[w, 4 j: 4 j + 4] = (y - ref, y_dot - ref_d, ref, ref_d) from obs[w, j] = (y, y_dot, ref,
    ref_d, ...); then out = last clipped to [low, high] (as numpy's clip: NaN stays NaN)."""
    n, m = error.shape
    for w in range(n):
        if moved[w]:
            for j in range(m):
                if due[w, j]:
                    e = obs[w, j, Y] - obs[w, j, REF]
                    error[w, j] = e
                    last[w, 4 * j + O_E] = e
                    last[w, 4 * j + O_E_DOT] = obs[w, j, Y_DOT] - obs[w, j, REF_D]
                    last[w, 4 * j + O_REF] = obs[w, j, REF]
                    last[w, 4 * j + O_REF_D] = obs[w, j, REF_D]
        for c in range(last.shape[1]):
            x = last[w, c]
            if x < low[c]:
                x = low[c]
            elif x > high[c]:
                x = high[c]
            out[w, c] = x


@jit
def gather(lanes, physes, rows, lj, lc, pj, pc, out):  # pragma: no cover - compiled
    """For each world w with rows[w] >= 0: out[w, c] = lanes[w][lj[w, c], lc[w, c], rows[w]] for the LANE
    columns c, then physes[w][pj[w, c], pc[w, c], rows[w]] after them."""
    m = lj.shape[1]
    for w in range(rows.shape[0]):
        k = rows[w]
        if k < 0:
            continue
        lane = lanes[w]
        phys = physes[w]
        for c in range(m):
            out[w, c] = lane[lj[w, c], lc[w, c], k]
        for c in range(pj.shape[1]):
            out[w, m + c] = phys[pj[w, c], pc[w, c], k]


def array_list(n: int) -> object:
    """A list of n (joint, signal, row) arrays :func:`gather` takes (a numba typed List when compiled), each a
    placeholder until set."""
    empty = np.zeros((1, 1, 1))
    if not JIT:
        return [empty] * n
    from numba.typed import List

    out = List()
    for _ in range(n):
        out.append(empty)
    return out
