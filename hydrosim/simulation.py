"""The Simulation: a compiled MuJoCo model, its actuators and per-joint controllers, run into a Trace.

How a run works (dm_control's explicit control step, Drake's explicit sample times):

- Every model is compiled first; only then is the run's control callback installed with
  ``mujoco.set_mjcb_control`` (compiling fails while a Python callback is installed), and it is removed
  when the run ends, also when it fails (:func:`control_callback`).
- Each joint's controller has its own period ``control_dt``, an integer multiple of the physics step.
  The trace has one row per *base* sample (the greatest common divisor of the periods). At each base
  sample the driver arms a flag and calls ``mj_step``; the callback's first call in that step (MuJoCo's
  forward pass at the sample instant, state x(t_k)) consumes the flag, measures the joints whose
  controller is due, updates those controllers exactly once, and stores their commands. Later calls of
  the callback (the remaining steps of the period, and RK4's three extra stage evaluations) only apply
  the held commands through the actuators (zero-order hold). So a stateful controller updates exactly once
  per period whatever the integrator.
- Disturbance torques (N m) are added at the joint through ``qfrc_applied``, held over each physics step
  (the callback picks the value of the step that contains the stage time).
- The row for sample k holds the state at t_k, the measurement, the reference, the command, the
  controller's signals after its update, and ``applied`` and ``qdd``: the joint torque MuJoCo's
  actuator produced and the joint acceleration in the physics step that starts at t_k
  (``qfrc_actuator`` and ``qacc`` after that step; for RK4, its last stage).
- A joint may also carry an observer (``[joints.<joint>.observer]``: the ``spo`` law), told the
  joint's commanded torque at each sample; its signals are logged as ``obs_<signal>``.
- A joint may carry faults (``[[joints.<joint>.faults]]``, :mod:`hydrosim.faults`): sensor faults
  transform the measurement at each of its samples, actuator and plant faults are switched on and off at
  their window edges before the row's physics step; their values are logged as ``fault_<i>_<kind>`` and
  ``faults_active``. A run with faults always takes the plain Python path.
- After every row the state is checked: a non-finite state or a MuJoCo instability warning stops the
  run as "diverged"; a controller that raises or returns a non-finite torque stops it as "failed".
  Either way the trace up to that sample is returned with its status and message.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable, Mapping
from functools import reduce

import mujoco
import numpy as np

import controllers as controllers_pkg
from controllers.base import Controller, KernelController

from .errors import RunError
from .faults import JointFaults, column_names
from .scenario import Scenario
from .trace import GeomSpec, Trace

_INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}
_GEOM_TYPES = {
    int(mujoco.mjtGeom.mjGEOM_PLANE): "plane",
    int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): "ellipsoid",
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
    int(mujoco.mjtGeom.mjGEOM_BOX): "box",
}
_UNSTABLE_WARNINGS = np.array([int(w) for w in (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                                                 mujoco.mjtWarning.mjWARN_BADCTRL, mujoco.mjtWarning.mjWARN_BADQACC)])
BASE_SIGNALS = ("q", "qd", "qdd", "ref", "ref_d", "ref_dd", "error", "y", "u", "applied", "disturbance")
OBSERVER_PREFIX = "obs_"


@contextlib.contextmanager
def control_callback(fn: Callable):
    """Install ``fn`` as MuJoCo's (process-global) control callback for the ``with`` block only."""
    if mujoco.get_mjcb_control() is not None:
        raise RuntimeError("a MuJoCo control callback is already installed (is another run active?)")
    mujoco.set_mjcb_control(fn)
    try:
        yield
    finally:
        mujoco.set_mjcb_control(None)


def build_model(scenario: Scenario) -> mujoco.MjModel:
    """Compile the scenario's plant with its actuators, physics step and integrator."""
    spec = scenario.plant.build_spec(dict(scenario.plant_params))
    spec.option.timestep = scenario.physics_dt
    spec.option.integrator = _INTEGRATORS[scenario.integrator]
    for joint in scenario.joints:
        joint.actuator.add_to_spec(spec)
    return spec.compile()


def model_geometry(model: mujoco.MjModel) -> tuple[GeomSpec, ...]:
    """The model's visual geoms (planes, primitives) in their bodies' frames."""
    out = []
    for g in range(model.ngeom):
        kind = _GEOM_TYPES.get(int(model.geom_type[g]))
        if kind is None:
            continue
        mat = model.geom_matid[g]
        rgba = model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g]
        body = model.body(model.geom_bodyid[g]).name or "world"
        out.append(GeomSpec(model.geom(g).name or f"geom{g}", body, kind,
                            tuple(float(x) for x in model.geom_size[g]), tuple(float(x) for x in model.geom_pos[g]),
                            tuple(float(x) for x in model.geom_quat[g]), tuple(float(x) for x in rgba)))
    return tuple(out)


class Simulation:
    """One run of a scenario. ``controllers`` may replace a joint's controller by an object."""

    def __init__(self, scenario: Scenario, controllers: Mapping[str, Controller] | None = None):
        self.scenario = scenario
        self.model = build_model(scenario)
        self.data = mujoco.MjData(self.model)
        self.geometry = model_geometry(self.model)  # static: computed once, shared by every trace chunk
        self.controllers: dict[str, Controller] = {}
        for j in scenario.joints:
            given = (controllers or {}).get(j.name)
            self.controllers[j.name] = given if given is not None else j.controller_cls(j.gains, j.control_dt)
        self.observers: dict[str, Controller] = {}
        for j in scenario.joints:
            if j.observer_gains is not None:
                self.observers[j.name] = controllers_pkg.REGISTRY["spo"](j.observer_gains, j.control_dt)
        self.controller_names = {
            j.name: (j.controller if (controllers or {}).get(j.name) is None
                     else getattr(self.controllers[j.name], "name", type(self.controllers[j.name]).__name__))
            for j in scenario.joints
        }
        # the scenario's actuators are immutable data: each run binds fresh instances (they may hold state)
        self.actuators = {j.name: j.actuator.fresh() for j in scenario.joints}
        for a in self.actuators.values():
            a.bind(self.model, self.data)
        self._dof = {j.name: int(self.model.jnt_dofadr[self.model.joint(j.name).id]) for j in scenario.joints}
        self._qadr = {j.name: int(self.model.jnt_qposadr[self.model.joint(j.name).id]) for j in scenario.joints}
        # fault runtimes (hydrosim.faults) of the joints that have faults
        self.faults: dict[str, JointFaults] = {
            j.name: JointFaults(j.faults, seed=scenario.seed, joint_index=i, model=self.model,
                                actuator=self.actuators[j.name], controller=self.controllers[j.name],
                                dof=self._dof[j.name])
            for i, j in enumerate(scenario.joints) if j.faults}
        self.wall_time_s = 0.0
        self.interrupt: BaseException | None = None  # the KeyboardInterrupt that stopped the last run

    def warnings(self) -> list[str]:
        """Conditions of the paper the joints' gains break, as ``"<joint>: <warning>"``."""
        return [f"{j}: {w}" for j, c in self.controllers.items() for w in c.warnings()]

    def _reset(self) -> None:
        m, d, sc = self.model, self.data, self.scenario
        mujoco.mj_resetData(m, d)
        if sc.plant.keyframe is not None and m.nkey > 0:
            mujoco.mj_resetDataKeyframe(m, d, m.key(sc.plant.keyframe).id)
        for j in sc.joints:
            d.qpos[self._qadr[j.name]] = j.initial_q
            d.qvel[self._dof[j.name]] = j.initial_qd
        d.time = 0.0
        mujoco.mj_forward(m, d)
        for j in sc.joints:
            self.controllers[j.name].reset(0.0, j.initial_q, j.initial_qd)
            if j.name in self.observers:
                self.observers[j.name].reset(0.0, j.initial_q, j.initial_qd)

    def fast_path_available(self) -> bool:
        """True when the run can use the compiled sample loop (:mod:`hydrosim.fastloop`)."""
        from .actuators import ServoMotorActuator, TorqueActuator
        from .fastloop import AVAILABLE

        if not AVAILABLE or self.observers or any(j.faults for j in self.scenario.joints):
            return False
        for j in self.scenario.joints:
            c, a = self.controllers[j.name], self.actuators[j.name]
            if not (isinstance(c, KernelController) and type(c).kernel >= 0
                    and type(c).__module__.startswith("controllers.")):
                return False
            if not (type(a) is TorqueActuator or (type(a) is ServoMotorActuator and not a.stateful)):
                return False
        return True

    def run(self, on_chunk: Callable[[Trace], None] | None = None, chunk_s: float = 0.5,
            fast: bool | None = None) -> Trace:
        """Run the scenario to its end (or its first failure) and return the Trace.

        ``on_chunk`` (optional) receives the rows of each ``chunk_s`` seconds of simulated time once they
        are complete (e.g. to stream them live); it runs between steps, never inside the step loop.
        ``fast``: use the compiled sample loop (None: whenever it applies, see :meth:`fast_path_available`;
        False: always the plain Python path). Both give the same trace.
        """
        sc, m, d = self.scenario, self.model, self.data
        for f in self.faults.values():
            f.reset()  # revert what an earlier run left switched on
        self._reset()
        dt = sc.physics_dt
        joints = sc.joints
        nj = len(joints)
        base = reduce(math.gcd, (j.steps_per_sample for j in joints))
        n_rows = max(1, int(round(sc.duration / (base * dt))))
        n_steps = n_rows * base
        t = np.arange(n_rows) * (base * dt)
        t_steps = np.arange(n_steps) * dt

        refs = [j.reference.value(t) for j in joints]
        dist_steps = [None if j.disturbance.kind == "constant" else j.disturbance.value(t_steps)[0] for j in joints]
        dist_const = [j.disturbance.value(0.0)[0] if dist_steps[i] is None else 0.0 for i, j in enumerate(joints)]
        every = [j.steps_per_sample // base for j in joints]
        rngs = [np.random.default_rng([sc.seed, i]) for i in range(nj)]
        noise = [rngs[i].normal(0.0, j.sensor.noise_sd, n_rows // every[i] + 1) if j.sensor.noise_sd > 0 else None
                 for i, j in enumerate(joints)]

        ctrls = [self.controllers[j.name] for j in joints]
        observers = [self.observers.get(j.name) for j in joints]
        acts = [self.actuators[j.name] for j in joints]
        for a in acts:
            a.reset(m, d)
        # Per joint, the row values are appended to flat Python lists (cheap in the loop) and turned into
        # numpy columns at the end: "lane" k holds q, qd, y, u, then the controller's and the observer's
        # signals in their declared order; "phys" holds applied, qdd and the actuator's signals.
        lane_names = [("q", "qd", "y", "u") + tuple(c.signal_names)
                      + tuple(OBSERVER_PREFIX + n for n in (o.signal_names if o is not None else ()))
                      + column_names(j.faults)
                      for c, o, j in zip(ctrls, observers, joints, strict=True)]
        fault_rt = [self.faults.get(j.name) for j in joints]
        fault_list = [f for f in fault_rt if f is not None]
        phys_names = [("applied", "qdd") + tuple(a.signal_names) for a in acts]
        lanes = [[] for _ in joints]
        phys = [[] for _ in joints]
        last = [None] * nj  # the last sample's (y, u, signals...) of each joint, for the hold between samples
        n_sig = [len(c.signal_names) for c in ctrls]
        body_pos = np.zeros((n_rows, m.nbody - 1, 3))
        body_quat = np.zeros((n_rows, m.nbody - 1, 4))
        xpos, xquat = d.xpos, d.xquat
        qpos, qvel = d.qpos, d.qvel

        qadr = [self._qadr[j.name] for j in joints]
        dofs = [self._dof[j.name] for j in joints]
        dof_index = np.array(dofs)
        per_step_acts = [(i, acts[i]) for i in range(nj) if acts[i].per_step]
        stateful_acts = [acts[i] for i in range(nj) if acts[i].stateful]
        quant = [j.sensor.quantization for j in joints]
        tl = t.tolist()
        ref_lists = [(r[0].tolist(), r[1].tolist(), r[2].tolist()) for r in refs]
        noise_lists = [n.tolist() if n is not None else None for n in noise]
        held = [0.0] * nj
        state = {"row": -1, "failure": None, "new_step": False}
        varying = [(dofs[i], dist_steps[i]) for i in range(nj) if dist_steps[i] is not None]
        for i in range(nj):
            if dist_steps[i] is None:
                d.qfrc_applied[dofs[i]] = dist_const[i]
        names = [self.controller_names[j.name] for j in joints]
        use_fast = self.fast_path_available() if fast is None else (fast and self.fast_path_available())
        self.used_fast_path = use_fast

        def sample(k: int) -> None:
            tk = tl[k]
            for i in range(nj):
                q, qd = qpos[qadr[i]], qvel[dofs[i]]
                if k % every[i]:
                    lanes[i].append(q)
                    lanes[i].append(qd)
                    lanes[i].extend(last[i])
                    continue
                y = q
                if noise_lists[i] is not None:
                    y += noise_lists[i][k // every[i]]
                if quant[i] > 0:
                    y = quant[i] * round(y / quant[i])
                fr = fault_rt[i]
                if fr is not None:
                    y = fr.measure(tk, y)
                rx, rxd, rxdd = ref_lists[i]
                x, xd, xdd = rx[k], rxd[k], rxdd[k]
                ctrl = ctrls[i]
                try:
                    u = float(ctrl.update(tk, float(y), x, xd, xdd, float(qd)))
                except Exception as exc:  # a user's controller may raise anything
                    raise RunError("failed", joints[i].name, tk,
                                   f"controller {names[i]} raised {type(exc).__name__}: {exc}") from exc
                if not math.isfinite(u):
                    raise RunError("failed", joints[i].name, tk, f"controller returned a torque of {u}")
                ua = u if fr is None else fr.command(u)
                held[i] = ua
                values = tuple(ctrl.signals.values())
                if len(values) != n_sig[i]:
                    raise RunError("failed", joints[i].name, tk, f"controller {names[i]} changed its signal names")
                row = (y, u) + values
                obs = observers[i]
                if obs is not None:
                    obs.observe(u)
                    obs.update(tk, float(y), x, xd, xdd, float(qd))
                    row += tuple(obs.signals.values())
                if fr is not None:
                    row += fr.values(tk)
                last[i] = row
                lanes[i].append(q)
                lanes[i].append(qd)
                lanes[i].extend(row)
                acts[i].apply(m, d, ua)
            body_pos[k] = xpos[1:]
            body_quat[k] = xquat[1:]

        phys_block = None
        if use_fast:
            # applied and qdd of every joint per row, gathered by two np.take calls; phys[i] are views
            phys_block = np.zeros((n_rows, 2, nj))
            for i in range(nj):
                phys[i] = phys_block[:, :, i]
            sample = self._fast_sample(joints, acts, ctrls, lanes, lane_names, refs, noise, every, quant, qadr,
                                       dofs, n_rows, body_pos, body_quat, held, tl, names, phys_block, base == 1)

        def callback(model, data) -> None:
            k = state["row"]
            if k >= 0:
                state["row"] = -1
                try:
                    sample(k)
                except RunError as exc:
                    state["failure"] = exc
                    raise
            if state["new_step"]:
                # the first call of a physics step (after the sample's commands): stateful actuators read
                # the state at the start of the step and set the force they hold over it
                state["new_step"] = False
                for a in stateful_acts:
                    a.begin_step(model, data)
            for i, a in per_step_acts:
                a.apply(model, data, held[i])
            if varying:
                s = min(int(data.time / dt + 1e-6), n_steps - 1)
                for dof, arr in varying:
                    data.qfrc_applied[dof] = arr[s]

        warnings = d.warning.number  # a live view of MuJoCo's warning counters
        w_pos, w_vel, w_ctrl, w_acc = (int(w) for w in _UNSTABLE_WARNINGS)
        qfrc_actuator, qacc = d.qfrc_actuator, d.qacc
        take_applied, take_qdd = qfrc_actuator.take, qacc.take
        done = 0
        status, message = "complete", ""
        next_chunk = max(1, int(round(chunk_s / (base * dt))))
        chunk_start = 0
        converted = []  # per chunk, the rows' arrays per joint (see _blocks)
        step = mujoco.mj_step
        t0 = time.perf_counter()
        try:
            with control_callback(callback):
                for k in range(n_rows):
                    state["row"] = k
                    state["new_step"] = True
                    for f in fault_list:  # actuator and plant faults switch at their window edges
                        f.edges(tl[k])
                    try:
                        step(m, d, 1)
                    except Exception:
                        if state["failure"] is not None:
                            raise state["failure"] from None
                        raise
                    if use_fast:  # ideal actuators: no signals of their own
                        if base > 1:  # else the compiled sample of the next row records this one
                            take_applied(dof_index, out=phys_block[k, 0])
                            take_qdd(dof_index, out=phys_block[k, 1])
                    else:
                        applied = qfrc_actuator[dof_index].tolist()
                        acc = qacc[dof_index].tolist()
                        for i in range(nj):
                            p = phys[i]
                            p.append(applied[i])
                            p.append(acc[i])
                            p.extend(acts[i].sample_values())
                    if stateful_acts:
                        # actuator state advanced over each physics step (force held over the step)
                        for a in stateful_acts:
                            a.advance(dt)
                        for _ in range(base - 1):
                            state["new_step"] = True
                            step(m, d, 1)
                            for a in stateful_acts:
                                a.advance(dt)
                    elif base > 1:
                        step(m, d, base - 1)
                    done = k + 1
                    # MuJoCo resets a state that became non-finite or huge, and counts a warning
                    if warnings[w_pos] or warnings[w_vel] or warnings[w_ctrl] or warnings[w_acc]:
                        bad = [w for w in _UNSTABLE_WARNINGS if warnings[w] > 0]
                        worst = max(range(nj), key=lambda i: abs(d.qvel[dofs[i]]) if np.isfinite(d.qvel[dofs[i]])
                                    else math.inf)
                        raise RunError("diverged", joints[worst].name, float(d.time),
                                       f"MuJoCo warning {mujoco.mjtWarning(bad[0]).name}")
                    if on_chunk is not None and done - chunk_start >= next_chunk:
                        if use_fast and base == 1:  # the row's applied/qdd, else recorded by the next sample
                            take_applied(dof_index, out=phys_block[k, 0])
                            take_qdd(dof_index, out=phys_block[k, 1])
                        blocks = self._blocks(lanes, lane_names, phys, phys_names, chunk_start, done)
                        converted.append(blocks)
                        on_chunk(self._trace(t, refs, blocks, lane_names, phys_names, body_pos, body_quat,
                                             chunk_start, done, "partial", ""))
                        chunk_start = done
        except RunError as exc:
            status, message = exc.status, str(exc)
            # the failing sample's row is incomplete: keep the rows before it
            done = min(done, int(np.searchsorted(t, exc.time - 1e-12)))
        except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM through hydrosim.interrupts
            from .interrupts import signal_name

            status, message = "partial", f"interrupted by {signal_name(exc)} at t = {done * base * dt:.6g} s"
            self.interrupt = exc
        finally:
            self.wall_time_s = time.perf_counter() - t0
        if use_fast:
            sample.finish()
            if base == 1 and done > 0:  # the last row: no next sample recorded it
                take_applied(dof_index, out=phys_block[done - 1, 0])
                take_qdd(dof_index, out=phys_block[done - 1, 1])
        blocks = self._blocks(lanes, lane_names, phys, phys_names, chunk_start, max(done, chunk_start))
        if converted:  # the rows already converted for the chunks are not converted again
            blocks = [tuple(np.concatenate([c[i][side] for c in converted] + [blocks[i][side]])[:done]
                            for side in (0, 1)) for i in range(nj)]
        trace = self._trace(t, refs, blocks, lane_names, phys_names, body_pos, body_quat, 0, done, status,
                            message)
        if on_chunk is not None and done > chunk_start:
            on_chunk(trace.rows(chunk_start, done))
        return trace

    def _fast_sample(self, joints, acts, ctrls, lanes, lane_names, refs, noise, every, quant, qadr, dofs, n_rows,
                     body_pos, body_quat, held, tl, names, phys_block, record_prev):
        """The compiled sample function of the fast path; fills ``lanes`` with preallocated arrays."""
        from .actuators import ServoMotorActuator
        from .fastloop import sample_all

        d = self.data
        nj = len(joints)
        width = max(len(n) for n in lane_names)
        nsig = [len(c.signal_names) for c in ctrls]
        rows = np.zeros((nj, n_rows, width))
        for i in range(nj):
            lanes[i] = rows[i]  # views: the trace is read from them
        ispec = np.array([(type(c).kernel, qadr[i], dofs[i], every[i], acts[i]._id, nsig[i])
                          for i, c in enumerate(ctrls)], dtype=np.int64)
        fspec = np.array([(quant[i], acts[i].params["limit"] if isinstance(acts[i], ServoMotorActuator)
                           and acts[i].params["limit"] is not None else math.inf) for i in range(nj)])
        refs3 = np.ascontiguousarray(np.array([[r[0], r[1], r[2]] for r in refs], dtype=float))
        n_noise = max(n_rows // e + 1 for e in every)
        noise2 = np.zeros((nj, n_noise))
        for i in range(nj):
            if noise[i] is not None:
                noise2[i, : len(noise[i])] = noise[i]
        width_p = max(1, max(c._p.size for c in ctrls))
        width_x = max(1, max(c._x.size for c in ctrls))
        width_s = max(1, max(nsig))
        P, X, SIG = np.zeros((nj, width_p)), np.zeros((nj, width_x)), np.zeros((nj, width_s))
        for i, c in enumerate(ctrls):
            P[i, : c._p.size], X[i, : c._x.size], SIG[i, : nsig[i]] = c._p, c._x, c._sig
        held_arr = np.zeros(nj)
        qpos, qvel, ctrl, xpos, xquat = d.qpos, d.qvel, d.ctrl, d.xpos, d.xquat
        qfrc_actuator, qacc = d.qfrc_actuator, d.qacc
        prev = 1 if record_prev else 0

        def fast_sample(k: int) -> None:
            bad = sample_all(k, tl[k], qpos, qvel, ctrl, ispec, fspec, refs3, noise2, P, X, SIG, rows, held_arr,
                             xpos, xquat, body_pos, body_quat, qfrc_actuator, qacc, phys_block, prev)
            if bad:
                i = bad - 1
                raise RunError("failed", joints[i].name, tl[k], f"controller {names[i]} returned a non-finite torque")

        def finish() -> None:
            # hand the laws' final state and signals back to the controller objects
            for i, c in enumerate(ctrls):
                c._x[:] = X[i, : c._x.size]
                c._sig[:] = SIG[i, : nsig[i]]
            held[:] = held_arr.tolist()

        fast_sample.finish = finish
        return fast_sample

    @staticmethod
    def _blocks(lanes, lane_names, phys, phys_names, start, stop) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per joint, the rows [start, stop) of its lane and phys values as 2D arrays (rows x signals)."""
        out = []
        for i in range(len(lanes)):
            width, pwidth = len(lane_names[i]), len(phys_names[i])
            if isinstance(lanes[i], np.ndarray):  # the fast path's preallocated rows (views)
                lane = lanes[i][start:stop, :width]
            else:
                lane = np.array(lanes[i][start * width: stop * width], dtype=float).reshape(-1, width)
            if isinstance(phys[i], np.ndarray):
                ph = phys[i][start:stop]
            else:
                ph = np.array(phys[i][start * pwidth: stop * pwidth], dtype=float).reshape(-1, pwidth)
            out.append((lane, ph))
        return out

    def _trace(self, t, refs, blocks, lane_names, phys_names, body_pos, body_quat, start, stop, status,
               message) -> Trace:
        """The rows [start, stop) as a Trace, from their :meth:`_blocks`; columns in the order of
        BASE_SIGNALS then each joint's own."""
        sc, m = self.scenario, self.model
        out = {}
        for i, j in enumerate(sc.joints):
            lane, ph = blocks[i]
            given = {name: lane[:, c] for c, name in enumerate(lane_names[i])}
            given.update({name: ph[:, c] for c, name in enumerate(phys_names[i])})
            x, xd, xdd = (r[start:stop] for r in refs[i])
            given.update(ref=x, ref_d=xd, ref_dd=xdd, error=given["q"] - x,
                         disturbance=j.disturbance.value(t[start:stop])[0])
            for name in BASE_SIGNALS:
                out[f"{j.name}/{name}"] = np.ascontiguousarray(given.pop(name))
            own = [n for n in lane_names[i][4:]] + [n for n in phys_names[i][2:]]
            for name in own:
                out[f"{j.name}/{name}"] = np.ascontiguousarray(given[name])
        return Trace(
            scenario=sc.name, t=t[start:stop].copy(), columns=out, joints=sc.joint_names,
            controllers=dict(self.controller_names),
            body_names=tuple(m.body(b).name for b in range(1, m.nbody)),
            body_pos=body_pos[start:stop].copy(), body_quat=body_quat[start:stop].copy(),
            geometry=self.geometry, status=status, message=message, warnings=tuple(self.warnings()),
            events={name: a.events() for name, a in self.actuators.items() if a.events()},
        )


def run(scenario: Scenario, controllers: Mapping[str, Controller] | None = None, **kwargs) -> Trace:
    """Build a :class:`Simulation` for ``scenario`` and run it."""
    return Simulation(scenario, controllers).run(**kwargs)
