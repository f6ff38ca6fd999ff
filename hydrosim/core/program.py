"""The pipeline's arrays of one run (:class:`Program`), laid out by the components' layouts, the trace read back
from them, and the run's memory footprint computed from the same layouts (:func:`footprint`).

:class:`hydrosim.core.simulation.Simulation` builds one Program per run and its :class:`~hydrosim.core.simulation.Run`
drives :func:`hydrosim.core.pipeline.advance` over it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import reduce

import mujoco
import numpy as np

from controllers import kernels
from controllers.base import Controller, KernelController
from hydrosim.core import pipeline as pl
from hydrosim.core.actuators import base as actuator_base
from hydrosim.core.components import fault_kinds
from hydrosim.core.faults import column_names, pipeline_rows
from hydrosim.core.hydraulics import circuit as hc
from hydrosim.core.hydraulics import coupling
from hydrosim.core.hydraulics.kernel import N_CONSTS, VALVE_CONSTANTS, VALVE_STATE
from hydrosim.core.signals import kept_per_signal
from hydrosim.core.trace import Trace
from hydrosim.errors import InputError, RunError

BASE_SIGNALS = ("q", "qd", "qdd", "ref", "ref_d", "ref_dd", "error", "y", "u", "applied", "disturbance")
OBSERVER_PREFIX = "obs_"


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



@kept_per_signal(maxsize=32)
def reference_rows(signal, n_rows: int, row_dt: float) -> np.ndarray:
    """(x, x', x'') of the signal (a reference, a disturbance) at the times k * row_dt, k < n_rows: (3, n_rows),
    read-only.

    The same evaluation (``signal.value`` on the same times) as in every run, kept for the next run with an
    equal reference and the same rows (:func:`hydrosim.core.signals.kept_per_signal`): a run of
    ``elbow_hydraulic_sine`` spent ~4 % of its time evaluating its references' powers and sines."""
    out = np.array(signal.value(np.arange(n_rows) * row_dt), dtype=float)
    out.flags.writeable = False
    return out


def _array(previous: Program | None, name: str, shape: tuple, zero: bool = True) -> np.ndarray:
    """A run's float array ``name``: ``previous``'s if it has this shape (zeroed if ``zero``, else as np.empty
    gives it: the run writes it whole), else a new one (np.zeros, np.empty)."""
    old = getattr(previous, name, None)
    if old is not None and old.shape == shape:
        if zero:
            old.fill(0.0)
        return old
    return np.zeros(shape) if zero else np.empty(shape)


class Program:
    """The pipeline's arrays for one run of a Simulation, and the trace read back from them.

    ``previous``: the Program of a run that is over and never read again, its trace never made: its per-row arrays
    (references, noise, the trace's lanes, the body poses) are this run's where they have the same shapes,
    re-filled as new ones are (zeroed, or written whole), not allocated again (an environment's episodes)."""

    #: whether a trace of the run was made (its columns are views of the arrays: they are then never reused)
    traced = False

    def __init__(self, sim, external: tuple[str, ...] = (), previous: Program | None = None):
        # sim: a hydrosim.core.simulation.Simulation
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
        self.t = np.arange(n_rows) * (base * dt)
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

        # references per row (every element written), disturbances per physics step (constant ones set once)
        self.REF = _array(previous, "REF", (nj, len(pl.REF_ROWS), n_rows), zero=False)
        for i, j in enumerate(joints):
            self.REF[i] = reference_rows(j.reference, n_rows, base * dt)
        varying = [j.disturbance.kind != "constant" for j in joints]
        self.DIST = np.zeros((nj, n_steps if any(varying) else 1))
        for i, j in enumerate(joints):
            if varying[i]:
                self.DIST[i] = reference_rows(j.disturbance, n_steps, dt)[0]
            else:
                d.qfrc_applied[sim._dof[j.name]] = j.disturbance.value(0.0)[0]
        n_noise = max(n_rows // e + 1 for e in every)
        self.NOISE = _array(previous, "NOISE", (nj, n_noise))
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
            self.lane_names.append(pl.LANE_BASE.names + own_signals[i]
                                   + tuple(OBSERVER_PREFIX + n for n in (obs.signal_names if obs else ()))
                                   + column_names(j.faults))
            self.phys_names.append(pl.PHYS_BASE.names + tuple(acts[i].signal_names))
        width = max(len(n) for n in self.lane_names)
        # column-major per joint (joint, signal, row): the trace's columns are contiguous slices
        self.LANE = _array(previous, "LANE", (nj, width, n_rows))
        self.PHYS = _array(previous, "PHYS", (nj, max(len(n) for n in self.phys_names), n_rows))
        # the body poses: every element of a row written at its start (begin_row), so not zeroed first
        self.BPOS = _array(previous, "BPOS", (n_rows, m.nbody - 1, 3), zero=False)
        self.BQUAT = _array(previous, "BQUAT", (n_rows, m.nbody - 1, 4), zero=False)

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
                lane_observer=pl.N_LANE_BASE + self.n_signals[i],
                lane_faults=pl.N_LANE_BASE + self.n_signals[i] + n_obs,
                n_faults=len(j.faults), first_fault=first[i], width=len(self.lane_names[i]),
                n_phys=len(self.phys_names[i]), delay=j.computation_delay)
            self.ST[i] = pl.JOINT_STATE.zeros()
            if j.name in sim.faults:
                sim.faults[j.name].bind(self.AS[i], self.P[i], dc.state)
        self.result = np.zeros(len(pl.RESULT), dtype=np.int64)
        self.rk4 = sc.integrator == "rk4"
        # the bundles advance() takes (pipeline.MuJoCo, Joints, ...); the arrays are those above, shared
        self.bundles = (
            pl.MuJoCo(m._address, d._address, d.qpos, d.qvel, d.ctrl, d.qfrc_applied, d.qfrc_actuator, d.qacc, d.xpos,
                      d.xquat, d.ten_length, d.ten_velocity, d.ten_J, d.warning.number),
            pl.Joints(self.JS, self.ST, self.AP, self.AS, self.VS, self.VC),
            pl.Laws(self.P, self.X, self.SIG, self.PO, self.XO, self.SIGO),
            pl.Inputs(self.t, self.REF, self.NOISE, self.DIST),
            pl.Faults(self.FS, self.FST, self.RING, self.DRAW),
            pl.Circuit(self.CS, self.CC, self.CW, self.CWORK, self.CREC),
            pl.Records(self.LANE, self.PHYS, self.BPOS, self.BQUAT, self.result))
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
        return int(pl.advance(k, k_end, resume, self.rk4, self.base, self.sim.scenario.physics_dt, *self.bundles))

    def failure(self, code: int) -> RunError:
        """The RunError of a stop reported by the pipeline."""
        sim = self.sim
        joints = sim.scenario.joints
        k, i = int(self.result[pl.R_ROW]), int(self.result[pl.R_JOINT])
        d = sim.data
        if code == pl.NON_FINITE:
            u = self.LANE[i, pl.L_U, k]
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
        qd = self.LANE[:, pl.L_QD, k]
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
        self.traced = True
        sim = self.sim
        sc, m = sim.scenario, sim.model
        t = self.t
        out = {}
        for i, j in enumerate(sc.joints):
            lane, ph = self.LANE[i, :, start:stop], self.PHYS[i, :, start:stop]
            given = {name: lane[c] for c, name in enumerate(self.lane_names[i])}
            given.update({name: ph[c] for c, name in enumerate(self.phys_names[i])})
            x, xd, xdd = (self.REF[i, r, start:stop] for r in pl.REF_ROWS.indices)
            given.update(ref=x, ref_d=xd, ref_dd=xdd, error=given["q"] - x,
                         disturbance=reference_rows(j.disturbance, self.n_rows, self.base * sim.scenario.physics_dt)
                         [0, start:stop].copy())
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

    #: the names of the run's arrays (what :func:`footprint` counts)
    ARRAYS = ("t", "REF", "DIST", "NOISE", "P", "X", "SIG", "PO", "XO", "SIGO", "FS", "FST", "DRAW", "RING", "LANE",
              "PHYS", "BPOS", "BQUAT", "JS", "ST", "AP", "AS", "VS", "VC", "CS", "CC", "CW", "CWORK", "CREC", "result")


def footprint(sim, external: tuple[str, ...] = ()) -> dict[str, int]:
    """Bytes of each array a run of ``sim`` (a :class:`~hydrosim.core.simulation.Simulation`) holds
    (:data:`Program.ARRAYS`), computed from the layouts of the pipeline and of the run's components and from the
    scenario, without building them; ``"total"``: their sum."""
    sc, m = sim.scenario, sim.model
    joints = sc.joints
    nj, dt = len(joints), sc.physics_dt
    base = reduce(math.gcd, (j.steps_per_sample for j in joints))
    n_rows = max(1, int(round(sc.duration / (base * dt))))
    n_steps = n_rows * base
    samples = [n_rows // (j.steps_per_sample // base) + 1 for j in joints]
    ctrls = [sim.controllers[j.name] for j in joints]
    observers = [sim.observers.get(j.name) for j in joints]
    decls = [actuator_base.declaration(sim.actuators[j.name].kind) for j in joints]
    laws = [j.name not in external and compiled_law(c) is not None for j, c in zip(joints, ctrls, strict=True)]

    def widest(sizes):
        return max([1, *sizes])

    own = [len(c.signal_names) if j.name not in external else 0 for j, c in zip(joints, ctrls, strict=True)]
    lane = max(len(pl.LANE_BASE) + own[i] + (len(observers[i].signal_names) if observers[i] else 0)
               + len(column_names(j.faults)) for i, j in enumerate(joints))
    phys = max(len(pl.PHYS_BASE) + (len(d.signals) if d.signals is not None else 0) for d in decls)
    faults = [f for j in joints for f in j.faults]
    rings = sum(fault_kinds.get(f.kind).ring(f.value) for f in faults if fault_kinds.get(f.kind).ring is not None)
    valves = any(d.kind == "servo_valve" for d in decls)
    circuit = sc.hydraulics is not None and not sc.hydraulics.ideal
    varying = any(j.disturbance.kind != "constant" for j in joints)
    shapes = {
        "t": (n_rows,), "REF": (nj, len(pl.REF_ROWS), n_rows), "DIST": (nj, n_steps if varying else 1),
        "NOISE": (nj, max(samples)),
        "P": (nj, widest(len(c.params) for c, law in zip(ctrls, laws, strict=True) if law)),
        "X": (nj, widest(len(c.state) for c, law in zip(ctrls, laws, strict=True) if law)),
        "SIG": (nj, widest(len(c.signal_values) for c, law in zip(ctrls, laws, strict=True) if law)),
        "PO": (nj, widest(len(o.params) for o in observers if o is not None)),
        "XO": (nj, widest(len(o.state) for o in observers if o is not None)),
        "SIGO": (nj, widest(len(o.signal_values) for o in observers if o is not None)),
        "FS": (max(1, len(faults)), len(pl.FAULT_SPEC)), "FST": (max(1, len(faults)), len(pl.FAULT_STATE)),
        "DRAW": (max(1, len(faults)), widest(samples[i] for i, j in enumerate(joints) if j.faults)),
        "RING": (max(1, rings),), "LANE": (nj, lane, n_rows), "PHYS": (nj, phys, n_rows),
        "BPOS": (n_rows, m.nbody - 1, 3), "BQUAT": (n_rows, m.nbody - 1, 4),
        "JS": (nj, len(pl.JOINT_SPEC)), "ST": (nj, len(pl.JOINT_STATE)),
        "AP": (nj, widest(len(d.params) for d in decls)), "AS": (nj, widest(len(d.state) for d in decls)),
        "VS": (nj, len(VALVE_STATE) if valves else 1), "VC": (nj, N_CONSTS + len(VALVE_CONSTANTS) if valves else 1),
        "CS": (len(hc.CIRCUIT_STATE),), "CC": (len(hc.CIRCUIT_CONSTANTS),), "CW": (nj, len(coupling.COUPLING_WORK)),
        "CWORK": (len(hc.CIRCUIT_WORK), hc.NZ), "CREC": (len(hc.SIGNAL_ROWS), n_rows if circuit else 1),
        "result": (len(pl.RESULT),),
    }
    out = {name: 8 * math.prod(shape) for name, shape in shapes.items()}  # float64 (the result: int64)
    out["total"] = sum(out.values())
    return out
