"""The stateful valve-cylinder, :class:`ValveCylinder` (state, discrete integration, outputs), and its
:class:`EventCounts`.

No MuJoCo here: the actuator wrapper passes the piston position ``y`` (m, 0 = fully retracted, ``stroke`` =
fully extended) and velocity ``v`` (m/s, positive extends) of the cylinder tendon to :meth:`ValveCylinder.step`
at every physics step and applies :meth:`ValveCylinder.force` (N, positive extends) along the tendon. The
equations are in :mod:`hydrosim.core.hydraulics.physics`, the integration scheme in
:mod:`hydrosim.core.hydraulics.kernel`.

Coupling to the host's mechanics (semi-implicit Euler: v_{n+1} = v_n + dt a_n, y_{n+1} = y_n + dt v_{n+1})
------------------------------------------------------------------------------------------------------
- ``step`` extrapolates y + v tau inside the step. The difference between where the previous step
  expected the piston (y_n + v_n dt) and where the mechanics put it is fed back as extra piston flow in the
  next step (displacement bookkeeping; |difference| <= ``sync_tolerance`` = 1 mm, a larger jump
  re-synchronises without flow). Without it the oil column would see the piston one step late.
- ``force`` applies the hydraulic force of the pressures at the START of the step just taken (held), so
  that the oil column acts like a spring on y_n, as the symplectic scheme expects. Checked on the
  linearised elbow at 1 ms: hydraulic mode 66.15 rad/s, zeta 0.693 discrete vs 65.98 rad/s, 0.692
  continuous (end-of-step pressures: zeta 0.726).
- So the host must call ``step`` exactly once per physics step with the state at its start (MuJoCo's
  Euler or implicitfast integrator; RK4 would evaluate the callback at intermediate stages).
- Against a scipy Radau reference of a 1-DOF elbow link (tests/test_hydraulics.py: full-opening moves,
  stop impacts at up to 3 rad/s, cavitation, saturated commands) the worst errors at a 1 ms physics step
  are 1.3-1.7 mrad and 0.7-2.8 bar, 0.4-0.7 mrad and 0.6-1.9 bar at 0.5 ms (first order in the physics
  step, dominated by the stop impacts; below 0.1 mrad in free motion). The hydraulic sub-step hardly
  matters (0.05 ms gives the same errors).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from hydrosim.core.hydraulics import kernel as _kernel
from hydrosim.core.hydraulics.equilibrium import Equilibrium, holding_equilibrium, steady_pressures
from hydrosim.core.hydraulics.kernel import (
    N_CONSTS,
    P_ABS_FLOOR,
    VC_AMP,
    VC_DB,
    VC_DELTA,
    VC_FV,
    VC_HYST,
    VC_PCAV,
    VC_PCR,
    VC_PFLOOR,
    VC_SIZE,
    VC_SLOW,
    VC_STROKE,
    VC_TOL,
    VS_CAV,
    VS_CONTACT,
    VS_DIVERGED,
    VS_DP1,
    VS_DP2,
    VS_F11,
    VS_F12,
    VS_F21,
    VS_F22,
    VS_FH,
    VS_H,
    VS_HAS_PRED,
    VS_HITS,
    VS_N,
    VS_P1,
    VS_P2,
    VS_QA,
    VS_QB,
    VS_SAT,
    VS_SIZE,
    VS_STEPS,
    VS_V,
    VS_W,
    VS_X,
    VS_XCMD,
    VS_XP,
    VS_Y,
    jit_disabled_by_env,
    jit_kernel,
    step_entry,
)
from hydrosim.core.hydraulics.params import ParamError, ValveCylinderParams
from hydrosim.core.hydraulics.physics import (
    friction_consts,
    friction_force_at,
    lambda_bound,
    spool_transition,
    stop_force_at,
    valve_consts,
    valve_flows,
)

#: at most this many hydraulic sub-steps in one physics step (far inside the compiled loop's counter)
MAX_SUBSTEPS_PER_STEP = 10_000_000


def substep_count(p: ValveCylinderParams, dt: float) -> int:
    """The hydraulic sub-steps of one physics step of ``dt`` s: n = ceil(dt/h - 1e-9), h = min(max_substep,
    2/lambda_max) (the stability bound of the stiff pressure equation, docs/valve_cylinder.md). An exact
    integer, however large (the loader bounds the run's total with it before anything is compiled)."""
    return max(1, math.ceil(dt / min(p.max_substep, 2.0 / lambda_bound(p)) - 1e-9))


@dataclass
class EventCounts:
    """Event counters of a :class:`ValveCylinder` (steps are calls of :meth:`ValveCylinder.step`)."""

    steps: int = 0
    saturated_steps: int = 0
    """Steps whose command |x_cmd| exceeded ``spool_limit`` (clamped)."""
    cavitation_steps: int = 0
    """Steps ending with a chamber below ``cavitation_pressure`` (absolute)."""
    stop_hits: int = 0
    """Transitions into end-stop contact (y outside [0, stroke] at a step, not at the previous one)."""


def _state_slot(index: int, doc: str) -> property:
    def get(self) -> float:
        return float(self._s[index])

    def set(self, value: float) -> None:
        self._s[index] = float(value)
        self._refresh_flows()

    return property(get, set, doc=doc)


class ValveCylinder:
    """The valve-cylinder state (x_v, x_v' (1/s), p1, p2 (Pa gauge)), its discrete integration and outputs.

    ``ValveCylinder(params, y)`` resets at piston position y (default mid-stroke) holding zero force.
    Per physics step of the host (MuJoCo): ``step(dt, y, v, x_cmd)`` then apply ``force(y, v)``, with the
    y, v of the start of that physics step. Event counters are in :attr:`counts`. See :mod:`.physics` for the
    equations, :mod:`.kernel` for the scheme and this module's docstring for the coupling.

    ``jit``: run :meth:`step` through the numba-compiled kernel (True; RuntimeError if numba is missing),
    the plain Python one (False) or the compiled one when numba imports and HYDROSIM_NO_JIT is not set
    (None, the default). Both run the same functions (:func:`step_core`) and agree to rounding;
    :attr:`jit` tells which one this instance uses.
    """

    x_v = _state_slot(VS_X, "Spool position (normalised).")
    x_v_dot = _state_slot(VS_W, "Spool velocity, 1/s.")
    p1 = _state_slot(VS_P1, "Bore-side pressure, Pa gauge.")
    p2 = _state_slot(VS_P2, "Rod-side pressure, Pa gauge.")

    def __init__(self, params: ValveCylinderParams | None = None, y: float | None = None,
                 load_force: float = 0.0, *, jit: bool | None = None):
        p = params if params is not None else ValveCylinderParams()
        consts = self._compile_params(p)
        kernel = None
        if jit or (jit is None and not jit_disabled_by_env()):
            kernel = jit_kernel()
            if kernel is None and jit:
                raise RuntimeError(f"jit=True: {_kernel.jit_error()}")
        #: True if :meth:`step` runs the numba-compiled kernel, False on the plain Python path
        self.jit = kernel is not None
        # the state and constants live in two float64 vectors (slots VS_*; the ValveConsts fields then the VC_*
        # constants) that the compiled sample pipeline steps in place (:attr:`storage`)
        self._s = np.zeros(VS_SIZE)
        self._c = np.array(list(self._k) + consts, dtype=np.float64)
        self._tol_slot = N_CONSTS + VC_TOL
        self._run = functools.partial(kernel if kernel is not None else step_entry, self._s, self._c)
        self._dt = None  # the step the plan in self._s is for
        self._fcache = (None, None, None)  # (y, v, force(y, v)) of the last step
        self.reset(0.5 * p.stroke if y is None else y, load_force=load_force)

    def _compile_params(self, p: ValveCylinderParams, tolerance: float = 1e-3) -> list[float]:
        """Set the derived constants of ``p`` on the instance; return the VC_* constants (a list)."""
        self.params = p
        self._k = valve_consts(p)
        self._fric = friction_consts(p)
        self.stop_force_at = (p.stroke, p.stop_stiffness, p.stop_damping, p.stop_transition)
        self._a1, self._a2 = p.bore_area, p.rod_side_area
        self._lim = p.spool_limit
        self._wv, self._zv = p.spool_omega, p.spool_damping
        #: the hydraulic sub-step bound, s: min(max_substep, 2/lambda_max)
        self.max_substep = min(p.max_substep, 2.0 / lambda_bound(p))
        pfloor = -p.atmospheric_pressure + P_ABS_FLOOR
        # below this absolute pressure (2 sqrt(a pa E), 2.2 bar for the defaults, where beta is 0.8 E) the
        # pressure step is taken in Psi; 0 without air (never)
        slow = 2.0 * math.sqrt(self._k.c2)
        self._pcav = p.cavitation_pressure - p.atmospheric_pressure
        consts = [0.0] * VC_SIZE
        consts[VC_AMP:VC_FV + 1] = self._fric
        consts[VC_STROKE:VC_DELTA + 1] = self.stop_force_at
        consts[VC_PFLOOR], consts[VC_SLOW], consts[VC_PCAV] = pfloor, slow, self._pcav
        consts[VC_TOL], consts[VC_PCR] = tolerance, p.transition_pressure
        consts[VC_DB], consts[VC_HYST] = p.dead_band, 0.5 * p.hysteresis
        return consts

    def set_params(self, params: ValveCylinderParams) -> None:
        """Swap the parameters mid-run (e.g. a fault: supply drop, leakage, friction), keeping the state.

        The constants are rebuilt in place (the compiled kernel is unchanged); the sub-step plan is redone
        at the next :meth:`step`. The state (spool, pressures, counters) is kept as it is.
        """
        consts = self._compile_params(params, self.sync_tolerance)
        self._c[:] = np.array(list(self._k) + consts, dtype=np.float64)
        self._dt = None
        self._fcache = (None, None, None)

    # -- state -----------------------------------------------------------------------------------
    @property
    def storage(self) -> tuple[np.ndarray, np.ndarray]:
        """(state, constants): the two float64 vectors one step works on in place
        (:func:`~hydrosim.core.hydraulics.kernel.step_entry`).

        The sample pipeline (:mod:`hydrosim.core.pipeline`) steps the cylinder through them; :meth:`plan` must
        have been called for the physics step first. Changing the parameters (:meth:`set_params`) rewrites
        the constants in place, so a holder of these vectors sees the change."""
        return self._s, self._c

    def use_storage(self, state: np.ndarray, consts: np.ndarray) -> None:
        """Move the state and constants into the given float64 vectors (e.g. rows of the pipeline's arrays);
        from then on this cylinder and their holder share them."""
        state[:] = self._s
        consts[:] = self._c
        self._s, self._c = state, consts
        kernel = self._run.func
        self._run = functools.partial(kernel, self._s, self._c)

    def plan(self, dt: float) -> None:
        """Prepare the sub-step plan for physics steps of ``dt`` s (done by :meth:`step` when dt changes)."""
        if dt != self._dt:
            self._set_plan(dt)

    @property
    def sync_tolerance(self) -> float:
        """Largest |y - y_predicted| (m) fed back as displacement; larger jumps re-synchronise silently."""
        return float(self._c[self._tol_slot])

    @sync_tolerance.setter
    def sync_tolerance(self, value: float) -> None:
        self._c[self._tol_slot] = float(value)

    def reset(self, y: float, v: float = 0.0, x_v: float | None = None, load_force: float = 0.0) -> Equilibrium:
        """Reset to the steady state at piston position y (m) and velocity v (m/s); zero the counters.

        With ``x_v`` None the spool is put at the offset holding ``load_force`` (N; with v != 0: the steady
        flow state delivering it) and the pressures at the matching equilibrium; with ``x_v`` given the
        spool is put there and the pressures settle for that spool (p1' = p2' = 0, any force). x_v' = 0.
        Returns the (x0, p1, p2) used.
        """
        p = self.params
        if x_v is None:
            eq = holding_equilibrium(p, y, load_force, v)
        else:
            p1, p2 = steady_pressures(p, self._k, float(x_v), v, y)
            eq = Equilibrium(float(x_v), p1, p2)
        s = self._s
        x0 = eq.x0
        if x_v is None and p.dead_band > 0.0 and x0 != 0.0:  # the spool that gives the holding opening
            x0 = x0 + math.copysign(p.dead_band, x0)
            if abs(x0) > p.spool_limit:
                raise ParamError("dead_band", f"expected a dead band that leaves the holding spool position inside "
                                              f"the spool range: |x0| + dead_band = {abs(eq.x0):.4g} + "
                                              f"{p.dead_band:g} = {abs(x0):.4g} > spool_limit {p.spool_limit:g}")
        s[VS_X], s[VS_W], s[VS_P1], s[VS_P2] = x0, 0.0, eq.p1, eq.p2
        s[VS_XP] = x0
        s[VS_STEPS] = s[VS_SAT] = s[VS_CAV] = s[VS_HITS] = 0.0
        s[VS_Y], s[VS_V], s[VS_XCMD] = float(y), float(v), x0
        s[VS_CONTACT] = 0.0 if 0.0 <= y <= p.stroke else 1.0
        s[VS_HAS_PRED] = s[VS_DIVERGED] = 0.0
        s[VS_FH] = self._a1 * eq.p1 - self._a2 * eq.p2
        self._refresh_flows()
        return eq

    def _refresh_flows(self) -> None:
        """After the state was set from outside the kernel: the valve flows, the outputs, no cached force."""
        s = self._s
        x, p1, p2 = float(s[VS_X]), float(s[VS_P1]), float(s[VS_P2])
        if self.params.hysteresis > 0.0:
            x = float(s[VS_XP])
        db = self.params.dead_band
        if db > 0.0:
            x = x - db if x > db else (x + db if x < -db else 0.0)
        qa, qb = valve_flows(self.params, x, p1, p2)
        s[VS_QA], s[VS_QB] = qa, qb
        self._fcache = (None, None, None)

    @property
    def state(self) -> tuple[float, float, float, float]:
        """(x_v, x_v', p1, p2)."""
        s = self._s
        return float(s[VS_X]), float(s[VS_W]), float(s[VS_P1]), float(s[VS_P2])

    def set_state(self, x_v: float, x_v_dot: float, p1: float, p2: float) -> None:
        """Set the hydraulic state (normalised, 1/s, Pa gauge, Pa gauge); the held force follows it."""
        s = self._s
        s[VS_X], s[VS_W], s[VS_P1], s[VS_P2] = float(x_v), float(x_v_dot), float(p1), float(p2)
        s[VS_FH] = self._a1 * float(p1) - self._a2 * float(p2)
        s[VS_HAS_PRED] = 0.0
        self._refresh_flows()

    @property
    def counts(self) -> EventCounts:
        """The event counters (a snapshot: read it again after further steps)."""
        s = self._s
        return EventCounts(int(s[VS_STEPS]), int(s[VS_SAT]), int(s[VS_CAV]), int(s[VS_HITS]))

    @counts.setter
    def counts(self, value: EventCounts) -> None:
        s = self._s
        s[VS_STEPS], s[VS_SAT] = float(value.steps), float(value.saturated_steps)
        s[VS_CAV], s[VS_HITS] = float(value.cavitation_steps), float(value.stop_hits)

    def _set_plan(self, dt: float) -> None:
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f"dt: expected a finite number > 0 s, got {dt!r}")
        n = substep_count(self.params, dt)
        if n > MAX_SUBSTEPS_PER_STEP:  # the loader refuses such a run first (its sub-step bound)
            raise ValueError(f"max_substep: {n:.3g} hydraulic sub-steps per physics step of {dt:g} s, expected at "
                             f"most {MAX_SUBSTEPS_PER_STEP:g} (max_substep {self.params.max_substep:g} s, stability "
                             f"bound {2.0 / lambda_bound(self.params):.3g} s)")
        h = dt / n
        s = self._s
        s[VS_N], s[VS_H] = float(n), h
        s[VS_F11], s[VS_F12], s[VS_F21], s[VS_F22] = spool_transition(self._wv, self._zv, h)
        self._dt = dt

    def step(self, dt: float, y: float, v: float, x_cmd: float) -> None:
        """Advance the hydraulic state over dt (s) with y (m), v (m/s) at the start of the step.

        The piston moves as y + v*tau inside the step; the command x_cmd (normalised) is clamped to
        +-spool_limit and held. Updates the event counters. The work is :func:`step_core` (compiled by
        numba when :attr:`jit`), which also evaluates :meth:`force` at this y, v and the valve flows.
        """
        if dt != self._dt:
            self._set_plan(dt)
        if x_cmd != x_cmd:
            raise ValueError(f"x_cmd: expected a number, got {x_cmd!r}")
        if self.jit:
            out = self._run(dt, y, v, x_cmd)
        else:  # numpy scalars warn where floats would not: the compiled path does not either
            with np.errstate(all="ignore"):
                out = self._run(dt, y, v, x_cmd)
        f = out[0]
        if f != f and self._s[VS_DIVERGED]:
            message = self.divergence()
            self._s[VS_DIVERGED] = 0.0
            raise ArithmeticError(message)
        self._fcache = (y, v, f)

    def divergence(self) -> str | None:
        """Why the last step diverged (the non-finite pressures it reached; the state is left as it was), or
        None. The sample pipeline reads it when its step of this cylinder reports a divergence."""
        s = self._s
        if not s[VS_DIVERGED]:
            return None
        return f"hydraulic state diverged (p1 = {float(s[VS_DP1])!r}, p2 = {float(s[VS_DP2])!r})"

    def resync(self) -> None:
        """Forget the predicted piston position (call after moving the piston outside the dynamics)."""
        self._s[VS_HAS_PRED] = 0.0

    # -- outputs ---------------------------------------------------------------------------------
    def force(self, y: float, v: float) -> float:
        """Force to apply over the physics step just advanced by :meth:`step`, N (positive extends).

        F = A1 p1 - A2 p2 - F_f(v) + F_stop(y, v), the hydraulic part with the pressures at the START of
        that step (held), friction and stop at the given y (m), v (m/s) (the start of the step too). With
        the host's semi-implicit Euler this is the consistent sampling: the oil column acts as a spring
        on y_n (no artificial damping; end-of-step pressures would add about k_h*dt, +5 % on the hydraulic
        damping of the elbow at 1 ms). A spool command reaches the force one physics step later.
        (:meth:`step` already evaluated it at its own y, v: that value is returned for those.)
        """
        fy, fv, f = self._fcache
        if y == fy and v == fv:
            return f
        return float(self._s[VS_FH]) - friction_force_at(v, *self._fric) + stop_force_at(y, v, *self.stop_force_at)

    @property
    def held_hydraulic_force(self) -> float:
        """A1 p1 - A2 p2 at the start of the last step (what :meth:`force` applies), N."""
        return float(self._s[VS_FH])

    def flows(self) -> tuple[float, float]:
        """Valve flows (Q_A, Q_B) into the chambers at the current spool and pressures, m^3/s."""
        return float(self._s[VS_QA]), float(self._s[VS_QB])

    def signals(self) -> dict[str, float | bool]:
        """Signals after the last :meth:`step` (friction and stop at its y, v).

        Keys: x_v, x_v_dot (1/s), x_cmd (as given), p1, p2 (Pa gauge), Q_A, Q_B (m^3/s, valve flows),
        friction_force, stop_force, hydraulic_force (A1 p1 - A2 p2 now), applied_force (what
        :meth:`force` returns), all N; cavitating (a chamber below ``cavitation_pressure`` absolute),
        spool_saturated (|x_cmd| > spool_limit).
        """
        x_v, x_v_dot, p1, p2 = self.state
        s = self._s
        y, v, x_cmd, fh = float(s[VS_Y]), float(s[VS_V]), float(s[VS_XCMD]), float(s[VS_FH])
        qa, qb = self.flows()
        ff = friction_force_at(v, *self._fric)
        fs = stop_force_at(y, v, *self.stop_force_at)
        pc = self._pcav
        return {
            "x_v": x_v,
            "x_v_dot": x_v_dot,
            "x_cmd": x_cmd,
            "p1": p1,
            "p2": p2,
            "Q_A": qa,
            "Q_B": qb,
            "friction_force": ff,
            "stop_force": fs,
            "hydraulic_force": self._a1 * p1 - self._a2 * p2,
            "applied_force": fh - ff + fs,
            "cavitating": p1 < pc or p2 < pc,
            "spool_saturated": abs(x_cmd) > self._lim,
        }
