"""The sample pipeline: one compiled loop that runs every row of a simulation, whatever its components.

The loop composes the components' declarations and dispatches by code; it holds no component's physics:
sensors (noise, quantization, then the measurement-stage faults of :mod:`hydrosim.core.components`), the laws
(:func:`controllers.kernels.law_update`), an attached observer, the command-stage faults (the torque limit),
the actuators (each kind's compiled functions, :mod:`hydrosim.core.actuators`), disturbances, the physics step
itself (MuJoCo's C functions ``mj_step1``/``mj_step2``, called through ctypes) and the trace rows. On a power
unit (``[hydraulics]``) the coupled actuators (the valves) and the circuit are stepped together by the public
hydraulic coupling (:mod:`hydrosim.core.hydraulics.coupling`). It is compiled by numba when it is there
(:mod:`controllers.jit`); with ``HYDROSIM_NO_JIT=1`` the same functions run as Python.

How a row works (dm_control's explicit control step; the row of sample k holds the state at t_k):

1. ``mj_step1`` computes the position- and velocity-dependent quantities at x(t_k) (body poses, the
   tendons' lengths, velocities and Jacobian).
2. :func:`begin_row`: q, qd and the body poses are logged; each joint whose controller is due measures
   (noise, quantization, measurement faults, in that order); a joint not due holds its last sample's values.
   If a due joint's law is Python code (a user's controller object, or a command from outside), the loop
   returns to its caller, which computes the command and resumes the row.
3. :func:`sample_laws`: the compiled laws run, the command faults act, the observer is told the command, each
   actuator's ``command`` takes it. Then every physics step of the row: each actuator's ``step`` (on a power
   unit the coupling's :func:`~hydrosim.core.hydraulics.coupling.circuit_step` for the coupled ones), the
   disturbance held over the step, ``mj_step2`` (or ``mj_step`` for RK4), after the row's first step its
   ``applied`` torque, ``qdd`` and each actuator's ``record``, and each actuator's ``after``.
4. MuJoCo's instability warnings stop the run (status "diverged").

The caller (:class:`hydrosim.core.simulation.Simulation`) builds the arrays, switches edge faults at their
window edges between rows (rare events, in Python), and calls :func:`advance` over segments of rows. Every
vector is laid out by a :class:`~controllers.layout.Layout`: the joint's own ones below (``JOINT_SPEC``,
``JOINT_STATE``, ``PHYS_BASE``), each actuator kind's params, state and signals, the faults' (``FAULT_SPEC``,
``FAULT_STATE``), the valve's, the circuit's and the coupling's.
"""

from __future__ import annotations

import ctypes
import math
from collections import namedtuple

import mujoco

import hydrosim.core.components  # noqa: F401 - every family registers its kinds (the table is read below)
from controllers import kernels
from controllers.jit import JIT, jitable
from controllers.kernels import law_update, spo_observe
from controllers.layout import Layout
from hydrosim.core.actuators import base as actuator_base
from hydrosim.core.components import fault_kinds
from hydrosim.core.components.dispatch import chain
from hydrosim.core.delay import MAX_COMPUTATION_DELAY
from hydrosim.core.hydraulics import circuit as hc
from hydrosim.core.hydraulics.coupling import circuit_step, record_circuit
from hydrosim.core.rows import LANE_BASE, PHYS_BASE, REF_ROWS
from hydrosim.core.threads import jit_nogil
from hydrosim.core.timer import mujoco_library

# -- MuJoCo's C functions ---------------------------------------------------------------------------


def _mujoco_functions():
    """mj_step1, mj_step2, mj_step of the MuJoCo library the bindings use (the same process-wide copy).

    Compiled: external symbols of that library (so the compiled loop is cached like any other code);
    as Python: ctypes functions. Both take the addresses of an mjModel and an mjData as integers."""
    path = mujoco_library()
    names = ("mj_step1", "mj_step2", "mj_step")
    if JIT:
        import llvmlite.binding
        from numba import types

        llvmlite.binding.load_library_permanently(path)
        return tuple(types.ExternalFunction(n, types.void(types.intp, types.intp)) for n in names)
    lib = ctypes.CDLL(path)
    out = []
    for name in names:
        fn = getattr(lib, name)
        fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
        fn.restype = None
        out.append(fn)
    return tuple(out)


mj_step1, mj_step2, mj_step = _mujoco_functions()

# -- layouts ------------------------------------------------------------------------------------------
LAW_PYTHON = -1  # the law is Python code: the loop returns to its caller at the joint's samples

#: per joint, fixed for the run (ids are stored as floats); ``actuator``: its kind's code, ``coupled``: 1 where
#: the kind is stepped by the hydraulic coupling on a power unit; the actuator's own parameters are its kind's
#: row of ``AP`` (hydrosim.core.actuators)
JOINT_SPEC = Layout("joint.spec", (
    "law", "qadr", "dof", "every", "observer", "actuator", "coupled", "quantization", "noise", "varying_disturbance",
    "n_signals", "n_observer", "lane_observer", "lane_faults", "n_faults", "first_fault", "width", "n_phys", "delay"))
(J_LAW, J_QADR, J_DOF, J_EVERY, J_OBS, J_ACT, J_COUPLED, J_QUANT, J_NOISE, J_VARY, J_NSIG, J_NOBS, J_LOBS, J_LFAULT,
 J_NFAULT, J_FAULT0, J_WIDTH, J_NPHYS, J_DELAY) = JOINT_SPEC.indices

#: per joint, changing during the run; ``pending_<n>``: the ring of the commands waiting out the joint's
#: computational delay of d <= MAX_COMPUTATION_DELAY samples (hydrosim.core.delay): slot
#: ``pending_<pending_write>`` holds the oldest (computed d samples ago), applied at this sample, and takes this
#: sample's command; the ring starts at 0 N m. The actuator's own state is its kind's row of ``AS``.
JOINT_STATE = Layout("joint.state", (
    "y", "u_ext", "held", "pending_write", *(f"pending_{n}" for n in range(MAX_COMPUTATION_DELAY))))
S_Y, S_UEXT, S_HELD, S_PENDING_WRITE = (JOINT_STATE.index(n) for n in ("y", "u_ext", "held", "pending_write"))
S_PENDING = JOINT_STATE.index("pending_0")

#: the pipeline's own signals of the physics row (``PHYS[i]``), then the actuator's (its kind's ``signals``)
PH_APPLIED, PH_QDD = PHYS_BASE.indices
N_PHYS_BASE = len(PHYS_BASE)

# actuators: the kinds' compiled functions, dispatched by code (hydrosim.core.actuators.base); then closed
ACTUATOR_KINDS = actuator_base.kinds()
for _kind in ACTUATOR_KINDS:
    if _kind.prepare is not None:
        _kind.prepare()
actuator_command = chain([(k.code, k.command) for k in ACTUATOR_KINDS], 5, default=None)
actuator_step = chain([(k.code, k.step) for k in ACTUATOR_KINDS], 10, default=None)
actuator_after = chain([(k.code, k.after) for k in ACTUATOR_KINDS], 3, default=None)
actuator_record = chain([(k.code, k.record) for k in ACTUATOR_KINDS], 6, default=None)
actuator_base.freeze("the compiled pipeline composed its dispatch from it")

# faults: the one table of kinds (hydrosim.core.components.fault_kinds); the per-sample ones are dispatched by
# code by dispatch functions generated here from their declarations, after which the table is closed
FAULT_SPEC, FAULT_STATE = fault_kinds.FAULT_SPEC, fault_kinds.FAULT_STATE
F_CODE, F_STAGE, F_START, F_END, F_LOG = (FAULT_SPEC.index(n) for n in ("code", "stage", "start", "end", "log_value"))
F_RING = FAULT_SPEC.index("ring")
STAGE_MEASUREMENT, STAGE_COMMAND = fault_kinds.STAGE_MEASUREMENT, fault_kinds.STAGE_COMMAND
measurement_fault = chain([(k.code, k.per_sample) for k in fault_kinds.kinds(stage="measurement")], 6, default=1)
command_fault = chain([(k.code, k.per_sample) for k in fault_kinds.kinds(stage="command")], 4, default=1)
fault_kinds.freeze("the compiled pipeline composed its dispatchers from it")

#: the arrays advance() works on, in named bundles (numba takes tuples of arrays): MuJoCo's (the model's and the
#: data's addresses, then the data's arrays the loop reads and writes), the joints' (JOINT_SPEC and JOINT_STATE
#: rows, the actuators' params and state rows, the valve-cylinders' storage), the laws' and observers' vectors,
#: the inputs (row times, references, sensor noise, disturbances), the faults', the circuit's and the records
MuJoCo = namedtuple("MuJoCo", ("model", "data", "qpos", "qvel", "ctrl", "qfrc_applied", "qfrc_actuator", "qacc",
                               "xpos", "xquat", "ten_length", "ten_velocity", "ten_J", "warning_number"))
Joints = namedtuple("Joints", ("spec", "state", "actuator_params", "actuator_state", "store", "consts"))
Laws = namedtuple("Laws", ("params", "state", "signals", "observer_params", "observer_state", "observer_signals"))
Inputs = namedtuple("Inputs", ("t", "reference", "noise", "disturbance"))
Faults = namedtuple("Faults", ("spec", "state", "ring", "draws"))
Circuit = namedtuple("Circuit", ("state", "consts", "work", "scratch", "record"))
Records = namedtuple("Records", ("lanes", "phys", "body_pos", "body_quat", "result"))

#: the rows of a joint's reference (``REF[i]``): x, x', x''
REF_X, REF_XD, REF_XDD = REF_ROWS.indices
#: a joint's own lanes of the trace (``LANE[i]``), then its law's signals, its observer's, its faults'
L_Q, L_QD, L_Y, L_U = LANE_BASE.indices
N_LANE_BASE = len(LANE_BASE)
#: what advance() writes into ``records.result``
RESULT = Layout("result", ("code", "row", "joint"))
R_CODE, R_ROW, R_JOINT = RESULT.indices
# the codes advance() returns
DONE, NEED_PYTHON, NON_FINITE, DIVERGED, VALVE_DIVERGED, CIRCUIT_DIVERGED = 0, 1, 2, 3, 4, 5

UNSTABLE_WARNINGS = tuple(int(w) for w in (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                                           mujoco.mjtWarning.mjWARN_BADCTRL, mujoco.mjtWarning.mjWARN_BADQACC))
_W0, _W1, _W2, _W3 = UNSTABLE_WARNINGS


# -- the pieces -------------------------------------------------------------------------------------
@jitable
def sensor_faults(t, y, first, n, FS, FST, RING, DRAW):
    """The measurement after the joint's measurement-stage faults (in the file's order), at a sample at time t."""
    for f in range(first, first + n):
        if FS[f, F_STAGE] != STAGE_MEASUREMENT:
            continue
        on = FS[f, F_START] <= t < FS[f, F_END]
        y = measurement_fault(FS[f, F_CODE], on, y, FS[f], FST[f], RING, DRAW[f])
    return y


@jitable
def torque_limits(t, u, first, n, FS, FST):
    """The command after the joint's command-stage faults (the torque limit), in the file's order."""
    for f in range(first, first + n):
        if FS[f, F_STAGE] != STAGE_COMMAND:
            continue
        on = FS[f, F_START] <= t < FS[f, F_END]
        u = command_fault(FS[f, F_CODE], on, u, FS[f], FST[f])
    return u


@jitable(inline=True)
def record_phys(i, k, JS, AP, AS, PHYS, qfrc_actuator, qacc):
    """applied, qdd and the actuator's signals of joint i in the first physics step of row k."""
    dof = int(JS[i, J_DOF])
    PHYS[i, PH_APPLIED, k] = qfrc_actuator[dof]
    PHYS[i, PH_QDD, k] = qacc[dof]
    if JS[i, J_NPHYS] > N_PHYS_BASE:
        actuator_record(JS[i, J_ACT], i, AP, AS, PHYS, k, N_PHYS_BASE)


@jitable(inline=True)
def begin_row(k, t, JS, ST, NOISE, FS, FST, RING, DRAW, LANE, BPOS, BQUAT, qpos, qvel, xpos, xquat):
    """Log q, qd and the body poses of row k; measure the due joints. True if a due joint's law is Python."""
    need = False
    for i in range(JS.shape[0]):
        q = qpos[int(JS[i, J_QADR])]
        qd = qvel[int(JS[i, J_DOF])]
        LANE[i, L_Q, k] = q
        LANE[i, L_QD, k] = qd
        every = int(JS[i, J_EVERY])
        if k % every != 0:
            for c in range(L_Y, int(JS[i, J_WIDTH])):
                LANE[i, c, k] = LANE[i, c, k - 1]
            continue
        y = q
        if JS[i, J_NOISE] != 0.0:
            y += NOISE[i, k // every]
        quant = JS[i, J_QUANT]
        if quant > 0.0:
            y = quant * round(y / quant)
        nf = int(JS[i, J_NFAULT])
        if nf > 0:
            y = sensor_faults(t, y, int(JS[i, J_FAULT0]), nf, FS, FST, RING, DRAW)
        ST[i, S_Y] = y
        if JS[i, J_LAW] == LAW_PYTHON:
            need = True
    for b in range(BPOS.shape[1]):
        for c in range(3):
            BPOS[k, b, c] = xpos[b + 1, c]
        for c in range(4):
            BQUAT[k, b, c] = xquat[b + 1, c]
    return need


@jitable(inline=True)
def sample_laws(k, t, JS, ST, AP, AS, P, X, SIG, PO, XO, SIGO, REF, FS, FST, LANE, qvel, ctrl):
    """The due joints' laws, observers, fault values and commands at row k; -1, or the joint with a
    non-finite command."""
    for i in range(JS.shape[0]):
        if k % int(JS[i, J_EVERY]) != 0:
            continue
        y = ST[i, S_Y]
        law = int(JS[i, J_LAW])
        nsig = int(JS[i, J_NSIG])
        if law == LAW_PYTHON:
            u = ST[i, S_UEXT]  # the caller wrote the command and the law's signals
        else:
            u = law_update(law, P[i], X[i], SIG[i], y, REF[i, REF_X, k], REF[i, REF_XD, k], REF[i, REF_XDD, k],
                           qvel[int(JS[i, J_DOF])])
            for c in range(nsig):
                LANE[i, N_LANE_BASE + c, k] = SIG[i, c]
        LANE[i, L_U, k] = u
        if not math.isfinite(u):
            return i
        nf = int(JS[i, J_NFAULT])
        first = int(JS[i, J_FAULT0])
        ua = torque_limits(t, u, first, nf, FS, FST) if nf > 0 else u
        delay = int(JS[i, J_DELAY])
        if delay != 0:  # a computational delay of d samples: this sample applies the command of sample k - d
            w = int(ST[i, S_PENDING_WRITE])
            late = ST[i, S_PENDING + w]
            ST[i, S_PENDING + w] = ua
            ST[i, S_PENDING_WRITE] = float((w + 1) % delay)
            ua = late
        ST[i, S_HELD] = ua
        LANE[i, L_Y, k] = y
        if JS[i, J_OBS] != 0.0:
            spo_observe(PO[i], XO[i], SIGO[i], y, u, 1.0)
            base = int(JS[i, J_LOBS])
            for c in range(int(JS[i, J_NOBS])):
                LANE[i, base + c, k] = SIGO[i, c]
        if nf > 0:
            base = int(JS[i, J_LFAULT])
            active = 0.0
            for f in range(nf):
                if FS[first + f, F_START] <= t < FS[first + f, F_END]:
                    LANE[i, base + f, k] = FS[first + f, F_LOG]
                    active += 1.0
                else:
                    LANE[i, base + f, k] = 0.0
            LANE[i, base + nf, k] = active
        actuator_command(JS[i, J_ACT], i, AP, AS, ua, ctrl)
    return -1


@jit_nogil(refcounts=False)  # releases the GIL (a batch runs worlds in threads); no refcounts (threads.jit_nogil)
def advance(k, k_end, resume, rk4, base, dt, mj, joints, laws, inputs, faults, circuit, records):
    """Run rows k .. k_end - 1; ``resume`` continues row k after the caller supplied its Python laws.

    ``rk4``: MuJoCo's RK4 integrator (``mj_step`` after ``mj_step1``); ``base``: physics steps per row;
    ``dt``: the physics step, s; the arrays come in the named bundles :class:`MuJoCo`, :class:`Joints`,
    :class:`Laws`, :class:`Inputs`, :class:`Faults`, :class:`Circuit`, :class:`Records`. Writes (code, row,
    joint) into ``records.result`` (:data:`RESULT`) and returns the code: DONE (row = k_end), NEED_PYTHON (row
    k measured: the caller computes the Python laws' commands into JOINT_STATE ``u_ext`` and resumes),
    NON_FINITE (a law's command), DIVERGED (a MuJoCo instability warning after row k), VALVE_DIVERGED (an
    actuator's step), CIRCUIT_DIVERGED.
    """
    m_ptr, d_ptr, qpos, qvel, ctrl, qfrc_applied, qfrc_actuator, qacc, xpos, xquat = mj[:10]
    ten_length, ten_velocity, ten_J, warning_number = mj[10:]
    JS, ST, AP, AS, VS, VC = joints
    P, X, SIG, PO, XO, SIGO = laws
    t_rows, REF, NOISE, DIST = inputs
    FS, FST, RING, DRAW = faults
    CS, CC, CW, CWORK, CREC = circuit
    LANE, PHYS, BPOS, BQUAT, result = records
    nj = JS.shape[0]
    circ = CC[hc.K_ON] != 0.0
    while k < k_end:
        t = t_rows[k]
        if resume == 0:
            mj_step1(m_ptr, d_ptr)
            if begin_row(k, t, JS, ST, NOISE, FS, FST, RING, DRAW, LANE, BPOS, BQUAT, qpos, qvel, xpos, xquat):
                result[R_CODE] = NEED_PYTHON
                result[R_ROW] = k
                result[R_JOINT] = -1
                return NEED_PYTHON
        resume = 0
        bad = sample_laws(k, t, JS, ST, AP, AS, P, X, SIG, PO, XO, SIGO, REF, FS, FST, LANE, qvel, ctrl)
        if bad >= 0:
            result[R_CODE] = NON_FINITE
            result[R_ROW] = k
            result[R_JOINT] = bad
            return NON_FINITE
        for s in range(base):
            if s > 0:
                mj_step1(m_ptr, d_ptr)
            step = k * base + s
            if circ:
                if s == 0:
                    record_circuit(k, CS, CC, CREC)
                bad = circuit_step(JS, J_COUPLED, AP, AS, VS, VC, CS, CC, CW, CWORK, dt, ctrl, ten_length,
                                  ten_velocity, ten_J)
                if bad >= 0:
                    result[R_CODE] = VALVE_DIVERGED if bad < nj else CIRCUIT_DIVERGED
                    result[R_ROW] = k
                    result[R_JOINT] = bad if bad < nj else -1
                    return result[R_CODE]
            for i in range(nj):
                if circ and JS[i, J_COUPLED] != 0.0:  # stepped with the circuit above
                    if JS[i, J_VARY] != 0.0:
                        qfrc_applied[int(JS[i, J_DOF])] = DIST[i, step]
                    continue
                if not actuator_step(JS[i, J_ACT], i, AP, AS, VS, VC, dt, ctrl, ten_length, ten_velocity, ten_J):
                    result[R_CODE] = VALVE_DIVERGED
                    result[R_ROW] = k
                    result[R_JOINT] = i
                    return VALVE_DIVERGED
                if JS[i, J_VARY] != 0.0:
                    qfrc_applied[int(JS[i, J_DOF])] = DIST[i, step]
            if rk4:
                mj_step(m_ptr, d_ptr)
            else:
                mj_step2(m_ptr, d_ptr)
            if s == 0:
                for i in range(nj):
                    record_phys(i, k, JS, AP, AS, PHYS, qfrc_actuator, qacc)
            for i in range(nj):
                actuator_after(JS[i, J_ACT], i, AP, AS)
        if (warning_number[_W0] > 0 or warning_number[_W1] > 0 or warning_number[_W2] > 0
                or warning_number[_W3] > 0):
            result[R_CODE] = DIVERGED
            result[R_ROW] = k
            result[R_JOINT] = -1
            return DIVERGED
        k += 1
    result[R_CODE] = DONE
    result[R_ROW] = k
    result[R_JOINT] = -1
    return DONE


__all__ = ["JIT", "JOINT_SPEC", "JOINT_STATE", "FAULT_SPEC", "FAULT_STATE", "advance", "kernels"]
