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

import mujoco
import numpy as np

import controllers as controllers_pkg
from controllers.base import Controller
from hydrosim.core import model_cache
from hydrosim.core import pipeline as pl
from hydrosim.core.budget import power_unit_substeps
from hydrosim.core.faults import JointFaults
from hydrosim.core.hydraulics import substep_count
from hydrosim.core.model_cache import build_model  # a copy of the compiled model (hydrosim.core.model_cache)
from hydrosim.core.program import BASE_SIGNALS, Program
from hydrosim.core.scenario import Scenario
from hydrosim.core.timer import timer_off
from hydrosim.core.trace import GeomSpec, Trace
from hydrosim.errors import InputError, RunError
from hydrosim.interrupts import deferred_signals, interruptible, signal_name

_GEOM_TYPES = {
    int(mujoco.mjtGeom.mjGEOM_PLANE): "plane",
    int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): "ellipsoid",
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
    int(mujoco.mjtGeom.mjGEOM_BOX): "box",
}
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
    :mod:`hydrosim.core.batch` shares one between worlds whose faults leave the model alone). ``data``: an
    MjData of ``model`` that no run uses any more, to run in instead of a new one (every run starts with
    ``mj_resetData``, so the run is the same; a Session's next episode: :meth:`hydrosim.session.Session.reset`)."""

    def __init__(self, scenario: Scenario, controllers: Mapping[str, Controller] | None = None, *,
                 model: mujoco.MjModel | None = None, data: mujoco.MjData | None = None):
        self.scenario = scenario
        given = dict(controllers or {})
        for name, obj in given.items():
            joint = scenario.joint(name)  # KeyError for an unknown joint
            dt = getattr(obj, "dt", None)
            if dt is not None and not math.isclose(float(dt), joint.control_dt, rel_tol=1e-9, abs_tol=0.0):
                raise InputError("controllers", f"controllers.{name}.dt",
                                 f"expected the joint's control_dt ({joint.control_dt:g} s), got {float(dt):g} s")
        self.model = build_model(scenario) if model is None else model
        if data is not None and model is None:
            raise ValueError("data: only with the model it belongs to")
        self.data = mujoco.MjData(self.model) if data is None else data
        # static: computed once per compiled model (hydrosim.core.model_cache), shared by every trace chunk
        self.geometry = model_cache.derived(scenario, "geometry", model_geometry)
        self.controllers: dict[str, Controller] = {
            j.name: given[j.name] if j.name in given else _build_controller(j, scenario.source)
            for j in scenario.joints}
        for j in scenario.joints:  # a law's signals become trace columns <joint>/<name>, beside the joint's own
            names = tuple(getattr(self.controllers[j.name], "signal_names", ()))
            clash = sorted(set(names) & set(BASE_SIGNALS)) or sorted({n for n in names if names.count(n) > 1})
            if clash:
                source, key = ("controllers", f"controllers.{j.name}") if j.name in given else (
                    scenario.source, f"joints.{j.name}.controller")
                raise InputError(source, key, f"expected a controller whose signal names are unique and not the "
                                              f"trace's own columns ({', '.join(BASE_SIGNALS)}); got {clash[0]!r}")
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
            prog.LANE[i, pl.N_LANE_BASE: pl.N_LANE_BASE + len(values), k] = values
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
        self.edges = sorted({k for k in (int(np.searchsorted(t, e, side="left")) for f in sim.faults.values()
                                         for e in f.edge_times()) if k < prog.n_rows})  # rows of the run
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
        self.k, self.resume, self.chunk_start = 0, 0, 0  # k: the pipeline's row (prog.result, see below)
        self.status, self.message, self.done_rows = "running", "", 0
        self.waiting = False
        self._t0 = time.perf_counter()
        self._wall = 0.0

    @property
    def k(self) -> int:
        """The current row: the pipeline's own (``prog.result`` row, written by every call of the compiled loop,
        so that :func:`hydrosim.core.stepping.hold` moves the run on without Python)."""
        return int(self.prog.result[pl.R_ROW])

    @k.setter
    def k(self, value: int) -> None:
        self.prog.result[pl.R_ROW] = value

    @property
    def ended(self) -> bool:
        return self.status != "running"

    # -- the compiled step boundary (hydrosim.core.stepping) ------------------------------------------
    @property
    def holdable(self) -> bool:
        """Whether :func:`hydrosim.core.stepping.hold` may run this run: it waits at an external sample and no
        Python code runs at its samples (no Python law besides the external joints, no chunk or progress
        callback)."""
        return (self.waiting and not self.ended and not self.prog.python_joints and self.on_chunk is None
                and self.progress is None)

    def world(self, external: tuple[str, ...]) -> tuple:
        """This run as a world of :func:`hydrosim.core.stepping.hold`, its external joints in the order of
        ``external`` (built once per run; the arrays are the pipeline's own)."""
        if getattr(self, "_world", None) is None or self._world_order != external:
            from hydrosim.core import stepping

            prog, sim = self.prog, self.sim
            index = {j.name: i for i, j in prog.external_joints}
            ext = np.array([[index[name], prog.every[index[name]], sim._dof[name]] for name in external],
                           dtype=np.int64).reshape(len(external), 3)
            self._ctl = np.zeros(len(stepping.CTL), dtype=np.int64)
            self._ctl[stepping.C_BASE] = prog.base
            self._ctl[stepping.C_RK4] = int(prog.rk4)
            self._world = (self._ctl, ext, float(sim.scenario.physics_dt), *prog.bundles)
            self._world_order = external
            self._arm()
        return self._world

    def _arm(self) -> None:
        """The row the compiled boundary may run to at most: the next fault edge, or the end."""
        if getattr(self, "_world", None) is not None:
            from hydrosim.core import stepping

            self._ctl[stepping.C_LIMIT] = self.edges[0] if self.edges else self.prog.n_rows

    def settle(self, code: int) -> None:
        """After :func:`hydrosim.core.stepping.hold` ran this run and stopped with ``code``: at an external
        sample (NEED_PYTHON) nothing is left to do; at its row limit (DONE: a fault edge or the end) the run goes
        on as :meth:`advance` would to the next external sample; a failure ends the run as :meth:`advance` does."""
        if code == pl.NEED_PYTHON:
            return
        self.waiting, self.resume = False, 0
        if code == pl.DONE:
            self.advance()
            return
        self._failed(self.prog.failure(code))

    def interrupted(self, exc: KeyboardInterrupt) -> None:
        """A stop signal arrived while the compiled boundary ran: the run ends "partial" here, as in :meth:`advance`."""
        self.waiting = False
        self.done_rows = self.k
        self.status = "partial"
        t = self.k * self.prog.base * self.sim.scenario.physics_dt
        self.message = f"interrupted by {signal_name(exc)} at t = {t:.6g} s"
        self.sim.interrupt = exc

    def spent(self, seconds: float) -> None:
        """Wall time spent running this run outside :meth:`advance` (the compiled boundary), s."""
        self._wall += seconds
        self.sim.wall_time_s = self._wall

    def _failed(self, exc: RunError) -> None:
        self.status, self.message = exc.status, str(exc)
        # the failing sample's row is incomplete: keep the rows before it
        self.done_rows = min(self.k, int(np.searchsorted(self.prog.t, exc.time - 1e-12)))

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
                    self.k = k = int(prog.result[pl.R_ROW])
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
            self._failed(exc)
        except KeyboardInterrupt as exc:  # Ctrl-C, SIGTERM or SIGHUP (hydrosim.interrupts)
            self.interrupted(exc)
        finally:
            self._wall += time.perf_counter() - t0
            sim.wall_time_s = self._wall
            self._arm()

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


def run(scenario: Scenario, controllers: Mapping[str, Controller] | None = None, **kwargs) -> Trace:
    """Build a :class:`Simulation` for ``scenario`` and run it."""
    return Simulation(scenario, controllers).run(**kwargs)
