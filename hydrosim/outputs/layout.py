"""What the recording shows, as data: the plots of a joint (signals grouped by meaning, with units), the order
of the joints' tabs and the joint a recording is about. Pure functions of Trace columns; no Rerun here.

A plot is a list of series; a series is a trace column (or a quantity derived from columns) in display units,
with a short legend name:

- ``angle [rad]``: q, y (the measured position the controller saw), ref;
- ``error q - ref [rad]``;
- ``torque [N m]``: applied (what MuJoCo applied), dist (the disturbance), and for actuators without a valve u;
- for a servo valve, ``spool [normalised]``: spool (the spool position), cmd (the spool command after the
  clamp) and x0+u/g (the law's command as a spool command; the law's u is an equivalent torque);
- ``chamber pressures [MPa, gauge]``: p1 cap, p2 rod; ``flows [L/min]``: Q_A, Q_B;
- ``piston``: pos [m] (0 = retracted), vel [m/s]; ``faults``: each fault's column (its value while active, 0
  when not) and active (how many are active);
- ``sliding surface [rad/s]``: s, s_hat (s/kd and s_hat/kd for the PD laws, whose s is kd times that);
- ``perturbation [N m]``: D_hat, and D_true = J qdd + B qd - u when the nominal (J, B) is known;
- ``observer position error [rad]``: x1_hat - q; ``observer velocity error [rad/s]``: x2_hat - qd;
- ``PID terms [N m]``: p, i, d; ``flags [0/1]``: saturated, ctrl_in_layer, obs_in_layer.

Each plot answers one question (:data:`QUESTIONS`: tracking; actuator and hydraulics; observer and law) and
belongs to that sub-tab of its joint. A plot may carry limit lines (:class:`Limit`: the spool's +-1, the supply
and relief pressures, the cavitation threshold) and, on a faulted joint's tracking plots, the fault windows.
Columns in no plot are not in the recording (they are in trace.parquet); the constants :data:`CONSTANTS` become
recording properties when constant.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from hydrosim.core.trace import Trace

__all__ = ["CONSTANTS", "CONVENTIONS", "INDISTINGUISHABLE_REL", "QUESTIONS", "Limit", "Plot", "Series", "focus_joint",
           "close_text", "identical_runs", "indistinguishable_runs", "is_held", "joint_order", "joint_plots"]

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
#: two runs whose outputs (every joint's q, qd, applied) differ by at most this fraction of the output's largest
#: magnitude are indistinguishable (below the 4 significant digits the metrics are printed with)
INDISTINGUISHABLE_REL = 1e-4
OUTPUTS = ("q", "qd", "applied")
#: the sub-tabs of a joint, in order: the question each plot answers
QUESTIONS = ("tracking", "actuator & hydraulics", "observer & law")
TRACKING, ACTUATOR, OBSERVER = QUESTIONS


@dataclass(frozen=True)
class Series:
    """One line: ``name`` in the legend, from ``column`` (a trace signal) times ``scale``.

    ``given``: an input of the run (ref, disturbance), the same in every run of a comparison when the
    scenarios agree. ``derive``: None, or ``"spool_u"`` (x0 + u/g), ``"d_true"`` (J qdd + B qd - u),
    ``"minus_q"`` / ``"minus_qd"`` (the column less q / qd).
    """

    name: str
    column: str
    scale: float = 1.0
    given: bool = False
    derive: str | None = None
    primary: bool = True  # shown in a comparison too (there: one line per run for each primary series)


@dataclass(frozen=True)
class Limit:
    """A horizontal line at ``value`` (display units) over the whole run: a bound the plotted quantity meets."""

    name: str
    value: float


@dataclass(frozen=True)
class Plot:
    key: str  # the entity name of the plot's data under the joint
    title: str
    series: tuple[Series, ...]
    question: str = TRACKING  # the sub-tab (one of QUESTIONS)
    limits: tuple[Limit, ...] = ()
    #: the title in a comparison, which shows the primary series only (None: the same title)
    compare_title: str | None = None
    #: the fault windows drawn on this plot (a faulted joint's tracking plots): the first series again, where a
    #: fault is active (NaN elsewhere)
    fault_windows: bool = False

    def title_for(self, compare: bool) -> str:
        return self.compare_title if compare and self.compare_title else self.title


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


def _mpa_limits(limits: Mapping[str, float] | None, names: Sequence[tuple[str, str]]) -> tuple[Limit, ...]:
    """The limit lines ``(key in limits, legend name)`` present in ``limits`` (Pa gauge), in MPa."""
    limits = limits or {}
    return tuple(Limit(name, float(limits[key]) / PA_PER_MPA) for key, name in names if limits.get(key) is not None)


def circuit_plots(signals: Sequence[str], limits: Mapping[str, float] | None = None) -> list[Plot]:
    """The power unit's plots: the supply side's pressures (with the relief setting), the return pressure on its
    own axis (it is two orders of magnitude lower), flows, the accumulator, the pump's swash plate."""
    sig = set(signals)
    plots = []
    for key, title, series, lim in (
            ("pressure", "supply pressures [MPa gauge]",
             [Series(n, n, 1 / PA_PER_MPA) for n in ("p_supply", "p_pump", "p_acc")],
             _mpa_limits(limits, [("relief", "relief cracks"), ("compensator", "compensator")])),
            ("return", "return pressure [MPa gauge]", [Series("p_return", "p_return", 1 / PA_PER_MPA)], ()),
            ("flow", "power unit flows [L/min]",
             [Series(n, n, LPM_PER_M3S) for n in ("Q_pump", "Q_valves_P", "Q_relief", "Q_acc", "Q_line",
                                                  "Q_valves_T", "Q_tank")], ()),
            ("accumulator", "accumulator gas volume [L]", [Series("V_gas", "V_gas", 1e3)], ()),
            ("pump", "pump displacement [0..1, 1 = full]", [Series("swash", "swash")], (Limit("full", 1.0),))):
        series = tuple(s for s in series if s.column in sig)
        if series:
            plots.append(Plot(key, title, series, question=ACTUATOR, limits=lim))
    return plots


def joint_plots(joint: str, signals: Sequence[str], nominal: tuple[float, float] | None = None,
                constant: Sequence[str] = (), limits: Mapping[str, float] | None = None) -> list[Plot]:
    """The plots of one joint, from the signals it has (a union over the runs of a comparison). ``constant``:
    the flags (:data:`FLAGS`) that keep one value over the run(s): recording properties instead of a line.
    ``limits``: the valve's pressures (Pa gauge) drawn on the pressure plot: ``supply``, ``cavitation``,
    ``relief`` (when known)."""
    if joint == CIRCUIT:
        return circuit_plots(signals, limits)
    sig = set(signals)
    valve = {"spool", "spool_cmd", "g", "x0"} <= sig
    faulted = any(s.startswith("fault_") for s in signals) or "faults_active" in sig
    plots: list[Plot] = []

    def add(key, title, series, question=TRACKING, **kw):
        series = tuple(s for s in series if s.column in sig)
        if series:
            plots.append(Plot(key, title, series, question=question, **kw))

    conv = CONVENTIONS.get(joint, "+ about the joint axis")
    add("angle", f"angle [rad], {conv}",
        [Series("q", "q"), Series("y", "y", primary=False), Series("ref", "ref", given=True)],
        fault_windows=faulted)
    add("error", "error q - ref [rad]", [Series("q - ref", "error")], fault_windows=faulted)
    torque = [Series("applied", "applied"), Series("dist", "disturbance", given=True)]
    if not valve:
        torque.insert(1, Series("u", "u", primary=False))
    add("torque", "torque [N m], + drives q up", torque, compare_title="applied torque [N m], + drives q up")
    if valve:
        add("spool", "spool [normalised, +-1 = full]",
            [Series("spool", "spool"), Series("cmd", "spool_cmd", primary=False),
             Series("x0+u/g", "u", derive="spool_u", primary=False)], question=ACTUATOR,
            limits=(Limit("+1", 1.0), Limit("-1", -1.0)), compare_title="spool position [normalised, +-1 = full]")
    add("pressure", "chamber pressures [MPa gauge]",
        [Series("p1 cap", "p1", 1 / PA_PER_MPA), Series("p2 rod", "p2", 1 / PA_PER_MPA)], question=ACTUATOR,
        limits=_mpa_limits(limits, [("supply", "supply"), ("relief", "relief"), ("cavitation", "cavitation")]))
    add("flow", "valve flows [L/min], + = in",
        [Series("Q_A", "Q_A", LPM_PER_M3S), Series("Q_B", "Q_B", LPM_PER_M3S)], question=ACTUATOR)
    add("piston", "piston [m, m/s], 0 = retracted",
        [Series("pos", "piston_pos"), Series("vel", "piston_vel", primary=False)], question=ACTUATOR,
        compare_title="piston position [m], 0 = retracted")
    faults = [s for s in signals if s.startswith("fault_")]
    if faults or "faults_active" in sig:
        add("faults", "faults [value while on, 0 = off]",
            [Series(s[len("fault_"):], s) for s in faults] + [Series("active", "faults_active")],
            question=ACTUATOR)
    if "s_over_kd" in sig:
        add("surface", "sliding surface / kd [rad/s]",
            [Series("s/kd", "s_over_kd"), Series("s_hat/kd", "s_hat_over_kd", primary=False)], question=OBSERVER,
            compare_title="sliding surface s / kd [rad/s]")
    else:
        add("surface", "sliding surface [rad/s]", [Series("s", "s"), Series("s_hat", "s_hat", primary=False)],
            question=OBSERVER, compare_title="sliding surface s [rad/s]")
    d_hat = _obs(signals, "D_hat")
    if d_hat:
        series = [Series("D_hat", d_hat)]
        title = "perturbation D [N m]"
        if nominal is not None and {"qdd", "qd", "u"} <= sig:
            series.append(Series("D_true", "u", derive="d_true", primary=False))
            title = f"perturbation D [N m], D_true = J qdd + B qd - u (J={nominal[0]:g}, B={nominal[1]:g})"
        add("perturbation", title, series, question=OBSERVER, compare_title="perturbation estimate D_hat [N m]")
    # the observer's errors: x1_hat and q (x2_hat and qd) overlap at a plot's scale, as ref and q do
    x1, x2 = _obs(signals, "x1_hat"), _obs(signals, "x2_hat")
    if x1 and "q" in sig:
        add("observer_q", "observer position error x1_hat - q [rad]",
            [Series("x1_hat - q", x1, derive="minus_q")], question=OBSERVER)
    if x2 and "qd" in sig:
        add("observer_qd", "observer velocity error x2_hat - qd [rad/s]",
            [Series("x2_hat - qd", x2, derive="minus_qd")], question=OBSERVER)
    add("pid", "PID terms [N m]", [Series("p", "p_term"), Series("i", "i_term", primary=False),
                                    Series("d", "d_term", primary=False)], question=OBSERVER,
        compare_title="PID p term [N m]")
    add("flags", "flags [0/1]", [Series(s, s) for s in FLAGS if s not in constant], question=OBSERVER)
    return plots


def _moving(col: np.ndarray) -> bool:
    col = np.asarray(col)
    return col.size > 0 and bool(np.nanmax(col) > np.nanmin(col))


def is_held(trace: Trace, joint: str) -> bool:
    """A joint held still: its reference is constant over the run and equal to its initial angle (the power
    unit's group is never held)."""
    if joint == CIRCUIT:
        return False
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
    held = [j for j in rest if j not in driven and j != CIRCUIT]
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


def indistinguishable_runs(traces: Mapping[str, Trace], tol: float = INDISTINGUISHABLE_REL
                           ) -> list[tuple[str, str, float, str, float]]:
    """Pairs of runs that are not bit-identical but whose outputs (every joint's q, qd and applied torque) differ
    by at most ``tol`` times the output's largest magnitude over both runs: (earlier label, later label, the
    largest relative difference, its column, that column's largest absolute difference in SI units). A run
    bit-identical to an earlier one (:func:`identical_runs`) is left out. Other columns (a PD law's s, which is kd
    times the conventional one) may differ: what the arm did is the same."""
    twins = {b for _, b in identical_runs(traces)}  # a later bit-identical run: said so instead
    labels = [p for p in traces if p not in twins]
    out = []
    for i, a in enumerate(labels):
        for b in labels[i + 1:]:
            if len(traces[a]) != len(traces[b]) or not len(traces[a]):
                continue
            worst = (-1.0, "", 0.0)
            for j in traces[a].joints:
                for sig in OUTPUTS:
                    ca, cb = traces[a].columns.get(f"{j}/{sig}"), traces[b].columns.get(f"{j}/{sig}")
                    if ca is None or cb is None:
                        continue
                    diff = float(np.nanmax(np.abs(np.asarray(ca, float) - np.asarray(cb, float))))
                    scale = max(float(np.nanmax(np.abs(ca))), float(np.nanmax(np.abs(cb))), 1e-300)
                    if not np.isfinite(diff):
                        diff = np.inf
                    if diff / scale > worst[0]:
                        worst = (diff / scale, f"{j}/{sig}", diff)
            if 0.0 <= worst[0] <= tol:
                out.append((a, b, *worst))
    return out


def close_text(rel: float, column: str, diff: float) -> str:
    """How close two indistinguishable runs are (:func:`indistinguishable_runs`)."""
    if diff == 0.0:
        return "the same outputs (q, qd, applied of every joint bit-identical; other columns differ)"
    return f"largest output difference {diff:.3g} in {column} ({rel:.2g} of its largest value)"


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
