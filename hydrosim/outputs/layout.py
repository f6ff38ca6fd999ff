"""What the recording shows, as data: the plots of a joint (signals grouped by meaning, with units), the order
of the joints' tabs and the joint a recording is about. Pure functions of Trace columns; no Rerun here.

A plot is a list of series; a series is a trace column (or a quantity derived from columns) in display units:

- ``angle [rad]``: q, ref, y (the measured position the controller saw);
- ``error q - ref [rad]``;
- ``torque [N m]``: applied (what MuJoCo applied), disturbance, and for actuators without a valve the command u;
- for a servo valve, ``spool [normalised]``: the law's command as a spool command x0 + u/g, spool_cmd (after the
  clamp) and spool (the spool position); the law's u is an equivalent torque, not the valve's torque;
- ``PID terms [N m]``: p_term, i_term, d_term;
- ``sliding surface [rad/s]``: s, s_hat (s/kd and s_hat/kd for the PD laws, whose s is kd times that);
- ``perturbation [N m]``: D_hat, and D_true = J qdd + B qd - u when the nominal (J, B) is known;
- ``observer position [rad]``: x1_hat, q; ``observer velocity [rad/s]``: x2_hat, qd;
- ``chamber pressures [MPa, gauge]``: p1 (cap side), p2 (rod side); ``flows [L/min]``: Q_A, Q_B;
- ``piston``: position [m] (0 = retracted), velocity [m/s];
- ``flags [0/1]``: saturated, ctrl_in_layer, obs_in_layer; ``faults``: each fault's column (its value while
  active, 0 when not) and faults_active (how many are active).

Columns not in any plot are still recorded (see :mod:`hydrosim.outputs.recording`), except the constants
:data:`CONSTANTS`, which become recording properties when constant.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from hydrosim.outputs.trace import Trace

__all__ = ["CONSTANTS", "CONVENTIONS", "Plot", "Series", "focus_joint", "identical_runs", "is_held", "joint_order",
           "joint_plots"]

#: joint -> sign convention of the arm model (models/arm/arm.xml), shown in the angle plot's title
CONVENTIONS = {
    "base": "+ = CCW from above",
    "shoulder": "+ = boom up",
    "elbow": "+ = link 3 out",
}
#: the 0/1 flags of the laws; one that keeps its value over the run is a recording property, not a line
FLAGS = ("saturated", "ctrl_in_layer", "obs_in_layer")
#: columns that are constants of the run (a valve's linearisation): recording properties, not series
CONSTANTS = ("g", "x0")
PA_PER_MPA = 1e6
LPM_PER_M3S = 60_000.0  # (L/min) / (m^3/s)
HELD_TOLERANCE = 1e-6  # rad: a constant reference this close to the initial angle holds the joint still


@dataclass(frozen=True)
class Series:
    """One line: ``name`` in the legend, from ``column`` (a trace signal) times ``scale``.

    ``given``: an input of the run (ref, disturbance), the same in every run of a comparison when the
    scenarios agree. ``derive``: None, or ``"spool_u"`` (x0 + u/g) or ``"d_true"`` (J qdd + B qd - u).
    """

    name: str
    column: str
    scale: float = 1.0
    given: bool = False
    derive: str | None = None
    primary: bool = True  # shown in a comparison too (there: one line per run for each primary series)


@dataclass(frozen=True)
class Plot:
    key: str  # the entity name of the plot's data under the joint
    title: str
    series: tuple[Series, ...]


def _obs(signals: Sequence[str], name: str) -> str | None:
    """The column of an observer signal: the law's own, or an attached observer's ``obs_<name>``."""
    for s in (name, f"obs_{name}"):
        if s in signals:
            return s
    return None


#: the trace group of the hydraulic power unit (hydrosim.core.hydraulics.circuit): a tab of its own
CIRCUIT = "circuit"


def groups(trace: Trace) -> list[str]:
    """The trace's joints, then the power unit's group when the run has one."""
    extra = [CIRCUIT] if any(k.startswith(CIRCUIT + "/") for k in trace.columns) else []
    return list(trace.joints) + extra


def circuit_plots(signals: Sequence[str]) -> list[Plot]:
    """The power unit's plots: pressures, flows, the accumulator, the pump's swash plate."""
    sig = set(signals)
    plots = []
    for key, title, series in (
            ("pressure", "power unit pressures [MPa gauge]",
             [Series(n, n, 1 / PA_PER_MPA) for n in ("p_supply", "p_pump", "p_acc", "p_return")]),
            ("flow", "power unit flows [L/min]",
             [Series(n, n, LPM_PER_M3S) for n in ("Q_pump", "Q_valves_P", "Q_relief", "Q_acc", "Q_line",
                                                  "Q_valves_T", "Q_tank")]),
            ("accumulator", "accumulator gas volume [L]", [Series("V_gas", "V_gas", 1e3)]),
            ("pump", "pump displacement fraction [0..1]", [Series("swash", "swash")])):
        series = tuple(s for s in series if s.column in sig)
        if series:
            plots.append(Plot(key, title, series))
    return plots


def joint_plots(joint: str, signals: Sequence[str], nominal: tuple[float, float] | None = None,
                constant: Sequence[str] = ()) -> list[Plot]:
    """The plots of one joint, from the signals it has (a union over the runs of a comparison). ``constant``:
    the flags (:data:`FLAGS`) that keep one value over the run(s): recording properties instead of a line."""
    if joint == CIRCUIT:
        return circuit_plots(signals)
    sig = set(signals)
    valve = {"spool", "spool_cmd", "g", "x0"} <= sig
    plots: list[Plot] = []

    def add(key, title, series):
        series = tuple(s for s in series if s.column in sig)
        if series:
            plots.append(Plot(key, title, series))

    conv = CONVENTIONS.get(joint, "+ about the joint axis")
    add("angle", f"angle [rad], {conv}",
        [Series("q", "q"), Series("y measured", "y", primary=False), Series("ref", "ref", given=True)])
    add("error", "error q - ref [rad]", [Series("q - ref", "error")])
    torque = [Series("applied", "applied"), Series("disturbance", "disturbance", given=True)]
    if not valve:
        torque.insert(1, Series("u command", "u", primary=False))
    add("torque", "torque [N m], + drives q up", torque)
    if valve:
        add("spool", "spool [normalised, +-1 = full]",
            [Series("spool", "spool"), Series("spool_cmd (clamped)", "spool_cmd", primary=False),
             Series("x0 + u/g (law's u)", "u", derive="spool_u", primary=False)])
    add("pid", "PID terms [N m]", [Series("p", "p_term"), Series("i", "i_term", primary=False),
                                            Series("d", "d_term", primary=False)])
    if "s_over_kd" in sig:
        add("surface", "sliding surface / kd [rad/s]",
            [Series("s/kd", "s_over_kd"), Series("s_hat/kd", "s_hat_over_kd", primary=False)])
    else:
        add("surface", "sliding surface [rad/s]", [Series("s", "s"), Series("s_hat", "s_hat", primary=False)])
    d_hat = _obs(signals, "D_hat")
    if d_hat:
        series = [Series("D_hat", d_hat)]
        if nominal is not None and {"qdd", "qd", "u"} <= sig:
            series.append(Series(f"D_true = J qdd + B qd - u (J={nominal[0]:g}, B={nominal[1]:g})", "u",
                                 derive="d_true", primary=False))
        add("perturbation", "perturbation D [N m]", series)
    x1, x2 = _obs(signals, "x1_hat"), _obs(signals, "x2_hat")
    if x1:
        add("observer_q", "observer position [rad]", [Series("q", "q", primary=False), Series("x1_hat", x1)])
    if x2:
        add("observer_qd", "observer velocity [rad/s]",
            [Series("qd", "qd", primary=False), Series("x2_hat", x2)])
    add("pressure", "chamber pressures [MPa gauge]",
        [Series("p1 (cap side)", "p1", 1 / PA_PER_MPA), Series("p2 (rod side)", "p2", 1 / PA_PER_MPA)])
    add("flow", "valve flows [L/min], + = in",
        [Series("Q_A", "Q_A", LPM_PER_M3S), Series("Q_B", "Q_B", LPM_PER_M3S)])
    add("piston", "piston [m, m/s], 0 = retracted",
        [Series("position [m]", "piston_pos"), Series("velocity [m/s]", "piston_vel", primary=False)])
    add("flags", "flags [0/1]", [Series(s, s) for s in FLAGS if s not in constant])
    faults = [s for s in signals if s.startswith("fault_")]
    if faults or "faults_active" in sig:
        add("faults", "faults [value while on, 0 = off]",
            [Series(s, s) for s in faults] + [Series("faults_active (count)", "faults_active")])
    return plots


def _moving(col: np.ndarray) -> bool:
    col = np.asarray(col)
    return col.size > 0 and bool(np.nanmax(col) > np.nanmin(col))


def is_held(trace: Trace, joint: str) -> bool:
    """A joint held still: its reference is constant over the run and equal to its initial angle."""
    ref = trace.columns.get(f"{joint}/ref")
    if ref is None or not len(ref):
        return True
    q = trace.columns.get(f"{joint}/q")
    start = abs(float(ref[0]) - float(q[0])) if q is not None and len(q) else 0.0
    return not _moving(ref) and start <= HELD_TOLERANCE


def has_faults(trace: Trace, joint: str) -> bool:
    return any(s.startswith("fault_") or s == "faults_active" for s in trace.signals(joint))


def focus_joint(traces: Mapping[str, Trace] | Sequence[Trace], focus: str | None = None) -> str | None:
    """The joint a recording is about: ``focus`` (e.g. the compared joint), else the first faulted joint, else
    the first driven one (a reference that is not constant, a controller other than ``hold``), one whose
    controller is not ``pid`` preferred (the laws under study; PID usually moves the other joints), else the
    first joint."""
    traces = list(traces.values()) if isinstance(traces, Mapping) else list(traces)
    joints = [j for tr in traces for j in tr.joints]
    joints = list(dict.fromkeys(joints))
    if focus is not None and focus in joints:
        return focus
    for j in joints:
        if any(j in tr.joints and has_faults(tr, j) for tr in traces):
            return j
    driven = [j for j in joints if any(j in tr.joints and not is_held(tr, j) and tr.controllers.get(j) != "hold"
                                       for tr in traces)]
    studied = [j for j in driven if any(tr.controllers.get(j) not in ("pid", None) for tr in traces)]
    if studied or driven:
        return (studied or driven)[0]
    return joints[0] if joints else None


def joint_order(traces: Mapping[str, Trace] | Sequence[Trace], focus: str | None = None) -> list[str]:
    """The tabs' order: the focus joint, the other driven joints (model order), then the joints held still."""
    traces = list(traces.values()) if isinstance(traces, Mapping) else list(traces)
    joints = list(dict.fromkeys(j for tr in traces for j in tr.joints))
    first = focus_joint(traces, focus)
    rest = [j for j in joints if j != first]
    driven = [j for j in rest if any(j in tr.joints and not is_held(tr, j) for tr in traces)]
    held = [j for j in rest if j not in driven]
    circuit = [CIRCUIT] if any(any(k.startswith(CIRCUIT + "/") for k in tr.columns) for tr in traces) else []
    return ([first] if first else []) + driven + circuit + held


def identical_runs(traces: Mapping[str, Trace]) -> list[tuple[str, str]]:
    """Pairs (earlier label, later label) of runs whose columns are all bit-identical (same names, same bytes)."""
    labels = list(traces)
    out = []
    for i, a in enumerate(labels):
        for b in labels[i + 1:]:
            ca, cb = traces[a].columns, traces[b].columns
            if ca.keys() == cb.keys() and all(np.asarray(ca[k]).tobytes() == np.asarray(cb[k]).tobytes() for k in ca):
                out.append((a, b))
    return out


def constant_flags(traces: Sequence[Trace], joint: str) -> list[str]:
    """The flags of ``joint`` with one value in every sample of every trace (and the same in all)."""
    out = []
    for flag in FLAGS:
        cols = [tr.columns.get(f"{joint}/{flag}") for tr in traces if joint in tr.joints]
        if cols and all(c is not None and len(c) for c in cols):
            first = cols[0][0]
            if all(bool(np.all(c == first)) for c in cols):
                out.append(flag)
    return out
