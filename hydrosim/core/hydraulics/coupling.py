"""The public hydraulic coupling: every valve-driven joint and the power unit's circuit stepped together, their
rest state, and the circuit's signals per row (docs/hydraulics.md, "Coupling").

On a power unit (``[hydraulics]``, not ideal) the sample pipeline calls :func:`circuit_step` once per physics step
for all its coupled joints (the servo_valve kind, :mod:`hydrosim.core.actuators.servo_valve`) and
:func:`record_circuit` once per row; :func:`at_rest` computes the circuit's initial state with the valves' flows
at rest before the run. Everything here reads the valve-cylinder kernel (:mod:`.kernel`), the circuit
(:mod:`.circuit`) and the valve actuator's rows by their public layouts.
"""

from __future__ import annotations

import math

import numpy as np

from controllers.jit import jitable
from controllers.layout import Layout
from hydrosim.core.actuators.servo_valve import P_CTRL, S_FORCE, valve_start
from hydrosim.core.budget import power_unit_substeps
from hydrosim.core.hydraulics import circuit as hc
from hydrosim.core.hydraulics.kernel import (
    N_CONSTS,
    O_FORCE,
    O_P1,
    O_P2,
    O_SPOOL,
    VC_PFLOOR,
    VS_DIVERGED,
    VS_F11,
    VS_F12,
    VS_F21,
    VS_F22,
    VS_H,
    VS_N,
    VS_P1,
    VS_P2,
    VS_W,
    VS_X,
    consts_at,
    edge_position,
    port_slopes,
    step_begin,
    step_end,
    substep,
)
from hydrosim.core.hydraulics.physics import spool_transition
from hydrosim.errors import InputError

#: per coupled joint, the work of one physics step (the pipeline's ``CW`` row): the valve's step inputs (u, vf,
#: ym), its spool and velocity (x, xd) and chamber pressures (p1, p2) through the sub-steps, its piston state and
#: command (y, v, x_cmd), and M = A^-1 B, how its chambers' step follows the supply and return pressures
COUPLING_WORK = Layout("coupling.work", ("u", "vf", "ym", "x", "xd", "p1", "p2", "y", "v", "x_cmd", "m11", "m12",
                                         "m21", "m22"))
(CW_U, CW_VF, CW_YM, CW_X, CW_XD, CW_P1, CW_P2, CW_Y, CW_V, CW_XCMD, CW_M11, CW_M12, CW_M21,
 CW_M22) = COUPLING_WORK.indices
(R_PS, R_PR, R_PU, R_QPUMP, R_QRELIEF, R_QACC, R_QLINE, R_QVP, R_QVT, R_QTANK, R_PACC, R_VGAS,
 R_SWASH) = hc.SIGNAL_ROWS.indices


@jitable
def record_circuit(k, CS, CC, CREC):
    """The circuit's signals (hydrosim.core.hydraulics.circuit.SIGNALS) at the start of row k."""
    qpump, qrel, qacc, _t, _a = hc.element_flows(CS, CC)
    CREC[R_PS, k] = CS[hc.Z_PS]
    CREC[R_PR, k] = CS[hc.Z_PR]
    CREC[R_PU, k] = CS[hc.Z_PU]
    CREC[R_QPUMP, k] = qpump
    CREC[R_QRELIEF, k] = qrel
    CREC[R_QACC, k] = qacc
    CREC[R_QLINE, k] = CS[hc.Z_QL]
    CREC[R_QVP, k] = CS[hc.C_QP]
    CREC[R_QVT, k] = CS[hc.C_QT]
    CREC[R_QTANK, k] = (CS[hc.Z_PR] - CC[hc.K_PT]) / CC[hc.K_RRT]
    CREC[R_PACC, k] = hc.gas_pressure(CS[hc.Z_VG], CC) if CC[hc.K_V0] > 0.0 else math.nan
    CREC[R_VGAS, k] = CS[hc.Z_VG] if CC[hc.K_V0] > 0.0 else 0.0
    CREC[R_SWASH, k] = CS[hc.Z_A]


@jitable
def valve_rows(i, VS, VC, ps, pt):
    """Coupled joint i's valve: its state row, its chamber constants at the supply and return pressures ps, pt
    (Pa) and the rest of its constants (the VC_* slots)."""
    c = VC[i]
    return VS[i], consts_at(c, ps, pt), c[N_CONSTS:]


@jitable
def circuit_step(JS, coupled, AP, AS, VS, VC, CS, CC, CW, W, dt, ctrl, ten_length, ten_velocity, ten_J):
    """Every valve-driven joint and the circuit over one physics step, coupled at each sub-step: each valve
    takes its sub-step at the supply and return pressures of the sub-step's start, hands its P- and T-port
    flows (and their slopes in those pressures) to the circuit, whose linearly implicit step follows.
    ``JS[i, coupled]`` is nonzero for the joints stepped here. Returns -1, the joint whose valve diverged, or nj
    if the circuit did."""
    nj = JS.shape[0]
    n = int(CC[hc.K_NSUB])
    h = dt / n
    ps, pt = CS[hc.Z_PS], CS[hc.Z_PR]
    for i in range(nj):
        if JS[i, coupled] == 0.0:
            continue
        vs, k, ct = valve_rows(i, VS, VC, ps, pt)
        y, v, x_cmd = valve_start(i, AP, AS, VS, ten_length, ten_velocity, ten_J)
        u, vf, ym = step_begin(vs, k, ct, dt, y, v, x_cmd)
        w = CW[i]
        w[CW_U] = u
        w[CW_VF] = vf
        w[CW_YM] = ym
        w[CW_X] = vs[VS_X]
        w[CW_XD] = vs[VS_W]
        w[CW_P1] = vs[VS_P1]
        w[CW_P2] = vs[VS_P2]
        w[CW_Y] = y
        w[CW_V] = v
        w[CW_XCMD] = x_cmd
    hh = 0.5 * h
    for sub in range(n):
        ps, pt = CS[hc.Z_PS], CS[hc.Z_PR]
        qp = gp = qt = gt = 0.0
        d00 = d01 = d10 = d11 = r0 = r1 = 0.0
        for i in range(nj):
            if JS[i, coupled] == 0.0:
                continue
            vs, k, ct = valve_rows(i, VS, VC, ps, pt)
            w = CW[i]
            p1n, p2n = w[CW_P1], w[CW_P2]
            x, xd, q1, q2, xo, a11, a12, a21, a22, det, b1, b2, psi1, psi2 = substep(
                vs, k, ct, w[CW_U], w[CW_VF], w[CW_YM], w[CW_X], w[CW_XD], p1n, p2n)
            w[CW_X], w[CW_XD] = x, xd
            w[CW_YM] += w[CW_V] * h
            # the valve's flows and edge slopes at the sub-step's start (the point its step is linearised at)
            qpv, qtv, spa, sat, spb, sbt = port_slopes(k, ct, xo, p1n, p2n)
            qp += qpv
            qt += qtv
            gp += spa + spb
            gt -= sat + sbt
            # M = A^-1 B: how the chambers' step follows the supply and return pressures' increments
            # (B = d(p1', p2')/d(p_S, p_R); a chamber stepped in Psi is left out)
            e11, e12 = b1 * spa, b1 * sat
            e21, e22 = b2 * spb, b2 * sbt
            if psi1 != 0.0:
                e11 = e12 = 0.0
            if psi2 != 0.0:
                e21 = e22 = 0.0
            inv = det / h
            m11 = inv * (a22 * e11 + a12 * e21)
            m12 = inv * (a22 * e12 + a12 * e22)
            m21 = inv * (a21 * e11 + a11 * e21)
            m22 = inv * (a21 * e12 + a11 * e22)
            w[CW_P1], w[CW_P2] = q1, q2
            w[CW_M11], w[CW_M12], w[CW_M21], w[CW_M22] = m11, m12, m21, m22
            # the circuit's rows see the chambers through the edges: C = [[s_PA, s_PB], [s_AT, s_BT]]
            d00 += spa * m11 + spb * m21
            d01 += spa * m12 + spb * m22
            d10 += sat * m11 + sbt * m21
            d11 += sat * m12 + sbt * m22
            r0 += spa * (q1 - p1n) + spb * (q2 - p2n)
            r1 += sat * (q1 - p1n) + sbt * (q2 - p2n)
        hc.circuit_substep(CS, CC, h, qp, gp, qt, gt, W, sub == 0, d00, d01, d10, d11, r0, r1)
        dps, dpr = CS[hc.Z_PS] - ps, CS[hc.Z_PR] - pt
        for i in range(nj):
            if JS[i, coupled] == 0.0:
                continue
            w = CW[i]
            pfloor = VC[i, N_CONSTS + VC_PFLOOR]
            q1 = w[CW_P1] + hh * (w[CW_M11] * dps + w[CW_M12] * dpr)
            q2 = w[CW_P2] + hh * (w[CW_M21] * dps + w[CW_M22] * dpr)
            w[CW_P1] = q1 if q1 > pfloor else pfloor
            w[CW_P2] = q2 if q2 > pfloor else pfloor
    ps, pt = CS[hc.Z_PS], CS[hc.Z_PR]
    qp = qt = 0.0
    bad = -1
    for i in range(nj):
        if JS[i, coupled] == 0.0:
            continue
        vs, k, ct = valve_rows(i, VS, VC, ps, pt)
        w = CW[i]
        out = step_end(vs, k, ct, w[CW_Y], w[CW_V], w[CW_XCMD], w[CW_X], w[CW_XD], w[CW_P1], w[CW_P2])
        force = out[O_FORCE]
        if force != force and vs[VS_DIVERGED] != 0.0:
            if bad < 0:
                bad = i
            continue
        AS[i, S_FORCE] = force
        ctrl[int(AP[i, P_CTRL])] = force
        qpv, qtv, _spa, _sat, _spb, _sbt = port_slopes(k, ct, edge_position(vs, ct, out[O_SPOOL]), out[O_P1], out[O_P2])
        qp += qpv
        qt += qtv
    if bad >= 0:
        return bad
    for j in range(hc.NZ):
        if not math.isfinite(CS[j]):
            CS[hc.C_DIVERGED] = 1.0
            return nj
    CS[hc.C_QP] = qp
    CS[hc.C_QT] = qt
    qpump, qrel, qacc, _t, _a = hc.element_flows(CS, CC)
    CS[hc.C_QPUMP] = qpump
    CS[hc.C_QRELIEF] = qrel
    CS[hc.C_QACC] = qacc
    CS[hc.C_STEPS] += 1.0
    if qrel > 0.0:
        CS[hc.C_RELIEF_STEPS] += 1.0
    if CC[hc.K_V0] > 0.0 and CC[hc.K_V0] - CS[hc.Z_VG] < CC[hc.K_VEPS]:
        CS[hc.C_EMPTY_STEPS] += 1.0
    if (CC[hc.K_PUMP] != 0.0 and CS[hc.Z_A] >= 0.999) or (CC[hc.K_PUMP] == 0.0 and qrel <= 0.0):
        CS[hc.C_LIMIT_STEPS] += 1.0
    return -1




def at_rest(hp, valves, model, data, dt: float, source: str) -> tuple[np.ndarray, np.ndarray]:
    """(state, constants) of the circuit ``hp`` (a CircuitParams, not ideal) at rest with the valve actuators
    ``valves`` (bound, of one run) at their initial flows; each valve is reset at those pressures and sub-steps
    with the circuit's common sub-step from then on. InputError (naming ``source``) if the power unit cannot hold
    the valves at rest."""
    n_sub = power_unit_substeps(hp, [math.ceil(dt / a.cylinder.max_substep - 1e-9) for a in valves], dt)
    k = hp.constants(n_sub)
    pu = hp.compensator_pressure if hp.pump == "compensated" else hp.relief_cracking_pressure
    ps, pr = pu, hp.tank_pressure
    qp = qt = 0.0
    last = math.inf
    for _ in range(12):  # the valves' flows at rest depend on the supply, the supply on them
        if abs(ps - last) < 1.0:  # Pa: converged
            break
        last = ps
        qp = qt = 0.0
        for a in valves:
            a.supply = (ps, pr)
            a.reset(model, data)
            cyl = a.cylinder
            store, c = cyl.storage
            x, _w, p1, p2 = cyl.state
            ct = c[N_CONSTS:]
            qpv, qtv, _spa, _sat, _spb, _sbt = port_slopes(consts_at(c, ps, pr), ct, edge_position(store, ct, x),
                                                           p1, p2)
            qp += qpv
            qt += qtv
        # the valves' demand scales with the orifices' pressure drop, sqrt(p - p_R)
        pu = hc.static_pressure(hp, lambda p, q=qp, p0=ps - pr, pr=pr: q * math.sqrt(max(p - pr, 0.0) / p0))
        ps = pu - k[hc.K_RL] * qp
        pr = hp.tank_pressure + k[hc.K_RRT] * (qt + k[hc.K_KRV] * max(pu - hp.relief_cracking_pressure, 0.0))
        if not ps > pr + 1e5:
            raise InputError(source, "hydraulics.supply", f"the power unit cannot hold the valves at rest: "
                             f"{qp:.4g} m^3/s leaves {ps:.4g} Pa at the supply (raise the pump's flow)")
    state = hc.initial_state(hp, pu, pr, qp)
    state[hc.C_QP], state[hc.C_QT] = qp, qt
    h = dt / n_sub
    for a in valves:  # one sub-step for the valves and the circuit
        s, _consts = a.cylinder.storage
        s[VS_N], s[VS_H] = float(n_sub), h
        s[VS_F11], s[VS_F12], s[VS_F21], s[VS_F22] = spool_transition(
            a.cylinder.params.spool_omega, a.cylinder.params.spool_damping, h)
    return state, k
