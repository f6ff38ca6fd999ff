"""Tracking and control-effort metrics of one joint's run, as plain Python floats.

Everything here is a pure function of numpy arrays (no MuJoCo). Conventions:

* Error is ``e = q - ref`` (the paper's convention), in rad.
* Time integrals use the left rectangle rule, consistent with a zero-order hold of the sampled
  signals: ``integral f dt = sum(f[k] * (t[k+1] - t[k]) for k < N-1)``. The last sample therefore
  carries no weight. No trapezoid rule is used anywhere. Sampling may be non-uniform.
* RMS values are plain sample RMS, ``sqrt(mean(x**2))`` over all N samples (not time-weighted;
  the time-weighted RMS of the error is ``sqrt(ise / (t[-1] - t[0]))``).
* Every returned value is a Python ``float`` or ``None`` (never a numpy scalar, never NaN), so the
  result is JSON-serialisable as is. Inputs must be finite.
* :func:`db` is the exception: a plain ``20 log10 |x|`` on a gain (a scalar or an array, real or complex),
  unchecked, so a zero gain is ``-inf``.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["METRIC_KEYS", "STEP_METRIC_KEYS", "db", "joint_metrics", "perturbation_rms_error", "rms"]

STEP_METRIC_KEYS = ("steady_state_error", "overshoot_pct", "rise_time_s", "settling_time_s")

METRIC_KEYS = (
    "rms_error",
    "max_abs_error",
    "iae",
    "ise",
    "itae",
    *STEP_METRIC_KEYS,
    "u_rms",
    "u_peak",
    "u_total_variation_per_s",
)

# Step-response parameters (fractions of the amplitude).
RISE_LOW = 0.1
RISE_HIGH = 0.9
SETTLING_BAND = 0.02


def _as_1d(name: str, x, min_len: int) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array, got shape {a.shape}")
    if a.size < min_len:
        raise ValueError(f"{name} must have at least {min_len} sample(s), got {a.size}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains non-finite values (NaN or inf)")
    return a


def rms(x) -> float:
    """Root mean square ``sqrt(mean(x**2))`` of a non-empty finite 1-D array, as a Python float."""
    a = _as_1d("x", x, 1)
    return float(np.sqrt(np.mean(a * a)))


def db(x):
    """``20 log10 |x|`` in dB of a gain x (real or complex): a Python float for a scalar, an array for an array.

    Not checked: ``|x| = 0`` gives ``-inf`` (with numpy's divide-by-zero warning), NaN gives NaN.
    """
    y = 20.0 * np.log10(np.abs(x))
    return float(y) if np.ndim(y) == 0 else y


def perturbation_rms_error(estimate, truth) -> float:
    """RMS of ``estimate - truth`` (same units as the inputs), e.g. for an observer's perturbation estimate.

    Both must be non-empty finite 1-D arrays of equal length; otherwise ``ValueError`` naming the argument.
    """
    est = _as_1d("estimate", estimate, 1)
    tru = _as_1d("truth", truth, 1)
    if tru.size != est.size:
        raise ValueError(f"truth has length {tru.size} but estimate has length {est.size}")
    return rms(est - tru)


def _crossing_time(t: np.ndarray, y: np.ndarray, level: float) -> float | None:
    """Instant at which ``y`` first reaches ``level`` (``y >= level``), linearly interpolated.

    If the first sample already satisfies it, that sample's time is returned (no extrapolation).
    """
    idx = np.flatnonzero(y >= level)
    if idx.size == 0:
        return None
    i = int(idx[0])
    if i == 0:
        return float(t[0])
    y0, y1 = float(y[i - 1]), float(y[i])
    t0, t1 = float(t[i - 1]), float(t[i])
    # y0 < level <= y1, so y1 > y0 and the division is safe.
    return t0 + (level - y0) / (y1 - y0) * (t1 - t0)


def _step_metrics(t: np.ndarray, q: np.ndarray, step) -> dict:
    none = dict.fromkeys(STEP_METRIC_KEYS)
    if step is None:
        return none
    try:
        t_step, x_from, x_to = (float(v) for v in step)
    except (TypeError, ValueError) as exc:
        raise ValueError(
            f"step must be None or a tuple (t_step, x_from, x_to) of numbers, got {step!r}"
        ) from exc
    if not all(math.isfinite(v) for v in (t_step, x_from, x_to)):
        raise ValueError(f"step contains non-finite values: {step!r}")
    amp = x_to - x_from
    if amp == 0.0:
        return none
    after = t >= t_step
    if not np.any(after):
        return none
    ts, qs = t[after], q[after]
    n = ts.size
    y = (qs - x_from) / amp

    # Steady-state error: mean of q - x_to over the last ceil(n / 10) post-step samples (integer
    # arithmetic: math.ceil(0.1 * 30) would give 4 through rounding).
    m = max(1, -(-n // 10))
    sse = float(np.mean(qs[-m:] - x_to))

    overshoot = float(max(0.0, float(np.max(y)) - 1.0) * 100.0)

    t10 = _crossing_time(ts, y, RISE_LOW)
    t90 = _crossing_time(ts, y, RISE_HIGH)
    rise = None if (t10 is None or t90 is None) else float(t90 - t10)

    in_band = np.abs(qs - x_to) <= SETTLING_BAND * abs(amp)
    if not in_band[-1]:
        settling = None
    else:
        out = np.flatnonzero(~in_band)
        first = 0 if out.size == 0 else int(out[-1]) + 1
        settling = float(ts[first] - t_step)

    return {
        "steady_state_error": sse,
        "overshoot_pct": overshoot,
        "rise_time_s": rise,
        "settling_time_s": settling,
    }


def joint_metrics(t, q, ref, u, *, step=None) -> dict:
    """Tracking, step-response and effort metrics of one joint.

    Args:
        t: (N,) sample times, s, strictly increasing (uniform or not), N >= 2.
        q: (N,) joint angle, rad.
        ref: (N,) reference angle, rad.
        u: (N,) commanded torque, N m.
        step: None, or ``(t_step, x_from, x_to)`` (s, rad, rad) describing a step-like reference from
            ``x_from`` to ``x_to`` starting at ``t_step``.

    Returns a dict with exactly the keys of ``METRIC_KEYS``; values are Python floats, or None when a
    metric cannot be computed. With ``e = q - ref``, ``dt[k] = t[k+1] - t[k]`` and integrals by the left
    rectangle (zero-order-hold) rule ``sum over k < N-1 of f[k] * dt[k]``:

    * ``rms_error`` (rad): ``sqrt(mean(e**2))`` over all N samples (sample RMS, unweighted).
    * ``max_abs_error`` (rad): ``max |e|`` over all samples.
    * ``iae`` (rad s): ``sum |e[k]| dt[k]``.
    * ``ise`` (rad^2 s): ``sum e[k]**2 dt[k]``.
    * ``itae`` (rad s^2): ``sum (t[k] - t[0]) |e[k]| dt[k]``.
    * ``u_rms`` (N m): ``sqrt(mean(u**2))`` over all N samples.
    * ``u_peak`` (N m): ``max |u|``.
    * ``u_total_variation_per_s`` (N m/s): ``sum |u[k+1] - u[k]|`` over k < N-1, divided by
      ``t[-1] - t[0]``.

    Step metrics are None when ``step`` is None, when ``x_to == x_from``, or when no sample has
    ``t >= t_step``. Otherwise, with amplitude ``A = x_to - x_from`` and the normalised response
    ``y_n = (q - x_from) / A`` taken only over the samples with ``t >= t_step`` (the "post-step samples",
    M of them):

    * ``steady_state_error`` (rad, signed): mean of ``q - x_to`` over the last ``max(1, ceil(0.1 M))``
      post-step samples (note: relative to ``x_to``, not to ``ref``).
    * ``overshoot_pct`` (%): ``max(0, max(y_n) - 1) * 100``.
    * ``rise_time_s`` (s): ``t90 - t10``, where ``tX`` is the instant ``y_n`` first reaches X (``y_n >= X``),
      found by linear interpolation between the crossing sample and the one before it (the first
      post-step sample's own time if it already satisfies it). None if 0.9 (or 0.1) is never reached.
    * ``settling_time_s`` (s): ``t[j] - t_step``, where j is the first post-step index from which
      ``|q - x_to| <= 0.02 |A|`` holds for every remaining sample to the end (2 % band, staying inside to
      the end; no interpolation). None if the last sample is outside the band.

    Raises:
        ValueError: naming the offending argument, if an array is not 1-D, has fewer than 2 samples, has a
            length different from ``t``, contains NaN/inf, if ``t`` is not strictly increasing, or if
            ``step`` is malformed.
    """
    ta = _as_1d("t", t, 2)
    arrays = {}
    for name, x in (("q", q), ("ref", ref), ("u", u)):
        a = _as_1d(name, x, 2)
        if a.size != ta.size:
            raise ValueError(f"{name} has length {a.size} but t has length {ta.size}")
        arrays[name] = a
    qa, ra, ua = arrays["q"], arrays["ref"], arrays["u"]
    dt = np.diff(ta)
    if not np.all(dt > 0):
        raise ValueError("t must be strictly increasing")
    duration = float(ta[-1] - ta[0])

    e = qa - ra
    abs_e = np.abs(e)
    w = dt  # ZOH weights of samples 0 .. N-2
    out = {
        "rms_error": rms(e),
        "max_abs_error": float(np.max(abs_e)),
        "iae": float(np.sum(abs_e[:-1] * w)),
        "ise": float(np.sum(e[:-1] ** 2 * w)),
        "itae": float(np.sum((ta[:-1] - ta[0]) * abs_e[:-1] * w)),
    }
    out.update(_step_metrics(ta, qa, step))
    out["u_rms"] = rms(ua)
    out["u_peak"] = float(np.max(np.abs(ua)))
    out["u_total_variation_per_s"] = float(np.sum(np.abs(np.diff(ua))) / duration)

    # Guard the contract: plain floats or None, never NaN/inf (inputs are finite, so this holds, but an
    # overflow could still produce inf).
    for key, v in out.items():
        if v is not None and not math.isfinite(v):
            out[key] = None
    return {k: out[k] for k in METRIC_KEYS}


def circuit_metrics(trace) -> dict:
    """The shared hydraulic circuit's entry of metrics.json (runs on a power unit, ``[hydraulics]``): its event
    counts (``relief_open_s``, ``accumulator_empty_s``, ``pump_at_flow_limit_s``: physics-step time with the
    relief valve passing flow, the accumulator's oil below 0.1 % of its volume, the pump at its flow limit;
    ``steps``) and the supply pressure's range (Pa) and the pumped and relieved volumes (m^3, trapezoid over
    the rows). Empty when the run has no circuit."""
    events = dict(trace.events.get("circuit", {}))
    if not events:
        return {}
    out = dict(events)
    t = np.asarray(trace.t, dtype=float)
    ps = trace.columns.get("circuit/p_supply")
    if ps is not None and len(t) >= 2:
        out["p_supply_min"] = float(np.min(ps))
        out["p_supply_max"] = float(np.max(ps))
        out["pumped_volume"] = float(np.trapezoid(trace.columns["circuit/Q_pump"], t))
        out["relief_volume"] = float(np.trapezoid(trace.columns["circuit/Q_relief"], t))
    return out

