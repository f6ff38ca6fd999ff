"""The step API's compiled boundary: k samples of one or many worlds' external joints in one compiled call.

A *world* is a :class:`hydrosim.core.simulation.Run` waiting at a sample of its external joints (the step API,
:mod:`hydrosim.session`, :mod:`hydrosim.batch_session`). :func:`hold` writes each world's commands for its due
external joints into the pipeline's ``u_ext`` slot (JOINT_STATE) and runs :func:`hydrosim.core.pipeline.advance`
to the next sample of an external joint, ``n`` times per world, without returning to Python in between; then
it writes every world's observation (the due external joints' y, y_dot, ref, ref_d, ref_dd) into arrays.
It is exactly the sequence of calls :meth:`Run.advance` makes one sample at a time (same rows, same resumes), so
the traces are bit for bit the same (tests/test_session.py, tests/test_batch.py); what it saves is Python:
numba's dispatch of the pipeline's bundles, the command dictionaries and the Observation objects of every
sample.

A world stops early (its code is not NEED_PYTHON) at the end of the run, at its ``limit`` row (the next fault
edge: Python switches faults there and goes on, :meth:`Run.settle`), or at a failure. Worlds whose runs have a
Python law besides the external joints are never given to :func:`hold` (Python must run at their samples).

Per world the compiled loop takes a tuple ``(ctl, ext, dt, bundles...)``: ``ctl`` (int64: :data:`CTL`) the
world's row limit, physics steps per row, rk4 flag; ``ext`` (int64, one row per external joint in the caller's
column order: joint index, its period in rows, its dof); ``dt`` the physics step; then the pipeline's bundles.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from controllers.jit import JIT
from hydrosim.core import pipeline as pl
from hydrosim.core.threads import jit_nogil

#: a world's control integers: the row it may run to at most (an edge or the end), physics steps per row, rk4
CTL = ("limit", "base", "rk4")
C_LIMIT, C_BASE, C_RK4 = range(len(CTL))
#: the observation of an external joint (OBS's last axis)
OBS = ("y", "y_dot", "ref", "ref_d", "ref_dd")
#: what a world's call did (OUT's columns): the pipeline's last code, the samples it commanded, the row of the last
#: command
D_CODE, D_SAMPLES, D_APPLIED = 0, 1, 2
_NEED_PYTHON = pl.NEED_PYTHON
_S_Y, _S_UEXT, _R_ROW = pl.S_Y, pl.S_UEXT, pl.R_ROW


@jit_nogil
def hold(worlds, U, START, COUNT, OBS_OUT, DUE, T, OUT, POLICY):
    """Advance each world w by ``COUNT[w]`` samples of its external joints (none when 0).

    ``U`` (worlds, m, externals): commands (N m) per sample; m == 1 holds them, else world w's s-th sample takes
    row ``START[w] + s``. ``POLICY`` of shape (worlds, externals, 1 + 5 externals) instead (when its last axis
    is longer than 1): a linear law computed at each sample, external e's command ``POLICY[w, e, 0] + sum_j
    POLICY[w, e, 1 + j] z_j`` (summed in j's order), z the observation (:data:`OBS`, external by external: y,
    y_dot, ref, ref_d, ref_dd of the first, then of the second, ...) at that sample.

    Writes per world it ran (``COUNT[w] > 0``; the others' rows are left as they are): ``OUT[w]`` = (code,
    samples commanded, row of the last command), and at the row it stopped at: ``T[w]`` its time,
    ``OBS_OUT[w, e]`` = (y, y_dot, ref, ref_d, ref_dd) of external e, ``DUE[w, e]`` whether e has a sample there
    (only then are y and y_dot new). Returns how many worlds it ran stopped with a code other than NEED_PYTHON
    (a fault edge, the end, a failure: their Runs go on in Python)."""
    held = U.shape[1] == 1
    policy = POLICY.shape[2] > 1
    stopped = 0
    for w in range(len(worlds)):
        n = COUNT[w]
        if n <= 0:
            continue
        ctl, ext, dt, mj, joints, laws, inputs, faults, circuit, records = worlds[w]
        ST = joints[1]
        result = records[4]
        limit, base, rk4 = ctl[C_LIMIT], ctl[C_BASE], ctl[C_RK4] != 0
        k = result[_R_ROW]
        code = _NEED_PYTHON
        done = 0
        applied = k
        qvel, REF = mj[3], inputs[1]
        while done < n:
            s = 0 if held else START[w] + done
            for e in range(ext.shape[0]):
                if k % ext[e, 1] == 0:
                    if policy:
                        u = POLICY[w, e, 0]
                        for f in range(ext.shape[0]):
                            i = ext[f, 0]
                            u += POLICY[w, e, 1 + 5 * f] * ST[i, _S_Y]
                            u += POLICY[w, e, 2 + 5 * f] * qvel[ext[f, 2]]
                            u += POLICY[w, e, 3 + 5 * f] * REF[i, 0, k]
                            u += POLICY[w, e, 4 + 5 * f] * REF[i, 1, k]
                            u += POLICY[w, e, 5 + 5 * f] * REF[i, 2, k]
                        ST[ext[e, 0], _S_UEXT] = u
                    else:
                        ST[ext[e, 0], _S_UEXT] = U[w, s, e]
            stop = limit if limit > k else k + 1
            applied = k
            code = pl.advance(k, stop, 1, rk4, base, dt, mj, joints, laws, inputs, faults, circuit, records)
            k = result[_R_ROW]
            done += 1
            if code != _NEED_PYTHON:
                break
        OUT[w, D_CODE] = code
        if code != _NEED_PYTHON:
            stopped += 1
        OUT[w, D_SAMPLES] = done
        OUT[w, D_APPLIED] = applied
        t_rows = inputs[0]
        row = k if k < t_rows.shape[0] else t_rows.shape[0] - 1
        T[w] = t_rows[row]
        if code == _NEED_PYTHON:
            for e in range(ext.shape[0]):
                i = ext[e, 0]
                DUE[w, e] = k % ext[e, 1] == 0
                OBS_OUT[w, e, 0] = ST[i, _S_Y]
                OBS_OUT[w, e, 1] = qvel[ext[e, 2]]
                OBS_OUT[w, e, 2] = REF[i, 0, k]
                OBS_OUT[w, e, 3] = REF[i, 1, k]
                OBS_OUT[w, e, 4] = REF[i, 2, k]
    return stopped


@jit_nogil(refcounts=False)
def prepare(C, LO, HI, STAY, X0, G, VALVE, U, COUNT):
    """One sample's commands of every world checked and converted in one compiled pass (the array form's common
    call, :meth:`hydrosim.batch_session.BatchSession.step`: no numpy call per check on small arrays).

    ``C`` (worlds, externals): the caller's commands; ``LO``, ``HI`` (worlds, externals): each command's range
    (-inf, inf for a torque); ``STAY`` (worlds,): the world stays where it is (its run ended, or the caller
    skips it: its commands are not read);
    ``X0``, ``G``, ``VALVE`` (worlds, externals): a spool command's conversion ``(c - x0) * g`` where VALVE
    (the two IEEE operations numpy does, so the same bits; VALVE all False for torques). Writes ``U`` (worlds,
    1, externals) the commands :func:`hold` takes and ``COUNT`` (worlds,) 1 for a world that runs, 0 for one
    that ended. Returns -1, or ``w * externals + e`` of the first bad command of a running world (not finite,
    or outside [LO, HI]; world by world, joint by joint): then nothing may be stepped."""
    n_w, n_e = C.shape
    for w in range(n_w):
        if STAY[w]:
            COUNT[w] = 0
            continue
        COUNT[w] = 1
        for e in range(n_e):
            c = C[w, e]
            if not (c - c == 0.0 and LO[w, e] <= c <= HI[w, e]):  # not finite (nan, inf) or out of range
                return w * n_e + e
            U[w, 0, e] = (c - X0[w, e]) * G[w, e] if VALVE[w, e] else c
    return -1


#: the POLICY argument of :func:`hold` when the commands come from U
NO_POLICY = np.zeros((1, 1, 1))


def world_list(items: list) -> object:
    """The container :func:`hold` takes for these world tuples (a numba typed List when compiled)."""
    if not JIT:
        return list(items)
    from numba.typed import List

    out = List()
    for item in items:
        out.append(item)
    return out


_ENTRIES: dict = {}


def _typed(fn, args):
    """``fn``'s compiled code for arguments of exactly the types of ``args``, callable without numba's dispatch;
    ``fn`` itself without numba."""
    if not JIT:
        return fn
    sig = (fn.py_func, *(fn.typeof_pyval(a) for a in args))
    found = _ENTRIES.get(sig)
    if found is None:
        found = _ENTRIES[sig] = fn.compile(sig[1:])
    return found


def entry(worlds, U, START, COUNT, OBS_OUT, DUE, T, OUT, POLICY):
    """:func:`hold`'s compiled code for arguments of exactly these types, callable without numba's dispatch
    (which types all nine arguments per call: a typed List's type is long, ~2-5 us a call here,
    docs/performance.md "The step boundary"); :func:`hold` itself without numba. The caller passes arguments of
    these types every call (its own buffers and world list: a different type would be read as this one)."""
    return _typed(hold, (worlds, U, START, COUNT, OBS_OUT, DUE, T, OUT, POLICY))


#: :func:`step_one`'s flat record of its sample (its ``IO`` array): the pipeline's code, the row of the command,
#: the time at the row it stopped at; then per external joint e, from ``IO_JOINT + IO_PER_JOINT * e``: whether e
#: is due there (1.0 or 0.0), then its observation (:data:`OBS`)
IO_CODE, IO_APPLIED, IO_T, IO_JOINT = 0, 1, 2, 3
IO_PER_JOINT = 1 + len(OBS)
#: :func:`step_one`'s code for a command it refused (not finite or out of range): nothing was changed
BAD_COMMAND = -1


@jit_nogil
def step_one(box, C):
    """One sample of one world (the one-world step path, :meth:`hydrosim.session.Session.step` of an array):
    check ``C`` (externals,), the caller's commands, as :func:`prepare` checks one world's (finite, within
    [LO, HI]), convert them (``(c - x0) * g`` where VALVE), run :func:`hold` one sample and copy what it wrote into
    the flat ``IO`` (float64: :data:`IO_CODE` ...), which Python reads with one ``tolist()``.

    ``box.items`` (a :class:`hydrosim.core.box.Box`: one argument to unbox per call, the cheapest numba has):
    :func:`hold`'s nine arguments of this one world, then LO, HI, X0, G, VALVE (externals,) and IO. Returns
    :data:`BAD_COMMAND` (nothing written, nothing run) or the pipeline's code (:func:`hold`'s ``OUT[0, D_CODE]``)."""
    a = box.items
    U, OBS_OUT, DUE, T, OUT = a[1], a[4], a[5], a[6], a[7]
    LO, HI, X0, G, VALVE, IO = a[9], a[10], a[11], a[12], a[13], a[14]
    n_e = C.shape[0]
    for e in range(n_e):
        c = C[e]
        if not (c - c == 0.0 and LO[e] <= c <= HI[e]):  # not finite (nan, inf) or out of range
            return BAD_COMMAND
    for e in range(n_e):
        c = C[e]
        U[0, 0, e] = (c - X0[e]) * G[e] if VALVE[e] else c
    hold(a[0], U, a[2], a[3], OBS_OUT, DUE, T, OUT, a[8])
    code = OUT[0, D_CODE]
    IO[IO_CODE] = code
    IO[IO_APPLIED] = OUT[0, D_APPLIED]
    IO[IO_T] = T[0]
    for e in range(n_e):
        j = IO_JOINT + IO_PER_JOINT * e
        IO[j] = 1.0 if DUE[0, e] else 0.0
        for f in range(OBS_OUT.shape[2]):
            IO[j + 1 + f] = OBS_OUT[0, e, f]
    return code


def one_world(args: tuple, lo, hi, x0, g, valve) -> tuple:
    """(the compiled code of :func:`step_one` for these arguments, its box, its IO array): call ``fn(box, C)``
    with ``C`` a C-contiguous float64 array of (externals,). ``args``: :func:`hold`'s nine arguments of one world
    (the caller's arrays: writing into them between calls is what the call reads); ``lo``, ``hi``: the commands'
    ranges; ``x0``, ``g``, ``valve``: the spool conversion (0, 1, False: none). Without numba: a plain function
    of the same box."""
    n_e = args[1].shape[2]
    io = np.zeros(IO_JOINT + IO_PER_JOINT * n_e)
    floats = [np.ascontiguousarray(v, dtype=np.float64) for v in (lo, hi, x0, g)]
    items = (*args, *floats, np.ascontiguousarray(valve, dtype=np.bool_), io)
    if not JIT:
        return step_one, SimpleNamespace(items=items), io
    from hydrosim.core.box import box

    b = box(items)
    return _typed(step_one, (b, np.zeros(n_e))), b, io


def prepare_entry(C, LO, HI, STAY, X0, G, VALVE, U, COUNT):
    """:func:`prepare`'s compiled code for arguments of exactly these types (as :func:`entry`)."""
    return _typed(prepare, (C, LO, HI, STAY, X0, G, VALVE, U, COUNT))


def buffers(n_worlds: int, n_external: int) -> tuple[np.ndarray, ...]:
    """The output arrays of :func:`hold` for ``n_worlds`` worlds: OBS_OUT, DUE, T, OUT."""
    return (np.zeros((n_worlds, n_external, len(OBS))), np.zeros((n_worlds, n_external), dtype=np.bool_),
            np.zeros(n_worlds), np.zeros((n_worlds, 3), dtype=np.int64))
