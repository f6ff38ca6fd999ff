"""The Simulation: a compiled MuJoCo model, its actuators and per-joint controllers, run into a Trace.

How a run works (dm_control's explicit control step, Drake's explicit sample times):

- Each joint's controller has its own period ``control_dt``, an integer multiple of the physics step.
  The trace has one row per *base* sample (the greatest common divisor of the periods); a joint's
  controller updates at its own samples and its command is held in between (zero-order hold), exactly
  once per period whatever the integrator.
- Every row runs through the one sample pipeline (:mod:`hydrosim.core.pipeline`): sensors and sensor faults,
  the bundled laws, an attached observer, the actuators, disturbances and the physics steps, compiled
  when numba is there. A controller object that is not a bundled law (a user's class) is called from
  Python at its samples, with the same measurement and the same actuators around it.
- Disturbance torques (N m) are added at the joint through ``qfrc_applied``, held over each physics step.
- The row for sample k holds the state at t_k, the measurement, the reference, the command, the
  controller's signals after its update, and ``applied`` and ``qdd``: the joint torque MuJoCo's
  actuator produced and the joint acceleration in the physics step that starts at t_k.
- A joint may also carry an observer (``[joints.<joint>.observer]``: the ``spo`` law), told the
  joint's commanded torque at each sample; its signals are logged as ``obs_<signal>``.
- A joint may carry faults (``[[joints.<joint>.faults]]``, :mod:`hydrosim.core.faults`): sensor faults and the
  torque limit act in the pipeline at each sample; actuator and plant faults are switched on and off at
  their window edges, between rows. Their values are logged as ``fault_<i>_<kind>`` and ``faults_active``.
- After every row the state is checked: a MuJoCo instability warning (a non-finite or huge state) or a
  diverged valve stops the run as "diverged"; a controller that raises or returns a non-finite torque
  stops it as "failed". Either way the trace up to that sample is returned with its status and message.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from functools import reduce

import mujoco
import numpy as np

import controllers as controllers_pkg
from controllers import kernels
from controllers.base import Controller, KernelController
from hydrosim.core import model_cache
from hydrosim.core import pipeline as pl
from hydrosim.core.actuators import base as actuator_base
from hydrosim.core.faults import JointFaults, column_names, pipeline_rows
from hydrosim.core.hydraulics import circuit as hc
from hydrosim.core.hydraulics import coupling, substep_count
from hydrosim.core.model_cache import build_model  # a copy of the compiled model (hydrosim.core.model_cache)
from hydrosim.core.scenario import Scenario, power_unit_substeps
from hydrosim.core.timer import timer_off
from hydrosim.errors import InputError, RunError
from hydrosim.interrupts import deferred_signals, interruptible, signal_name
from hydrosim.outputs.trace import GeomSpec, Trace

_GEOM_TYPES = {
    int(mujoco.mjtGeom.mjGEOM_PLANE): "plane",
    int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): "ellipsoid",
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
    int(mujoco.mjtGeom.mjGEOM_BOX): "box",
}
BASE_SIGNALS = ("q", "qd", "qdd", "ref", "ref_d", "ref_dd", "error", "y", "u", "applied", "disturbance")
OBSERVER_PREFIX = "obs_"
#: rows per call of the compiled loop at most (a Ctrl-C is seen between calls: every ~5,000 physics steps)
_SEGMENT_ROWS = 5000
#: hydraulic sub-steps per call at most (fewer rows when the valves take many sub-steps a physics step, so
#: that a signal is seen soon whatever the sub-step count)
_SEGMENT_SUBSTEPS = 200_000


def model_geometry(model: mujoco.MjModel) -> tuple[GeomSpec, ...]:
    """The model's visual geoms (planes, primitives) in their bodies' frames, then (for the recording's 3D
    view) each spatial tendon between sites, and each camera:

    - a tendon: ``GeomSpec(tendon name, "world", "tendon", size=(length range low, high, width) m, pos 0,
      quat identity, rgba)`` followed by one ``GeomSpec("<tendon>/<site>", <site's body>, "site", site size,
      site position and orientation in its body's frame, site rgba)`` per site on its path, in path order
      (the hydraulic cylinders run from ``*_cyl_base`` to ``*_cyl_rod``);
    - a camera: ``GeomSpec(camera name, <its body>, "camera", size=(fovy deg, 0, 0), pos, quat)`` in its body's
      frame (MuJoCo's camera looks along its local -z, y up).
    """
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
    out.extend(_tendon_geometry(model))
    for c in range(model.ncam):
        out.append(GeomSpec(model.cam(c).name or f"camera{c}", model.body(model.cam_bodyid[c]).name or "world",
                            "camera", (float(model.cam_fovy[c]), 0.0, 0.0), tuple(float(x) for x in model.cam_pos[c]),
                            tuple(float(x) for x in model.cam_quat[c]), (1.0, 1.0, 1.0, 1.0)))
    return tuple(out)


def _tendon_geometry(model: mujoco.MjModel) -> list[GeomSpec]:
    """Spatial tendons made only of sites, with their sites (see :func:`model_geometry`)."""
    out = []
    for t in range(model.ntendon):
        adr, num = int(model.tendon_adr[t]), int(model.tendon_num[t])
        if num < 2 or any(int(model.wrap_type[w]) != int(mujoco.mjtWrap.mjWRAP_SITE) for w in range(adr, adr + num)):
            continue
        name = model.tendon(t).name or f"tendon{t}"
        lo, hi = (float(x) for x in model.tendon_range[t])
        out.append(GeomSpec(name, "world", "tendon", (lo, hi, float(model.tendon_width[t])), (0.0, 0.0, 0.0),
                            (1.0, 0.0, 0.0, 0.0), tuple(float(x) for x in model.tendon_rgba[t])))
        for w in range(adr, adr + num):
            s = int(model.wrap_objid[w])
            out.append(GeomSpec(f"{name}/{model.site(s).name or f'site{s}'}",
                                model.body(model.site_bodyid[s]).name or "world", "site",
                                tuple(float(x) for x in model.site_size[s]),
                                tuple(float(x) for x in model.site_pos[s]),
                                tuple(float(x) for x in model.site_quat[s]),
                                tuple(float(x) for x in model.site_rgba[s])))
    return out


def compiled_law(controller: Controller) -> int | None:
    """The pipeline's law identifier of a bundled law object, or None for Python code (the object's
    ``update`` is called at each of its samples): a :class:`KernelController` whose class names a law of
    :data:`controllers.kernels.LAWS` and does not override the ``update`` of the class that declares it."""
    if not isinstance(controller, KernelController):
        return None
    mro = type(controller).__mro__
    owner = next((c for c in mro if "kernel" in c.__dict__), None)
    if owner is None or owner.__dict__["kernel"] not in kernels.LAWS:
        return None
    for c in mro:
        if c is owner:
            break
        if "update" in c.__dict__:
            return None
    if owner.update is not type(controller).update:
        return None
    return kernels.LAWS[owner.__dict__["kernel"]]


def _build_controller(joint, source: str) -> Controller:
    """``cls(gains, dt)`` of the joint's controller; a user's class that fails there is bad input."""
    try:
        return joint.controller_cls(joint.gains, joint.control_dt)
    except Exception as exc:  # a user's class may raise anything
        raise InputError(source, f"joints.{joint.name}.controller",
                         f"cannot build controller {joint.controller}: {type(exc).__name__}: {exc}") from None


class Simulation:
    """One run of a scenario. ``controllers`` may replace a joint's controller by an object.

    ``model``: a compiled model of this scenario to run on instead of a copy of its own (read, never written:
    :mod:`hydrosim.core.batch` shares one between worlds whose faults leave the model alone)."""

    def __init__(self, scenario: Scenario, controllers: Mapping[str, Controller] | None = None, *,
                 model: mujoco.MjModel | None = None):
        self.scenario = scenario
        given = dict(controllers or {})
        for name, obj in given.items():
            joint = scenario.joint(name)  # KeyError for an unknown joint
            dt = getattr(obj, "dt", None)
            if dt is not None and not math.isclose(float(dt), joint.control_dt, rel_tol=1e-9, abs_tol=0.0):
                raise InputError("controllers", f"controllers.{name}.dt",
                                 f"expected the joint's control_dt ({joint.control_dt:g} s), got {float(dt):g} s")
        self.model = build_model(scenario) if model is None else model
        self.data = mujoco.MjData(self.model)
        # static: computed once per compiled model (hydrosim.core.model_cache), shared by every trace chunk
        self.geometry = model_cache.derived(scenario, "geometry", model_geometry)
        self.controllers: dict[str, Controller] = {
            j.name: given[j.name] if j.name in given else _build_controller(j, scenario.source)
            for j in scenario.joints}
        self.observers: dict[str, Controller] = {
            j.name: controllers_pkg.REGISTRY["spo"](j.observer_gains, j.control_dt)
            for j in scenario.joints if j.observer_gains is not None}
        self.controller_names = {
            j.name: (j.controller if j.name not in given
                     else getattr(given[j.name], "name", type(given[j.name]).__name__))
            for j in scenario.joints}
        # the scenario's actuators are immutable data: each run binds fresh instances (they may hold state)
        self.actuators = {j.name: j.actuator.fresh() for j in scenario.joints}
        for a in self.actuators.values():
            try:
                a.bind(self.model, self.data)
            except InputError as exc:  # parameters the actuator cannot work with: name the scenario's file
                raise InputError(exc.source or scenario.source, exc.key, exc.expected) from None
        self._dof = {j.name: int(self.model.jnt_dofadr[self.model.joint(j.name).id]) for j in scenario.joints}
        self._qadr = {j.name: int(self.model.jnt_qposadr[self.model.joint(j.name).id]) for j in scenario.joints}
        self.faults: dict[str, JointFaults] = {
            j.name: JointFaults(j.faults, model=self.model, actuator=self.actuators[j.name],
                                controller=self.controllers[j.name], dof=self._dof[j.name])
            for j in scenario.joints if j.faults}
        self.compiled = pl.JIT  # True when the pipeline runs compiled (numba)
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
        self.reset_error = None
        for j in sc.joints:
            try:
                self.controllers[j.name].reset(0.0, j.initial_q, j.initial_qd)
                if j.name in self.observers:
                    self.observers[j.name].reset(0.0, j.initial_q, j.initial_qd)
            except (Exception, SystemExit) as exc:  # a user's controller may raise anything: the run fails at t = 0
                if self.reset_error is None:
                    self.reset_error = RunError("failed", j.name, 0.0, f"controller {self.controller_names[j.name]} "
                                                                       f"raised in reset: {type(exc).__name__}: {exc}")

    # -- the run ---------------------------------------------------------------------------------------
    def run(self, on_chunk: Callable[[Trace], None] | None = None, chunk_s: float = 0.5,
            progress: Callable[[float], None] | None = None) -> Trace:
        """Run the scenario to its end (or its first failure) and return the Trace.

        ``on_chunk`` (optional) receives the rows of each ``chunk_s`` seconds of simulated time once they
        are complete (e.g. to stream them live); it runs between rows, never inside the compiled loop.
        ``progress`` (optional) is told the simulated time reached (s) after each segment of rows.
        """
        with deferred_signals():  # only the loop itself may be interrupted (the trace is assembled whole)
            run = self.start(on_chunk=on_chunk, chunk_s=chunk_s, progress=progress)
            run.advance()
            return run.finish()

    def start(self, *, external: tuple[str, ...] = (), on_chunk: Callable[[Trace], None] | None = None,
              chunk_s: float = 0.5, progress: Callable[[float], None] | None = None) -> Run:
        """Reset and start a run, to be advanced by :meth:`Run.advance` (what :meth:`run` does in one go).

        ``external``: joints whose command comes from outside (:mod:`hydrosim.session`): the run stops at
        each of their samples, measured, until :meth:`Run.command` gives their commands.
        """
        if mujoco.get_mjcb_control() is not None:
            raise RuntimeError("a MuJoCo control callback is installed: hydrosim runs its own control step "
                               "(between mj_step1 and mj_step2) and would call it at every step; remove it first")
        self.interrupt = None
        for f in self.faults.values():
            f.reset()  # revert what an earlier run left switched on
        self._reset()
        prog = Program(self, external=tuple(external))
        self.program = prog
        run = Run(self, prog, on_chunk, chunk_s, progress)
        if self.reset_error is not None:  # no row can be run: the run is "failed" at t = 0 with no rows
            run.stop(self.reset_error.status, str(self.reset_error))
        return run

    def _python_laws(self, prog: Program, k: int) -> None:
        """Row k is measured: call the Python controllers that are due, hand their commands to the pipeline."""
        tk = float(prog.t[k])
        for i, j in prog.python_joints:
            if k % prog.every[i]:
                continue
            ctrl = self.controllers[j.name]
            y = float(prog.ST[i, pl.S_Y])
            qd = float(self.data.qvel[self._dof[j.name]])
            x, xd, xdd = (float(v) for v in prog.REF[i, :, k])
            name = self.controller_names[j.name]
            try:
                u = float(ctrl.update(tk, y, x, xd, xdd, qd))
            except (Exception, SystemExit) as exc:  # a user's controller may raise anything, sys.exit included
                raise RunError("failed", j.name, tk, f"controller {name} raised {type(exc).__name__}: {exc}") from exc
            if not math.isfinite(u):
                raise RunError("failed", j.name, tk, f"controller {name} returned a torque of {u}")
            values = tuple(ctrl.signals.values())
            if len(values) != prog.n_signals[i]:
                raise RunError("failed", j.name, tk, f"controller {name} changed its signal names")
            prog.LANE[i, 4: 4 + len(values), k] = values
            prog.ST[i, pl.S_UEXT] = u


class Run:
    """One run of a :class:`Simulation` in progress: the driver of the compiled pipeline.

    :meth:`advance` runs rows until the end, a failure, or a sample of an external joint (then
    :attr:`waiting` is true, the measurement is in :meth:`measurement`, and :meth:`command` hands the
    commands in); Python controllers of the scenario are called on the way; actuator and plant faults are
    switched at their edges. :meth:`finish` returns the Trace. Ctrl-C, SIGTERM or SIGHUP in :meth:`advance`
    end the run as "partial".
    """

    def __init__(self, sim: Simulation, prog: Program, on_chunk, chunk_s: float, progress):
        self.sim, self.prog = sim, prog
        self.on_chunk, self.progress = on_chunk, progress
        t = prog.t
        self.edges = sorted({int(np.searchsorted(t, e, side="left")) for f in sim.faults.values()
                             for e in f.edge_times()} & set(range(prog.n_rows)))
        self.chunk_rows = max(1, int(round(chunk_s / (prog.base * sim.scenario.physics_dt))))
        dt = sim.scenario.physics_dt
        counts = [substep_count(j.actuator.params["hydraulics"], dt) for j in sim.scenario.joints
                  if j.actuator.kind == "servo_valve"]
        circuit = sim.scenario.hydraulics
        if counts and circuit is not None and not circuit.ideal:  # the valves and the circuit at the finest count
            counts = [power_unit_substeps(circuit, counts, dt)] * (len(counts) + 1)
        per_row = prog.base * sum(counts)
        self.segment_rows = max(1, min(_SEGMENT_ROWS, _SEGMENT_SUBSTEPS // max(1, per_row)))
        self.progress_k = 0  # the row of the last progress report
        self.k, self.resume, self.chunk_start = 0, 0, 0
        self.status, self.message, self.done_rows = "running", "", 0
        self.waiting = False
        self._t0 = time.perf_counter()
        self._wall = 0.0

    @property
    def ended(self) -> bool:
        return self.status != "running"

    @property
    def time(self) -> float:
        """The time of the current sample, s."""
        return float(self.prog.t[min(self.k, self.prog.n_rows - 1)])

    def advance(self) -> None:
        """Run until the end, a stop, or a sample where an external joint waits for its command."""
        if self.ended or self.waiting:
            return
        sim, prog = self.sim, self.prog
        sc = sim.scenario
        n_rows, t = prog.n_rows, prog.t
        t0 = time.perf_counter()
        try:
            with interruptible(), timer_off():  # MuJoCo's stage timers off in the loop (hydrosim.core.timer)
                while self.k < n_rows:
                    k = self.k
                    if not self.resume:
                        while self.edges and self.edges[0] <= k:
                            if self.edges.pop(0) == k:
                                for f in sim.faults.values():
                                    f.edges(float(t[k]))
                    stop = min(n_rows, k + self.segment_rows, self.edges[0] if self.edges else n_rows)
                    if self.on_chunk is not None:
                        stop = min(stop, self.chunk_start + self.chunk_rows)
                    code = prog.advance(k, max(stop, k + 1) if self.resume else stop, self.resume)
                    self.k = k = int(prog.result[1])
                    self.resume = 0
                    if code == pl.NEED_PYTHON:
                        sim._python_laws(prog, k)
                        if self.progress is not None and k - self.progress_k >= self.segment_rows:
                            self.progress_k = k  # a Python law stops every row: tell the time every segment
                            self.progress(k * prog.base * sc.physics_dt)
                        if prog.external_due(k):
                            self.waiting = True
                            return
                        self.resume = 1
                        continue
                    if code != pl.DONE:
                        raise prog.failure(code)
                    if self.on_chunk is not None and k - self.chunk_start >= self.chunk_rows:
                        self.on_chunk(prog.trace(self.chunk_start, k, "partial", ""))
                        self.chunk_start = k
                    if self.progress is not None:
                        self.progress(k * prog.base * sc.physics_dt)
            self.status, self.done_rows = "complete", n_rows
        except RunError as exc:
            self.status, self.message = exc.status, str(exc)
            # the failing sample's row is incomplete: keep the rows before it
            self.done_rows = min(self.k, int(np.searchsorted(t, exc.time - 1e-12)))
        except KeyboardInterrupt as exc:  # Ctrl-C, SIGTERM or SIGHUP (hydrosim.interrupts)
            self.done_rows = self.k
            self.status = "partial"
            self.message = f"interrupted by {signal_name(exc)} at t = {self.k * prog.base * sc.physics_dt:.6g} s"
            sim.interrupt = exc
        finally:
            self._wall += time.perf_counter() - t0
            sim.wall_time_s = self._wall

    def command(self, commands: Mapping[str, float]) -> None:
        """The external joints' commands (N m) for the current sample; then :meth:`advance` goes on."""
        if not self.waiting:
            raise RuntimeError("no external joint is waiting for a command")
        self.prog.set_external(self.k, commands)
        self.waiting = False
        self.resume = 1

    def stop(self, status: str = "partial", message: str = "stopped") -> None:
        """End the run here (the rows before the current sample are kept)."""
        if not self.ended:
            self.status, self.message, self.done_rows, self.waiting = status, message, self.k, False

    def finish(self) -> Trace:
        """The trace of the run (ended, or stopped where it is)."""
        if not self.ended:
            self.stop()
        prog = self.prog
        prog.finish()
        trace = prog.trace(0, self.done_rows, self.status, self.message)
        if self.on_chunk is not None and self.done_rows > self.chunk_start:
            self.on_chunk(trace.rows(self.chunk_start, self.done_rows))
        return trace


class Program:
    """The pipeline's arrays for one run of a Simulation, and the trace read back from them."""

    def __init__(self, sim: Simulation, external: tuple[str, ...] = ()):
        sc, m, d = sim.scenario, sim.model, sim.data
        for name in external:
            sc.joint(name)  # KeyError for an unknown joint
        self.external = tuple(j.name for j in sc.joints if j.name in external)
        self.sim = sim
        joints = sc.joints
        nj = len(joints)
        dt = sc.physics_dt
        self.base = base = reduce(math.gcd, (j.steps_per_sample for j in joints))
        self.n_rows = n_rows = max(1, int(round(sc.duration / (base * dt))))
        n_steps = n_rows * base
        self.t = t = np.arange(n_rows) * (base * dt)
        t_steps = np.arange(n_steps) * dt
        self.every = every = [j.steps_per_sample // base for j in joints]
        ctrls = [sim.controllers[j.name] for j in joints]
        observers = [sim.observers.get(j.name) for j in joints]
        acts = [sim.actuators[j.name] for j in joints]
        try:
            for a in acts:
                a.reset(m, d)
            self._circuit_setup(sc, m, d, acts, dt)  # (resets the valves again at the circuit's pressures)
        except InputError as exc:  # a start the actuator cannot hold (bad input): name the scenario's file
            raise InputError(exc.source or sc.source, exc.key, exc.expected) from None

        # references per row, disturbances per physics step (constant ones set once)
        self.REF = np.zeros((nj, 3, n_rows))
        for i, j in enumerate(joints):
            self.REF[i] = np.array(j.reference.value(t), dtype=float)
        varying = [j.disturbance.kind != "constant" for j in joints]
        self.DIST = np.zeros((nj, n_steps if any(varying) else 1))
        for i, j in enumerate(joints):
            if varying[i]:
                self.DIST[i] = j.disturbance.value(t_steps)[0]
            else:
                d.qfrc_applied[sim._dof[j.name]] = j.disturbance.value(0.0)[0]
        n_noise = max(n_rows // e + 1 for e in every)
        self.NOISE = np.zeros((nj, n_noise))
        for i, j in enumerate(joints):
            if j.sensor.noise_sd > 0:
                draws = np.random.default_rng([sc.seed, i]).normal(0.0, j.sensor.noise_sd, n_rows // every[i] + 1)
                self.NOISE[i, : len(draws)] = draws

        # laws: bundled ones run compiled on copies of their vectors; others are called from Python
        laws = [None if j.name in self.external else compiled_law(c) for j, c in zip(joints, ctrls, strict=True)]
        self.python_joints = [(i, j) for i, j in enumerate(joints) if laws[i] is None and j.name not in external]
        self.external_joints = [(i, j) for i, j in enumerate(joints) if j.name in self.external]
        own_signals = [() if j.name in self.external else tuple(c.signal_names) for j, c in zip(joints, ctrls,
                                                                                                 strict=True)]
        self.n_signals = [len(n) for n in own_signals]

        def block(vectors):
            out = np.zeros((nj, max([1] + [len(v) for v in vectors])))
            for i, v in enumerate(vectors):
                out[i, : len(v)] = v
            return out

        empty = np.zeros(0)
        self.P = block([c.params if laws[i] is not None else empty for i, c in enumerate(ctrls)])
        self.X = block([c.state if laws[i] is not None else empty for i, c in enumerate(ctrls)])
        self.SIG = block([c.signal_values if laws[i] is not None else empty for i, c in enumerate(ctrls)])
        self.PO = block([o.params if o is not None else empty for o in observers])
        self.XO = block([o.state if o is not None else empty for o in observers])
        self.SIGO = block([o.signal_values if o is not None else empty for o in observers])

        # faults
        fault_rows = [pipeline_rows(j.faults, seed=sc.seed, joint_index=i, n_samples=n_rows // every[i] + 1)
                      for i, j in enumerate(joints)]
        nf = sum(len(j.faults) for j in joints)
        self.FS = np.zeros((max(1, nf), len(pl.FAULT_SPEC)))
        self.FST = np.zeros((max(1, nf), len(pl.FAULT_STATE)))
        self.DRAW = np.zeros((max(1, nf), max([1] + [r[3].shape[1] for r in fault_rows if len(r[0])])))
        ring_total = sum(sum(r[2]) for r in fault_rows)
        self.RING = np.zeros(max(1, ring_total))
        first, ring = [], 0
        f0 = 0
        for spec, _state, rings, draws in fault_rows:
            first.append(f0)
            for f in range(len(spec)):
                spec[f, pl.F_RING] = ring
                ring += rings[f]
            if len(spec):
                self.FS[f0: f0 + len(spec)] = spec
                self.DRAW[f0: f0 + len(spec), : draws.shape[1]] = draws
            f0 += len(spec)

        # the trace's lanes: q, qd, y, u, the law's signals, the observer's, the faults'; phys: applied,
        # qdd, the actuator's signals
        self.lane_names, self.phys_names = [], []
        for i, j in enumerate(joints):
            obs = observers[i]
            self.lane_names.append(("q", "qd", "y", "u") + own_signals[i]
                                   + tuple(OBSERVER_PREFIX + n for n in (obs.signal_names if obs else ()))
                                   + column_names(j.faults))
            self.phys_names.append(pl.PHYS_BASE.names + tuple(acts[i].signal_names))
        width = max(len(n) for n in self.lane_names)
        # column-major per joint (joint, signal, row): the trace's columns are contiguous slices
        self.LANE = np.zeros((nj, width, n_rows))
        self.PHYS = np.zeros((nj, max(len(n) for n in self.phys_names), n_rows))
        self.BPOS = np.zeros((n_rows, m.nbody - 1, 3))
        self.BQUAT = np.zeros((n_rows, m.nbody - 1, 4))

        # per-joint spec and state; each actuator's parameters and state, laid out by its kind's declaration
        self.JS = np.zeros((nj, len(pl.JOINT_SPEC)))
        self.ST = np.zeros((nj, len(pl.JOINT_STATE)))
        decls = [actuator_base.declaration(a.kind) for a in acts]
        self.AP = np.zeros((nj, max([1] + [len(dc.params) for dc in decls])))
        self.AS = np.zeros((nj, max([1] + [len(dc.state) for dc in decls])))
        valves = {i: a.cylinder for i, a in enumerate(acts) if a.kind == "servo_valve"}
        vs = max([1] + [c.storage[0].size for c in valves.values()])
        vc = max([1] + [c.storage[1].size for c in valves.values()])
        self.VS = np.zeros((nj, vs))
        self.VC = np.zeros((nj, vc))
        for i, cyl in valves.items():
            cyl.use_storage(self.VS[i], self.VC[i])
        for i, j in enumerate(joints):
            params, state = acts[i].declare()
            dc = decls[i]
            self.AP[i, : len(dc.params)] = dc.params.pack(params)
            self.AS[i, : len(dc.state)] = dc.state.pack(state)
            obs = observers[i]
            n_obs = len(obs.signal_names) if obs else 0
            self.JS[i] = pl.JOINT_SPEC.pack(
                law=pl.LAW_PYTHON if laws[i] is None else laws[i], qadr=sim._qadr[j.name], dof=sim._dof[j.name],
                every=every[i], observer=1.0 if obs else 0.0, actuator=dc.code, coupled=1.0 if dc.coupled else 0.0,
                quantization=j.sensor.quantization, noise=1.0 if j.sensor.noise_sd > 0 else 0.0,
                varying_disturbance=1.0 if varying[i] else 0.0, n_signals=self.n_signals[i], n_observer=n_obs,
                lane_observer=4 + self.n_signals[i], lane_faults=4 + self.n_signals[i] + n_obs,
                n_faults=len(j.faults), first_fault=first[i], width=len(self.lane_names[i]),
                n_phys=len(self.phys_names[i]), delay=j.computation_delay)
            self.ST[i] = pl.JOINT_STATE.zeros()
            if j.name in sim.faults:
                sim.faults[j.name].bind(self.AS[i], self.P[i], dc.state)
        self.result = np.zeros(3, dtype=np.int64)
        self.rk4 = sc.integrator == "rk4"
        self._mujoco = (m._address, d._address)
        self._views = (d.qpos, d.qvel, d.ctrl, d.qfrc_applied, d.qfrc_actuator, d.qacc, d.xpos, d.xquat,
                       d.ten_length, d.ten_velocity, d.ten_J, d.warning.number)
        self._ctrls, self._observers, self._laws = ctrls, observers, laws

    def external_due(self, k: int) -> bool:
        """Whether an external joint has a sample at row k."""
        return any(k % self.every[i] == 0 for i, _ in self.external_joints)

    def due_external(self, k: int) -> list[str]:
        """The external joints with a sample at row k."""
        return [j.name for i, j in self.external_joints if k % self.every[i] == 0]

    def set_external(self, k: int, commands: Mapping[str, float]) -> None:
        """The commands (N m) of the external joints due at row k (checked: known joints, every due one,
        finite numbers); nothing is changed when they are not valid."""
        due = self.due_external(k)
        unknown = sorted(set(commands) - {j.name for _, j in self.external_joints})
        if unknown:
            raise KeyError(f"not external joints: {', '.join(unknown)} (external: {', '.join(self.external)})")
        missing = [j for j in due if j not in commands]
        if missing:
            raise KeyError(f"no command for the external joint(s) due at this sample: {', '.join(missing)}")
        values = {}
        for name in due:
            v = commands[name]
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
                raise TypeError(f"{name}: expected a number (N m), got {type(v).__name__}")
            if not math.isfinite(float(v)):
                raise ValueError(f"{name}: expected a finite command (N m), got {float(v)}")
            values[name] = float(v)
        index = {j.name: i for i, j in self.external_joints}
        for name, v in values.items():
            self.ST[index[name], pl.S_UEXT] = v

    def measurement(self, k: int) -> dict[str, tuple[float, float, float, float, float]]:
        """Per due external joint at row k: (y, y_dot, ref, ref_d, ref_dd) (rad, rad/s, rad, rad/s, rad/s^2)."""
        d = self.sim.data
        out = {}
        for i, j in self.external_joints:
            if k % self.every[i] == 0:
                out[j.name] = (float(self.ST[i, pl.S_Y]), float(d.qvel[self.sim._dof[j.name]]),
                               *(float(v) for v in self.REF[i, :, k]))
        return out

    def _circuit_setup(self, sc, m, d, acts, dt) -> None:
        """The circuit's arrays (``CS`` state, ``CC`` constants, the coupling's work ``CW`` and scratch, ``CREC``
        signals per row) and, on a power unit, its state at rest with the valves' initial flows
        (:func:`hydrosim.core.hydraulics.coupling.at_rest`)."""
        hp = sc.hydraulics
        self.CW = np.zeros((len(acts), len(coupling.COUPLING_WORK)))
        self.CWORK = np.zeros((hc.WORK_ROWS, hc.NZ))
        self.circuit = None if hp is None or hp.ideal else hp
        if self.circuit is None:
            self.CS, self.CC, self.CREC = np.zeros(hc.C_SIZE), np.zeros(hc.K_SIZE), np.zeros((len(hc.SIGNALS), 1))
            return
        valves = [a for a in acts if actuator_base.declaration(a.kind).coupled]
        self.CS, self.CC = coupling.at_rest(hp, valves, m, d, dt, sc.source)
        self.CREC = np.full((len(hc.SIGNALS), self.n_rows), np.nan)

    def circuit_events(self) -> dict[str, float]:
        """The circuit's event counters: steps, and the time (s) with the relief open, the accumulator empty and
        the pump at its flow limit (compensated: full displacement; fixed: all its flow to the valves)."""
        if self.circuit is None:
            return {}
        dt = self.sim.scenario.physics_dt
        cs = self.CS
        return {"steps": int(cs[hc.C_STEPS]), "relief_open_s": float(cs[hc.C_RELIEF_STEPS] * dt),
                "accumulator_empty_s": float(cs[hc.C_EMPTY_STEPS] * dt),
                "pump_at_flow_limit_s": float(cs[hc.C_LIMIT_STEPS] * dt)}

    def law_params(self, joint: str) -> dict[str, float]:
        """The run's parameters of a joint's compiled law, by name (a nominal_mismatch fault changes J, B)."""
        i = self.sim.scenario.joint_names.index(joint)
        layout = self._ctrls[i].params_layout
        return layout.unpack(self.P[i, : len(layout)])

    def advance(self, k: int, k_end: int, resume: int) -> int:
        m_ptr, d_ptr = self._mujoco
        return int(pl.advance(k, k_end, resume, m_ptr, d_ptr, self.rk4, self.base, self.sim.scenario.physics_dt,
                              self.t, self.JS, self.ST, self.AP, self.AS, self.P, self.X, self.SIG, self.PO, self.XO,
                              self.SIGO,
                              self.VS, self.VC, self.CS, self.CC, self.CW, self.CWORK, self.CREC, self.REF,
                              self.NOISE, self.DIST, self.FS, self.FST, self.RING,
                              self.DRAW, self.LANE, self.PHYS, self.BPOS, self.BQUAT, *self._views, self.result))

    def failure(self, code: int) -> RunError:
        """The RunError of a stop reported by the pipeline."""
        sim = self.sim
        joints = sim.scenario.joints
        k, i = int(self.result[1]), int(self.result[2])
        d = sim.data
        if code == pl.NON_FINITE:
            u = self.LANE[i, 3, k]
            return RunError("failed", joints[i].name, float(self.t[k]),
                            f"controller {sim.controller_names[joints[i].name]} returned a torque of {u}")
        if code == pl.CIRCUIT_DIVERGED:
            return RunError("diverged", "circuit", float(self.t[k]), "hydraulic circuit state diverged")
        if code == pl.VALVE_DIVERGED:  # the cylinder's storage is the pipeline's row: it says what happened
            return RunError("diverged", joints[i].name, float(self.t[k]),
                            sim.actuators[joints[i].name].divergence())
        # MuJoCo resets a state that became non-finite or huge (so its time and state say nothing any more)
        # and counts a warning: the run diverged in row k, whose physics steps start at t_k. The joint is
        # the one MuJoCo names (the warning's dof, qpos address or actuator), else the fastest at t_k.
        w = next(w for w in pl.UNSTABLE_WARNINGS if d.warning.number[w] > 0)
        info = int(d.warning[w].lastinfo)
        if w == int(mujoco.mjtWarning.mjWARN_BADCTRL):
            ids = [sim.actuators[j.name].ctrl_id for j in joints]
        else:
            column = pl.J_QADR if w == int(mujoco.mjtWarning.mjWARN_BADQPOS) else pl.J_DOF
            ids = [int(self.JS[i, column]) for i in range(len(joints))]
        named = [i for i in range(len(joints)) if ids[i] == info]
        qd = self.LANE[:, 1, k]
        worst = named[0] if named else int(np.argmax(np.where(np.isfinite(qd), np.abs(qd), np.inf)))
        return RunError("diverged", joints[worst].name, float(self.t[k]),
                        f"MuJoCo warning {mujoco.mjtWarning(w).name} in the physics step from this sample")

    def finish(self) -> None:
        """Hand the laws' and observers' final state and signals back to their objects."""
        for i, c in enumerate(self._ctrls):
            if self._laws[i] is not None:
                c.state[:] = self.X[i, : c.state.size]
                c.signal_values[:] = self.SIG[i, : c.signal_values.size]
        for i, o in enumerate(self._observers):
            if o is not None:
                o.state[:] = self.XO[i, : o.state.size]
                o.signal_values[:] = self.SIGO[i, : o.signal_values.size]

    def trace(self, start: int, stop: int, status: str, message: str) -> Trace:
        """The rows [start, stop) as a Trace; columns in the order of BASE_SIGNALS then each joint's own."""
        sim = self.sim
        sc, m = sim.scenario, sim.model
        t = self.t
        out = {}
        for i, j in enumerate(sc.joints):
            lane, ph = self.LANE[i, :, start:stop], self.PHYS[i, :, start:stop]
            given = {name: lane[c] for c, name in enumerate(self.lane_names[i])}
            given.update({name: ph[c] for c, name in enumerate(self.phys_names[i])})
            x, xd, xdd = (self.REF[i, r, start:stop] for r in range(3))
            given.update(ref=x, ref_d=xd, ref_dd=xdd, error=given["q"] - x,
                         disturbance=j.disturbance.value(t[start:stop])[0])
            for name in BASE_SIGNALS:
                out[f"{j.name}/{name}"] = np.ascontiguousarray(given.pop(name))
            for name in self.lane_names[i][4:] + self.phys_names[i][2:]:
                out[f"{j.name}/{name}"] = np.ascontiguousarray(given[name])
        if self.circuit is not None:
            for c, name in enumerate(hc.SIGNALS):
                out[f"circuit/{name}"] = self.CREC[c, start:stop].copy()
        events = {name: a.events() for name, a in sim.actuators.items() if a.events()}
        if self.circuit is not None:
            events["circuit"] = self.circuit_events()
        return Trace(
            scenario=sc.name, t=t[start:stop].copy(), columns=out, joints=sc.joint_names,
            controllers={j: ("external" if j in self.external else c) for j, c in sim.controller_names.items()},
            body_names=tuple(m.body(b).name for b in range(1, m.nbody)),
            body_pos=self.BPOS[start:stop].copy(), body_quat=self.BQUAT[start:stop].copy(),
            geometry=sim.geometry, status=status, message=message, warnings=tuple(sim.warnings()),
            events=events,
        )


def run(scenario: Scenario, controllers: Mapping[str, Controller] | None = None, **kwargs) -> Trace:
    """Build a :class:`Simulation` for ``scenario`` and run it."""
    return Simulation(scenario, controllers).run(**kwargs)
