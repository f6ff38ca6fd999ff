"""The discrete step kernel of the valve-cylinder: the whole of :meth:`ValveCylinder.step` (and the force it
applies) as one function on floats, :func:`step_core`, its jitted entry :func:`step_entry`, the slots of the
state vector (:data:`VALVE_STATE`, slots ``VS_*``) and of the constants (:data:`VALVE_CONSTANTS`, slots
``VC_*``), and the numba build (:func:`jit_kernel`, :func:`step_function`).

Integration (:meth:`ValveCylinder.step`)
---------------------------------------
The step ``dt`` is cut into n = ceil(dt / h) equal sub-steps, h <= ``max_substep`` (default 0.5 ms) and
h <= 2 / lambda_max, lambda_max a bound of the stiff pressure eigenvalue (E / V0 times the largest total
conductance of a chamber: 5,500 1/s for the elbow, so the bound is 0.36 ms: 3 sub-steps per 1 ms step).
Against the Radau reference of tests/test_actuators.py (end stop, cavitation, 1 ms physics step) 3
sub-steps give 1.33/1.70 mrad and 0.95/2.81 bar, 4 sub-steps (0.25 ms) 1.30/1.67 mrad and 0.69/2.80 bar:
the error is the mechanical coupling's, so the default takes the cheaper one.
Per sub-step:

- spool: exact (2x2 matrix exponential of the spool ODE for the held, clamped command);
- pressures: linearly implicit midpoint step (one-stage Rosenbrock, gamma = 1/2: second order, A-stable),
  p += h (I - h/2 J)^-1 f(x_mid, y_mid, p), f the pressure rates, J their analytic 2x2 Jacobian, x_mid
  the mean spool position over the sub-step, y_mid = y + v t_mid. Positive diagonal Jacobian entries
  (refilling a cavitated chamber, where beta grows with p) are dropped;
- near vacuum (absolute pressure below 2 sqrt(a pa E) = 2.2 bar, or a step that would more than halve
  it) the same step is taken in the compressibility potential Psi(p) = int dp/beta, Psi' = net flow/V,
  and inverted by Newton: the steep beta(p) of a cavitating chamber then costs no accuracy and the
  pressure stays above vacuum (the absolute pressure is also floored at 1e-3 Pa, normally inactive).

Implementation and cost
-----------------------
The whole of a step (spool, pressures, the Psi branch, the bookkeeping and counters, the valve flows and
the force to apply) is one function on floats, :func:`step_core`, written in the subset numba compiles.
With numba (a dependency of the package) :class:`ValveCylinder` runs
``numba.njit`` of that same function (compiled once per version of the sources, then loaded from the
cache directory of :mod:`controllers.jit`), otherwise
(or with the environment variable HYDROSIM_NO_JIT=1, or ``ValveCylinder(..., jit=False)``) it runs it
as Python. Both paths give the same numbers (bit-identical on x86-64 Linux; tests/test_hydraulics.py
checks them against each other). One step() + force() at the default 1 ms (3 sub-steps): about 1 us
compiled (1.5 us while a chamber cavitates), 8-10 us as Python (15-20 us cavitating).
"""

from __future__ import annotations

import math
import os
import time
import warnings
from typing import Any

from controllers.layout import Layout
from hydrosim.core.hydraulics.physics import (
    ValveConsts,
    chamber_flows,
    compressibility_potential,
    edge_openings,
    friction_force_at,
    net_flows,
    orifice_flow,
    orifice_flow_and_slope,
    orifice_flow_slope,
    psi_invert,
    rates_and_jacobian,
    stop_force_at,
)

#: Floor of the absolute chamber pressure in the discrete scheme, Pa (a safeguard, normally inactive).
P_ABS_FLOOR = 1e-3

# Plain Python on floats, tuples and an indexable state, written in the subset numba compiles. The
# plain path runs these functions as they are; the fast path compiles THE SAME functions with numba
# (optional: ``pip install hydrosim[fast]``; HYDROSIM_NO_JIT=1 forces the plain path). The callees are
# registered with ``numba.extending.register_jitable`` (which leaves them plain Python functions) and
# the entry point is ``numba.njit(step_entry)``, compiled on the first ValveCylinder and cached in the
# directory of controllers.jit (named after a hash of the sources: never stale).

#: the per-cylinder state vector (a list of floats on the plain path, a float64 array when jitted): the hydraulic
#: state x_v, x_v' (1/s), p1, p2 (Pa gauge); A1 p1 - A2 p2 at the start of the last step (held by force()); the
#: piston position the last step predicted and 1.0 if there is one; 1.0 while in end-stop contact; y, v, x_cmd of
#: the last step (or the reset); the EventCounts as floats; the valve flows at the current state; the plan
#: (sub-steps, h, the spool's exp(A h)); force(y, v) at the y, v of the last step; 1.0 (and the non-finite p1,
#: p2) when the last step diverged; the play's output (hysteresis: the spool position the edges follow)
VALVE_STATE = Layout("valve.state", (
    "spool", "spool_velocity", "p1", "p2", "held_force", "y_pred", "has_pred", "contact", "y", "v", "x_cmd",
    "steps", "saturated_steps", "cavitation_steps", "stop_hits", "Q_A", "Q_B", "n_sub", "h", "f11", "f12", "f21",
    "f22", "force", "diverged", "diverged_p1", "diverged_p2", "play"))
(VS_X, VS_W, VS_P1, VS_P2, VS_FH, VS_YPRED, VS_HAS_PRED, VS_CONTACT, VS_Y, VS_V, VS_XCMD, VS_STEPS, VS_SAT, VS_CAV,
 VS_HITS, VS_QA, VS_QB, VS_N, VS_H, VS_F11, VS_F12, VS_F21, VS_F22, VS_FORCE, VS_DIVERGED, VS_DP1, VS_DP2,
 VS_XP) = VALVE_STATE.indices
VS_SIZE = len(VALVE_STATE)

#: the constants after the ValveConsts fields (a tuple on the plain path, in the jitted path's array): friction
#: (physics.friction_consts), end stops (stop_force_at), the pressure floor, the slow-chamber bound, the cavitation
#: pressure, the sub-step tolerance, the transition pressure, the dead band and half the hysteresis width
VALVE_CONSTANTS = Layout("valve.constants", (
    "friction_amp", "friction_inv_vst", "friction_fc", "friction_inv_vco", "friction_fv", "stroke", "stop_k",
    "stop_d", "stop_delta", "p_floor", "slow", "p_cav", "tolerance", "p_cr", "dead_band", "half_hysteresis"))
(VC_AMP, VC_INV_VST, VC_FC, VC_INV_VCO, VC_FV, VC_STROKE, VC_K, VC_D, VC_DELTA, VC_PFLOOR, VC_SLOW, VC_PCAV, VC_TOL,
 VC_PCR, VC_DB, VC_HYST) = VALVE_CONSTANTS.indices
VC_SIZE = len(VALVE_CONSTANTS)
#: the chamber constants (the ValveConsts fields) at the head of a cylinder's constants vector, before the VC_* ones
CHAMBER_CONSTANTS = Layout("valve.chamber_constants", ValveConsts._fields)
(KC_KV, KC_PCR2, KC_PS, KC_PT, KC_U, KC_EL, KC_LIM, KC_CI, KC_CE, KC_A1, KC_A2, KC_V01, KC_V02S, KC_VMIN, KC_PA, KC_E,
 KC_C1, KC_C2) = CHAMBER_CONSTANTS.indices
N_CONSTS = len(CHAMBER_CONSTANTS)
#: what one step returns (:func:`step_entry`, :func:`step_core`, :func:`step_end`)
STEP_OUTPUT = Layout("valve.step_output", ("force", "spool", "spool_velocity", "p1", "p2", "Q_A", "Q_B"))
O_FORCE, O_SPOOL, O_SPOOL_VELOCITY, O_P1, O_P2, O_QA, O_QB = STEP_OUTPUT.indices


def open_position(s, c, x: float) -> float:
    """The spool position the metering edges see: x through the play (hysteresis, state s[VS_XP]) and the
    dead band; x itself when both are off (bit for bit)."""
    hw = c[VC_HYST]
    if hw > 0.0:
        xp = s[VS_XP]
        if x - xp > hw:
            xp = x - hw
        elif xp - x > hw:
            xp = x + hw
        s[VS_XP] = xp
        x = xp
    db = c[VC_DB]
    if db > 0.0:
        if x > db:
            x = x - db
        elif x < -db:
            x = x + db
        else:
            x = 0.0
    return x


def step_begin(s, k: ValveConsts, c, dt: float, y: float, v: float, x_cmd: float) -> tuple[float, float, float]:
    """The start of a step: the clamped command u (and the saturation counter), the flow velocity vf with the
    displacement bookkeeping, the piston position at the first sub-step's midpoint. Returns (u, vf, ym)."""
    lim = k.lim
    if x_cmd > lim:
        u = lim
        s[VS_SAT] += 1.0
    elif x_cmd < -lim:
        u = -lim
        s[VS_SAT] += 1.0
    else:
        u = x_cmd
    # displacement bookkeeping: the previous step assumed the piston ends at y_pred; the mechanics
    # moved it to y. Feeding the difference back as flow makes the oil column see the displacement
    # the mechanics made (otherwise it lags one step: y_{n+1} = y_n + dt v_{n+1} in MuJoCo's Euler).
    vf = v
    if s[VS_HAS_PRED] != 0.0:
        miss = y - s[VS_YPRED]
        tol = c[VC_TOL]
        if -tol <= miss <= tol:
            vf = v + miss / dt
    s[VS_YPRED] = y + v * dt
    s[VS_HAS_PRED] = 1.0
    return u, vf, y + v * (0.5 * s[VS_H])


def substep(s, k: ValveConsts, c, u: float, vf: float, ym: float, x: float, w: float, p1: float, p2: float):
    """One hydraulic sub-step (h = s[VS_H]) of the spool and the chamber pressures at the supply and tank
    pressures of ``k``; the piston at ym (the sub-step's midpoint), flow velocity vf.

    Returns (x, w, p1, p2, xo, a11, a12, a21, a22, det, b1, b2, psi1, psi2): the new state, then what the
    circuit's coupling needs: the opening position xo the edges saw, the step's matrix
    A = [[a11, -a12], [-a21, a22]] (det its determinant over h), beta/V of each chamber and 1.0 for a
    chamber stepped in Psi (near vacuum; not linear in the supply)."""
    h = s[VS_H]
    hh = 0.5 * h
    pfloor = c[VC_PFLOOR]
    pa, e, c1, c2, slow = k.pa, k.e, k.c1, k.c2, c[VC_SLOW]
    dx = x - u
    xn = u + s[VS_F11] * dx + s[VS_F12] * w
    w = s[VS_F21] * dx + s[VS_F22] * w
    xo = open_position(s, c, 0.5 * (x + xn))
    f1, f2, j11, j12, j21, j22, b1, b2, d1, d2 = rates_and_jacobian(k, xo, p1, p2, ym, vf)
    x = xn
    if j11 > 0.0:
        j11 = 0.0
    if j22 > 0.0:
        j22 = 0.0
    a11 = 1.0 - hh * j11
    a22 = 1.0 - hh * j22
    a12 = hh * j12
    a21 = hh * j21
    det = h / (a11 * a22 - a12 * a21)
    q1 = p1 + (a22 * f1 + a12 * f2) * det
    q2 = p2 + (a11 * f2 + a21 * f1) * det
    # near vacuum (or collapsing towards it): the same step in Psi = int dp/beta
    # (Psi' = f/beta = net flow/V; its implicit part is d, the conductance term of the Jacobian)
    psi1 = psi2 = 0.0
    sa = p1 + pa
    if sa < slow or q1 + pa < 0.5 * sa:
        beta = e * sa * (sa + c1) / (sa * sa + c2)
        q1 = psi_invert(compressibility_potential(sa, e, c1) + h * (f1 / beta) / (1.0 - hh * d1),
                        sa, e, c1, c2) - pa
        psi1 = 1.0
    sa = p2 + pa
    if sa < slow or q2 + pa < 0.5 * sa:
        beta = e * sa * (sa + c1) / (sa * sa + c2)
        q2 = psi_invert(compressibility_potential(sa, e, c1) + h * (f2 / beta) / (1.0 - hh * d2),
                        sa, e, c1, c2) - pa
        psi2 = 1.0
    p1 = q1 if q1 > pfloor else pfloor
    p2 = q2 if q2 > pfloor else pfloor
    return x, w, p1, p2, xo, a11, a12, a21, a22, det, b1, b2, psi1, psi2


def step_end(s, k: ValveConsts, c, y: float, v: float, x_cmd: float, x: float, w: float, p1: float, p2: float
              ) -> tuple[float, float, float, float, float, float, float]:
    """The end of a step: commit the state (or flag a divergence), the counters, the flows and the force;
    returns what :func:`step_core` returns."""
    if not (math.isfinite(p1) and math.isfinite(p2)):
        s[VS_DIVERGED] = 1.0
        s[VS_DP1] = p1
        s[VS_DP2] = p2
        return math.nan, s[VS_X], s[VS_W], s[VS_P1], s[VS_P2], s[VS_QA], s[VS_QB]
    # the hydraulic force held over this physics step: the pressures at its start (see force())
    fh = k.a1 * s[VS_P1] - k.a2 * s[VS_P2]
    s[VS_FH] = fh
    s[VS_X] = x
    s[VS_W] = w
    s[VS_P1] = p1
    s[VS_P2] = p2
    s[VS_Y] = y
    s[VS_V] = v
    s[VS_XCMD] = x_cmd
    s[VS_STEPS] += 1.0
    pc = c[VC_PCAV]
    if p1 < pc or p2 < pc:
        s[VS_CAV] += 1.0
    contact = y < 0.0 or y > c[VC_STROKE]
    if contact and s[VS_CONTACT] == 0.0:
        s[VS_HITS] += 1.0
    s[VS_CONTACT] = 1.0 if contact else 0.0
    # outputs: the valve flows at the new state, the force to apply over this step
    xo = edge_position(s, c, x)
    qa, qb = chamber_flows(k.kv, c[VC_PCR], k.ps, k.pt, k.u, k.el, k.lim, xo, p1, p2)
    s[VS_QA] = qa
    s[VS_QB] = qb
    f = _applied_force(c, fh, y, v)
    s[VS_FORCE] = f
    return f, x, w, p1, p2, qa, qb


def _applied_force(c, fh: float, y: float, v: float) -> float:
    """The force a step applies: the held hydraulic force fh (A1 p1 - A2 p2 at the step's start) minus the
    friction at v plus the end stop at y, v (``c`` the VC_* constants)."""
    return (fh - friction_force_at(v, c[VC_AMP], c[VC_INV_VST], c[VC_FC], c[VC_INV_VCO], c[VC_FV])
            + stop_force_at(y, v, c[VC_STROKE], c[VC_K], c[VC_D], c[VC_DELTA]))


def step_core(s, k: ValveConsts, c, dt: float, y: float, v: float, x_cmd: float
               ) -> tuple[float, float, float, float, float, float, float]:
    """One :meth:`ValveCylinder.step` on the state vector ``s`` (slots VS_*).

    ``k`` the chamber constants, ``c`` the other constants (slots VC_*); the plan (n, h, spool transition)
    is in ``s``; x_cmd is not NaN (checked by the caller). Returns (force(y, v), x_v, x_v', p1, p2, Q_A,
    Q_B) after the step (the outputs the host reads, without indexing ``s``). On a non-finite result the
    state is left as it was (but y_pred and the saturation counter, as before the check),
    s[VS_DIVERGED] = 1 and the force returned is nan. The pieces (:func:`step_begin`, :func:`substep`,
    :func:`step_end`) are what the hydraulic circuit (:mod:`hydrosim.core.hydraulics.circuit`) interleaves
    with its node pressures at every sub-step.
    """
    n = int(s[VS_N])
    u, vf, ym = step_begin(s, k, c, dt, y, v, x_cmd)
    dy = v * s[VS_H]
    x, w, p1, p2 = s[VS_X], s[VS_W], s[VS_P1], s[VS_P2]
    for _ in range(n):
        x, w, p1, p2, _xo, _a11, _a12, _a21, _a22, _det, _b1, _b2, _s1, _s2 = substep(s, k, c, u, vf, ym, x, w, p1, p2)
        ym += dy
    return step_end(s, k, c, y, v, x_cmd, x, w, p1, p2)


def consts_at(c, ps: float, pt: float) -> ValveConsts:
    """The chamber constants of the constants vector ``c`` with the supply and tank pressures ps, pt (Pa)."""
    return ValveConsts(c[KC_KV], c[KC_PCR2], ps, pt, c[KC_U], c[KC_EL], c[KC_LIM], c[KC_CI], c[KC_CE], c[KC_A1],
                       c[KC_A2], c[KC_V01], c[KC_V02S], c[KC_VMIN], c[KC_PA], c[KC_E], c[KC_C1], c[KC_C2])


def edge_position(s, c, x: float) -> float:
    """The opening position the edges see at spool x after a step: the play's output (not advanced) and the
    dead band."""
    xo = x
    if c[VC_HYST] > 0.0:
        xo = s[VS_XP]
    if c[VC_DB] > 0.0:
        db = c[VC_DB]
        xo = xo - db if xo > db else (xo + db if xo < -db else 0.0)
    return xo


def port_slopes(k: ValveConsts, c, xo: float, p1: float, p2: float
                ) -> tuple[float, float, float, float, float, float]:
    """At opening position xo (after play and dead band) and chamber pressures p1, p2: the P-port flow, the
    T-port flow and the four edges' orifice slopes (s_PA, s_AT, s_PB, s_BT), m^3/(s Pa)."""
    o_pa, o_at, o_pb, o_bt = edge_openings(xo, k.u, k.el, k.lim)
    kv, pcr2, ps, pt = k.kv, k.pcr2, k.ps, k.pt
    q_pa, s_pa = orifice_flow_and_slope(kv, o_pa, ps - p1, pcr2)
    q_at, s_at = orifice_flow_and_slope(kv, o_at, p1 - pt, pcr2)
    q_pb, s_pb = orifice_flow_and_slope(kv, o_pb, ps - p2, pcr2)
    q_bt, s_bt = orifice_flow_and_slope(kv, o_bt, p2 - pt, pcr2)
    return q_pa + q_pb, q_at + q_bt, s_pa, s_at, s_pb, s_bt


def step_entry(s, c, dt: float, y: float, v: float, x_cmd: float
                ) -> tuple[float, float, float, float, float, float, float]:
    """The jitted entry: ``c`` is the ValveConsts fields followed by the VC_* constants (one float64 array)."""
    k = consts_at(c, c[KC_PS], c[KC_PT])
    return step_core(s, k, c[N_CONSTS:], dt, y, v, x_cmd)


def force_entry(s, c, y: float, v: float) -> float:
    """The force the next step from state ``s`` applies at piston y (m), v (m/s), N, without stepping: what
    :func:`step_entry` returns as its force for the same s, c, y, v (the same operations, so the same bits).
    ``s`` and ``c`` as for :func:`step_entry` (state slots, then the ValveConsts fields and the VC_* constants).
    For hosts that apply the force and advance the state in two calls (the MuJoCo plugin, docs/plugin.md)."""
    fh = c[KC_A1] * s[VS_P1] - c[KC_A2] * s[VS_P2]
    return _applied_force(c[N_CONSTS:], fh, y, v)


#: public names of the state slots hosts outside this package read (docs/plugin.md): name -> index in ``s``
STATE_SLOTS = {"spool": VS_X, "spool_velocity": VS_W, "p1": VS_P1, "p2": VS_P2, "Q_A": VS_QA, "Q_B": VS_QB,
               "held_force": VS_FH, "diverged": VS_DIVERGED, "steps": VS_STEPS, "saturated_steps": VS_SAT,
               "cavitation_steps": VS_CAV, "stop_hits": VS_HITS}
#: length of the state vector ``s``
STATE_SIZE = VS_SIZE

#: the functions the kernel calls (compiled by numba as they are)
KERNEL_CALLEES = (edge_openings, orifice_flow, chamber_flows, friction_force_at, stop_force_at, net_flows,
                   rates_and_jacobian, compressibility_potential, psi_invert, open_position, edge_position, step_begin,
                   substep, step_end, step_core, orifice_flow_slope, consts_at, orifice_flow_and_slope, port_slopes,
                   _applied_force)
#: the callees compiled as functions of their own; every other one is inlined into its callers by numba
#: (``inline="always"``: the same operations in the same order, so the same bits; what a call cost, the
#: arguments (the 18 chamber constants among them) passed on the stack and the status checked, goes):
#: the Newton inversion of the compressibility potential, off the hot path (near vacuum only)
NOT_INLINED = (compressibility_potential, psi_invert)
_SIG = "UniTuple(float64, 7)(float64[::1], float64[::1], float64, float64, float64, float64)"
_jit_kernel: Any = None          # the compiled step_entry, once built
_jit_error: str | None = None    # why the jitted path is unavailable (None: not tried yet or available)
#: seconds spent making the jitted kernel in this process (import numba, compile or load the cache)
jit_setup_seconds: float = 0.0


def jit_disabled_by_env() -> bool:
    """HYDROSIM_NO_JIT set to anything non-empty (as for controllers/kernels.py): the plain path."""
    return bool(os.environ.get("HYDROSIM_NO_JIT"))


def jit_error() -> str | None:
    """Why the compiled kernel is unavailable (None: not tried yet, or available)."""
    return _jit_error


def step_function():
    """The valve-cylinder step the sample pipeline calls: the compiled kernel, or :func:`step_entry` as Python."""
    kernel = jit_kernel()
    return kernel if kernel is not None else step_entry


def jit_kernel():
    """The numba-compiled step kernel, built on first use (None if numba is missing or failed)."""
    global _jit_kernel, _jit_error, jit_setup_seconds
    if _jit_kernel is not None or _jit_error is not None:
        return _jit_kernel
    t0 = time.perf_counter()
    from controllers import jit as project_jit  # sets numba's cache directory (no stale compiled code)

    if not project_jit.JIT:
        _jit_error = "numba not importable (or HYDROSIM_NO_JIT is set)"
        return None
    try:
        import numba
        from numba.extending import register_jitable

        for f in KERNEL_CALLEES:
            if f in NOT_INLINED:
                register_jitable(f)
            else:
                register_jitable(inline="always")(f)
        try:
            kernel = project_jit.njit(step_entry, _SIG, module=__name__)
        except RuntimeError:  # no writable cache location
            kernel = numba.njit(_SIG)(step_entry)
    except Exception as exc:  # noqa: BLE001 - fall back to the plain path, but say so
        _jit_error = f"numba could not compile the valve-cylinder kernel: {exc}"
        warnings.warn(f"{_jit_error}; using the plain Python path", RuntimeWarning, stacklevel=3)
        return None
    _jit_kernel = kernel
    jit_setup_seconds = time.perf_counter() - t0
    return kernel


_jit_force: Any = None  # the compiled force_entry, once built


def jit_force():
    """The numba-compiled :func:`force_entry` (built, or loaded from the cache, on first use; None without
    the compiled kernel)."""
    global _jit_force
    if _jit_force is None and jit_kernel() is not None:
        import numba

        from controllers import jit as project_jit

        sig = "float64(float64[::1], float64[::1], float64, float64)"
        try:
            _jit_force = project_jit.njit(force_entry, sig, module=__name__)
        except RuntimeError:  # no writable cache location
            _jit_force = numba.njit(sig)(force_entry)
    return _jit_force
