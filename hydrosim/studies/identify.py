"""System identification of one joint: J and B of the equivalent-torque model J*th'' + B*th' = u.

``hydrosim identify [--joint elbow] [--method tsp|chirp] [--out DIR]`` calls :func:`identify`. It excites
the joint in closed loop (a weak PD loop around the operating point plus an excitation torque), measures
the frequency response from the total commanded torque u to the joint angle th, fits

    1/G(jw) = K - J*w^2 + j*B*w        (G = Theta/U; K = 0 is the paper's model, see below)

by weighted linear least squares over a band (default 0.1-3 Hz), and writes ``identify.json`` and a Bode
plot ``bode.png``. The method is the paper's "signal compression method" (Lee & Aoshima 1989): a
time-stretched pulse (TSP) applied periodically; a linear chirp is the alternative.

What is identifiable, and how it compares with the paper's Table 1
-------------------------------------------------------------------
The testbed's valve-controlled cylinder takes a normalised spool command x_cmd; the actuator turns the
joint's torque command into it as x_cmd = x0 + u/g, i.e. u = g*(x_cmd - x0) is an *equivalent torque*,
with x0 the spool offset that holds zero force and g the blocked-torque gain r*dF/dx_v (N m per unit
spool, pressures settled, th' = 0). From command-to-angle data only the ratio tau = J/B and the speed
gain K_w = g/B (rad/s per unit spool at steady state) are identifiable: multiplying g, J and B by the
same factor leaves x_cmd -> th unchanged. So J and B are only defined once g is fixed; with u expressed
in the equivalent torque above (g = 45,900 N m per unit spool for the reference valve) the numbers are
comparable with Table 1 (J = 303 kg m^2, B = 15,355 N m s/rad, tau = 19.7 ms): J is then the link
inertia plus what the actuator adds, B the flow-pressure (leakage, underlap, bleed) damping of the
valve as seen at the joint. Since u here is the *total* command (feedback + excitation), the loop
does not enter the estimate Theta/U at all.

What the identified values absorb:

- the spool lag: a 2nd-order spool (w_v, z_v) in front of a plant with damping B adds about
  B*2*z_v/w_v to J (+17 kg m^2 with a 200 Hz spool and z_v = 0.7, +57 with 60 Hz) and moves B a few %;
- Coulomb/viscous friction (raises B at small amplitude; the fit is of a describing function),
  hydraulic compliance (the ~10 Hz oil-column mode: keep the band well below it) and the operating
  point (moment arm, chamber pressures);
- gravity: its torque is smallest where link three hangs (elbow = 0 with the boom horizontal), but
  its *gradient* 0.5*M*g*L*cos(shoulder + elbow) = 3,172 N m/rad is largest there: a stiffness that,
  unmodelled, would swamp -J*w^2 below the pendulum frequency (0.5 Hz). The fit therefore includes a
  stiffness term K by default (``stiffness=True``): K absorbs the gravity gradient (and any other
  position feedback inside the plant), and J, B stay those of the paper's model. ``stiffness=False``
  fits the paper's two-parameter model as printed (right where the plant has no stiffness, e.g. the
  one-DOF ``mass_damper``);
- coupling: with the base and shoulder held by their PID loops (not rigid), the elbow's apparent J
  and B include the boom's response: with the ideal torque actuator the linearised arm predicts
  J = 296.7 instead of M[elbow, elbow] = 303 and a 10 % residual (the held boom's ~1.7 Hz mode; see
  tests/test_identify.py);
- the zero-order hold: the torque is held over each sample, which delays the response by half a
  sample. The measured FRF is multiplied by exp(+j*w*h/2) (h the trace's sample period; ``zoh=True``)
  so that J and B are those of the continuous-time plant; uncorrected, the delay would add B*h/2 to J
  (7.7 kg m^2 at h = 1 ms, 2.5 %).

Excitation
----------
TSP (:func:`tsp`): one period of N samples at fs, built by inverse FFT of
H(k) = exp(-j*pi*S*k^2/(K*N)) for the bins k = 1..K (K = floor(f_max*N/fs): the highest excited bin,
N: the period in samples, fs the joint's control rate), zero at DC and above f_max. The group delay of
bin k is S*k/K samples: the instantaneous frequency rises linearly from 0 to f_max over S samples. With
S = N (the default) the sweep fills the whole period, which gives the lowest crest factor for this flat
spectrum (peak/RMS about 1.7), and being built from whole bins it is exactly periodic (it wraps around
seamlessly). The period defaults to 1/band_low (bin 1 = the lowest band frequency, 10 s for 0.1 Hz);
the TSP is applied for ``periods`` periods (default 4), the first is discarded as the transient from rest
and the others are averaged before the FFT. Every excited bin then gets the same input power and the
FRF is read at the exact bins, with no leakage and no window.

Chirp (:func:`chirp`): after ``lead_s`` s (default 1/band_low) without excitation, in which the
scenario settles (the arm's shoulder PID needs a few seconds to take up the boom's weight from the
home pose), a linear sweep (scipy.signal.chirp) from band_low/2 to 1.5*band_high over ``sweep_s`` s
(default 3/band_low), cosine-tapered at both ends, then ``settle_s`` s (default 1/band_low) of zero
excitation while the loop brings the joint back to rest. Since the record after the lead-in starts and
ends at rest, its DFT satisfies Theta(k) = G(k)*U(k) exactly (a linear convolution that fits in the
record equals the circular one): the FRF is FFT(theta)/FFT(u) of that record, read at every bin in the
band (resolution 1/(sweep_s + settle_s), 0.025 Hz by default).

The loop: u = kp*(x_ref - y) + kd*(x_ref' - y') + u_exc(t) (:class:`ExcitationController`, y' the
backward difference of the measured angle). It only keeps the joint from drifting and damps the
transient from rest (with the ideal torque actuator the arm's elbow has no damping at all): defaults
kp = 15,000 N m/rad, kd = 3,000 N m s/rad put the slow closed-loop pole of the paper's plant at about
-0.8 rad/s (the transient has decayed by e^-8 after one 10 s period) and give the undamped arm elbow
(303 kg m^2, gravity stiffness 3,172 N m/rad) a 1.2 Hz loop with damping 0.64. Its bandwidth lies
inside the band, which is fine: in a noise-free simulation the loop does not bias Theta/U (U is
measured, not the excitation), and with sensor noise the noise enters U as extra excitation (theta is
the true angle ``<joint>/q``). Default excitation peaks: 6,000 N m (TSP) and 3,000 N m (chirp; a sine
at every instant, so more displacement per N m), about 0.13 and 0.065 of the reference valve's spool
range. The paper-like plant (B ~ 15,000) then moves within about -0.06..+0.15 rad (TSP) and +-0.1 rad
(chirp) of its operating point, the undamped torque-driven arm elbow within -0.30..+0.24 and +-0.17 rad
(elbow range [-0.90, 1.15] rad).

Fit
---
Stacking real and imaginary parts, Re(1/G) = K - J*w^2 and Im(1/G) = B*w are linear in (K, J, B).
Each bin's equation is divided by |1/G_meas| (a relative-error weighting: the misfit is measured as
|Y - Y_fit|/|Y|, which to first order is |G - G_fit|/|G|, so every bin counts equally whatever the
plant's gain, and multiplicative noise gets a uniform weight). The bins of both methods are linearly
spaced, so the upper part of the band, where -J*w^2 is visible (J*w/B = 0.37 at 3 Hz for Table 1), has
most of them. The residual is the RMS over the band of |G_fit - G_meas|/|G_meas|.
"""

from __future__ import annotations

import math
import signal
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from controllers.base import Controller
from hydrosim.core.scenario import Scenario, from_dict, load
from hydrosim.core.validate import check_choice, check_number
from hydrosim.errors import InputError, RunError
from hydrosim.interrupts import Interrupted, deferred_signals
from hydrosim.outputs.metrics import db

#: The actuator of the elbow in the default scenario (switch to {"kind": "servo_valve"} once it exists).
DEFAULT_ACTUATOR: dict[str, Any] = {"kind": "servo_valve"}

METHODS = ("tsp", "chirp")
DEFAULT_BAND_HZ = (0.1, 3.0)
#: default loop gains: N m/rad, N m s/rad
DEFAULT_KP = 15_000.0
DEFAULT_KD = 3_000.0
#: default excitation peak per method, N m (equivalent torque): 0.15 of the spool range of the elbow valve
#: (g = 45,920 N m per unit spool). Coulomb friction makes the identified values depend on the amplitude
#: (a describing function): on the default elbow J = 351/332/325 kg m^2 and B = 16,710/15,914/15,619 N m s/rad
#: at 4,000/6,900/10,000 N m (TSP); smaller excitations move less oil against the same friction.
DEFAULT_AMPLITUDE = {"tsp": 6_900.0, "chirp": 6_900.0}
DEFAULT_PERIODS = 4
JSON_NAME = "identify.json"
PLOT_NAME = "bode.png"


# --------------------------------------------------------------------------------------------------
# excitation signals


def tsp(n: int, fs: float, f_max: float, amplitude: float, *, stretch: int | None = None) -> np.ndarray:
    """One period (``n`` samples at ``fs`` Hz) of Aoshima's time-stretched pulse, peak ``amplitude``.

    Built by inverse FFT of H(k) = exp(-j*pi*S*k^2/(K*N)) on bins k = 1..K, K = floor(f_max*N/fs), zero
    at DC and above; N = ``n``, S = ``stretch`` (default N: the sweep from 0 to f_max fills the period).
    The magnitude spectrum is exactly flat on the excited bins; repeated, the signal is exactly periodic.
    """
    n = int(n)
    k_max = int(math.floor(f_max * n / fs + 1e-9))
    if n < 4 or not 1 <= k_max < n // 2:
        raise ValueError(f"tsp: need 1 <= floor(f_max*n/fs) < n/2, got n = {n}, fs = {fs}, f_max = {f_max}")
    s = n if stretch is None else int(stretch)
    k = np.arange(1, k_max + 1, dtype=float)
    spectrum = np.zeros(n // 2 + 1, dtype=complex)
    spectrum[1:k_max + 1] = np.exp(-1j * np.pi * s * k**2 / (k_max * n))
    x = np.fft.irfft(spectrum, n)
    return x * (amplitude / np.max(np.abs(x)))


def chirp(n: int, fs: float, f0: float, f1: float, amplitude: float, *, sweep: int | None = None,
          taper: float = 0.05) -> np.ndarray:
    """``n`` samples at ``fs`` Hz: a linear sweep f0 -> f1 Hz of peak ``amplitude`` over the first
    ``sweep`` samples (default all), cosine-tapered over the fraction ``taper`` at each end, then zeros."""
    from scipy.signal import chirp as sweep_signal
    from scipy.signal.windows import tukey

    n = int(n)
    m = n if sweep is None else int(sweep)
    if not 2 <= m <= n:
        raise ValueError(f"chirp: need 2 <= sweep <= n, got sweep = {m}, n = {n}")
    t = np.arange(m) / fs
    x = np.zeros(n)
    x[:m] = amplitude * sweep_signal(t, f0, m / fs, f1, method="linear", phi=-90.0) * tukey(m, 2.0 * taper)
    return x


# --------------------------------------------------------------------------------------------------
# the excitation controller


class ExcitationController(Controller):
    """u = kp*(x_d - y) + kd*(x_d' - y') + u_exc(t), y' the backward difference of y (position only).

    ``excitation``: samples of u_exc (N m) at this controller's period ``dt`` s, looked up at the sample
    index round((t - t0)/dt), cyclically when ``periodic`` (else zero after the end). Passed to
    :func:`hydrosim.run_scenario` as an object: ``controllers={"elbow": ExcitationController(...)}``.
    """

    name = "identify_excitation"
    signal_names = ("u_exc", "u_fb")
    needs_velocity = False

    def __init__(self, excitation: np.ndarray, dt: float, kp: float, kd: float = 0.0, *, periodic: bool = True):
        super().__init__()
        self.excitation = np.asarray(excitation, dtype=float)
        self.dt = float(dt)
        self.kp = float(kp)
        self.kd = float(kd)
        self.periodic = bool(periodic)
        self.reset(0.0, 0.0)

    def reset(self, t0: float, y0: float, y_dot0: float = 0.0) -> None:
        self._t0 = float(t0)
        self._y_prev = float(y0)
        for k in self._signals:
            self._signals[k] = 0.0

    def update(self, t, y, xd, xd_dot, xd_ddot, y_dot=0.0):
        k = int(round((t - self._t0) / self.dt))
        n = len(self.excitation)
        if self.periodic:
            u_exc = float(self.excitation[k % n])
        else:
            u_exc = float(self.excitation[k]) if 0 <= k < n else 0.0
        y_dot_est = (y - self._y_prev) / self.dt
        self._y_prev = y
        u_fb = self.kp * (xd - y) + self.kd * (xd_dot - y_dot_est)
        self._signals["u_exc"] = u_exc
        self._signals["u_fb"] = u_fb
        return u_fb + u_exc


# --------------------------------------------------------------------------------------------------
# FRF estimation and the fit


def frf_periodic(u: np.ndarray, theta: np.ndarray, period: int, *, skip: int = 1):
    """FRF Theta/U of a periodic test: drop ``skip`` periods, average the others, FFT one period.

    Returns (bins, G, spread): G at every bin k = 0..period//2 (frequency k/(period*h)), and the spread:
    per bin, the largest relative deviation of a single period's Theta/U from the average's (0 for a
    periodic steady state; transient, noise and nonlinearity raise it).
    """
    n_per = len(u) // period - skip
    if n_per < 1:
        raise ValueError(f"need at least {skip + 1} whole periods of {period} samples, got {len(u)} samples")
    seg = slice(skip * period, (skip + n_per) * period)
    uu = np.asarray(u[seg], dtype=float).reshape(n_per, period)
    tt = np.asarray(theta[seg], dtype=float).reshape(n_per, period)
    tt = tt - tt.mean()
    U, T = np.fft.rfft(uu, axis=1), np.fft.rfft(tt, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        G = T.mean(axis=0) / U.mean(axis=0)
        spread = np.max(np.abs(T / U / G - 1.0), axis=0) if n_per > 1 else np.zeros_like(G.real)
    return np.arange(period // 2 + 1), G, spread


def frf_transient(u: np.ndarray, theta: np.ndarray):
    """FRF Theta/U of a record that starts and ends at rest: the ratio of the DFTs of the whole record."""
    u = np.asarray(u, dtype=float)
    theta = np.asarray(theta, dtype=float)
    U, T = np.fft.rfft(u - u[0]), np.fft.rfft(theta - theta[0])
    with np.errstate(divide="ignore", invalid="ignore"):
        G = T / U
    return np.arange(len(u) // 2 + 1), G


def fit_jb(omega: np.ndarray, G: np.ndarray, *, stiffness: bool = True) -> dict[str, float]:
    """Fit 1/G(jw) = K - J*w^2 + j*B*w (K = 0 unless ``stiffness``) by weighted linear least squares.

    ``omega``: rad/s; ``G``: the measured FRF Theta/U (rad/(N m)). Each bin's complex equation is divided
    by |1/G| (relative-error weighting). Returns J (kg m^2), B (N m s/rad), K (N m/rad, None when not
    fitted) and the residual: the RMS over the bins of |G_fit - G|/|G|.
    """
    w = np.asarray(omega, dtype=float)
    G = np.asarray(G, dtype=complex)
    if w.shape != G.shape or w.size < (3 if stiffness else 2):
        raise ValueError(f"fit_jb: need matching omega and G with enough bins, got {w.shape} and {G.shape}")
    Y = 1.0 / G
    scale = 1.0 / np.abs(Y)
    zeros = np.zeros_like(w)
    # columns: J, B[, K]; rows: real parts, then imaginary parts
    cols_re = [-w**2, zeros] + ([np.ones_like(w)] if stiffness else [])
    cols_im = [zeros, w] + ([zeros] if stiffness else [])
    A = np.vstack([np.column_stack(cols_re) * scale[:, None], np.column_stack(cols_im) * scale[:, None]])
    b = np.concatenate([Y.real * scale, Y.imag * scale])
    x, *_ = np.linalg.lstsq(A, b, rcond=None)
    J, B = float(x[0]), float(x[1])
    K = float(x[2]) if stiffness else None
    G_fit = model_frf(w, J, B, K or 0.0)
    residual = float(np.sqrt(np.mean(np.abs(G_fit - G) ** 2 / np.abs(G) ** 2)))
    return {"J": J, "B": B, "K": K, "residual": residual}


def model_frf(omega, J: float, B: float, K: float = 0.0) -> np.ndarray:
    """G(jw) = 1/(K - J*w^2 + j*B*w), rad/(N m)."""
    w = np.asarray(omega, dtype=float)
    return 1.0 / (K - J * w**2 + 1j * B * w)


# --------------------------------------------------------------------------------------------------
# the default scenario and the entry point


def default_scenario(actuator: dict[str, Any] | None = None) -> Scenario:
    """The arm, elbow at 0 rad (link three hanging, boom horizontal), base and shoulder held by their
    default PIDs, physics_dt 1 ms; the elbow's actuator is ``actuator`` (default :data:`DEFAULT_ACTUATOR`)."""
    doc = {
        "name": "identify_elbow",
        "description": "identification of the elbow around the hanging position (hydrosim.studies.identify)",
        "duration": 1.0,  # set by identify()
        "physics_dt": 1e-3,
        "plant": {"model": "arm"},
        "joints": {"elbow": {"initial": {"q": 0.0, "qd": 0.0},
                             "actuator": dict(DEFAULT_ACTUATOR if actuator is None else actuator)}},
    }
    return from_dict(doc, "<identify default scenario>")


def _check_band(band_hz, fs: float) -> tuple[float, float]:
    if isinstance(band_hz, str):
        band_hz = band_hz.split(",")
    try:
        lo, hi = (float(v) for v in band_hz)
    except (TypeError, ValueError):
        shown = ",".join(str(v) for v in band_hz) if isinstance(band_hz, (list, tuple)) else str(band_hz)
        raise InputError("--band", shown, "expected two frequencies LOW,HIGH in Hz, e.g. 0.1,3") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo < hi <= fs / 20.0):
        raise InputError("--band", f"{band_hz[0]},{band_hz[1]}",
                         f"expected 0 < LOW < HIGH <= {fs / 20.0:g} Hz (a twentieth of the control rate)")
    return lo, hi


def identify(scenario: Scenario | str | Path | None = None, joint: str = "elbow", method: str = "tsp",
             out: str | Path | None = None, *, band_hz: Sequence[float] = DEFAULT_BAND_HZ,
             amplitude: float | None = None, kp: float | None = None, kd: float | None = None,
             periods: int = DEFAULT_PERIODS, period_s: float | None = None, sweep_s: float | None = None,
             settle_s: float | None = None, lead_s: float | None = None, seed: int | None = None,
             stiffness: bool = True, zoh: bool = True, progress: Any = None) -> dict:
    """Identify J and B of ``joint`` (see the module docstring); returns the identify.json document.

    ``scenario``: a Scenario, a scenario file, or None for :func:`default_scenario`. The joint is excited
    around its initial angle (its reference), the other joints keep the scenario's controllers.
    ``method``: "tsp" or "chirp"; ``band_hz``: (low, high) Hz fitted; ``amplitude``: excitation peak,
    N m (default :data:`DEFAULT_AMPLITUDE`); ``kp`` N m/rad, ``kd`` N m s/rad: the loop; ``periods``
    (TSP, >= 2, the first discarded) of ``period_s`` s (default 1/low); chirp: ``lead_s`` at rest
    (default 1/low), ``sweep_s`` (default 3/low), then ``settle_s`` at rest (default 1/low); ``band_hz``
    may also be a string "LOW,HIGH"; ``seed``: the scenario's seed (sensor noise);
    ``stiffness``: fit K too; ``zoh``: correct the half-sample hold delay. With ``out``, writes
    identify.json and bode.png into that directory atomically (it is replaced whole).

    Raises :class:`InputError` (source: the command-line flag) on bad options, :class:`RunError` if
    the simulation diverged or failed, :class:`IdentifyInterrupted` on a stop signal (the excitation run's
    rows so far written to ``out``). ``progress``: told the simulated time as the run goes.
    """
    from hydrosim.api import run_scenario

    check_choice(method, METHODS, "", "--method", "method")
    if scenario is None:
        sc = default_scenario()
    elif isinstance(scenario, Scenario):
        sc = scenario
    else:
        sc = load(scenario)
    check_choice(joint, sc.joint_names, "", "--joint", "joint")
    spec = sc.joint(joint)
    dt = spec.control_dt
    fs = 1.0 / dt
    lo, hi = _check_band(band_hz, fs)
    amp = check_number(DEFAULT_AMPLITUDE[method] if amplitude is None else amplitude, "", "--amplitude",
                       exclusive_minimum=0.0)
    kp = check_number(DEFAULT_KP if kp is None else kp, "", "--kp", minimum=0.0)
    kd = check_number(DEFAULT_KD if kd is None else kd, "", "--kd", minimum=0.0)
    if seed is not None:
        check_number(seed, "", "--seed", minimum=0, integer=True)

    settings: dict[str, Any] = {"amplitude": amp, "kp": kp, "kd": kd, "control_dt": dt,
                                "physics_dt": sc.physics_dt, "stiffness": bool(stiffness), "zoh": bool(zoh),
                                "weighting": "relative (each bin's equation divided by |1/G_meas|)"}
    if method == "tsp":
        periods = int(check_number(periods, "", "--periods", minimum=2, integer=True))
        period = check_number(1.0 / lo if period_s is None else period_s, "", "--period", exclusive_minimum=0.0)
        n = int(round(period / dt))
        period = n * dt
        if hi * period < 1.0 or lo * period < 1.0 - 1e-9:
            raise InputError("--period", f"{period:g}", f"expected a period >= 1/LOW = {1.0 / lo:g} s")
        excitation = tsp(n, fs, hi, amp)
        duration = periods * period
        settings.update({"period_s": period, "periods": periods, "discarded_periods": 1, "f_max_hz": hi,
                         "tsp_N": n, "tsp_K": int(math.floor(hi * n / fs + 1e-9)), "tsp_S": n})
    else:
        sweep = check_number(3.0 / lo if sweep_s is None else sweep_s, "", "--sweep", exclusive_minimum=0.0)
        settle = check_number(1.0 / lo if settle_s is None else settle_s, "", "--settle", minimum=0.0)
        lead = check_number(1.0 / lo if lead_s is None else lead_s, "", "--lead", minimum=0.0)
        f0, f1 = 0.5 * lo, min(1.5 * hi, fs / 4.0)
        n_lead, n_sweep = int(round(lead / dt)), int(round(sweep / dt))
        n = n_sweep + int(round(settle / dt))
        excitation = np.concatenate([np.zeros(n_lead), chirp(n, fs, f0, f1, amp, sweep=n_sweep)])
        duration = (n_lead + n) * dt
        settings.update({"lead_s": n_lead * dt, "sweep_s": n_sweep * dt, "settle_s": (n - n_sweep) * dt,
                         "f0_hz": f0, "f1_hz": f1, "taper": 0.05})

    overrides: dict[str, Any] = {"duration": duration}
    if seed is not None:
        overrides["seed"] = int(seed)
    sc = sc.replace(overrides)
    controller = ExcitationController(excitation, dt, kp, kd, periodic=(method == "tsp"))
    t0 = time.perf_counter()
    result = run_scenario(sc, controllers={joint: controller}, record=False, progress=progress)
    wall = time.perf_counter() - t0
    trace = result.trace
    if trace.status == "partial":  # a stop signal: the excitation run so far is what was done
        signum = getattr(result.interrupt, "signum", signal.SIGINT)
        if out is not None:
            from hydrosim.outputs.rundir import write_run

            with deferred_signals():
                write_run(out, result.scenario, trace, result.metrics, record=False)
        raise IdentifyInterrupted(signum, f"{trace.message}; the excitation run's rows so far are written to "
                                          f"{out}/ (no fit)" if out is not None else trace.message)
    if trace.status != "complete":
        raise RunError(trace.status, joint, float(trace.t[-1]) if len(trace) else 0.0, trace.message)

    u, q = trace.col(joint, "u"), trace.col(joint, "q")
    h = float(trace.t[1] - trace.t[0])  # the row period: u is held over it
    if method == "tsp":
        rows = int(round(settings["period_s"] / h))
        bins, G, spread = frf_periodic(u, q, rows, skip=1)
        f = bins / (rows * h)
        excited = (bins >= 1) & (bins <= settings["tsp_K"])
    else:
        start = int(round(settings["lead_s"] / h))
        bins, G = frf_transient(u[start:], q[start:])
        spread = None
        f = bins / ((len(u) - start) * h)
        excited = (f >= settings["f0_hz"]) & (f <= settings["f1_hz"])
    if zoh:
        G = G * np.exp(1j * 2.0 * np.pi * f * h / 2.0)
    in_band = excited & (f >= lo * (1 - 1e-9)) & (f <= hi * (1 + 1e-9)) & np.isfinite(G) & (G != 0)
    if in_band.sum() < (3 if stiffness else 2):
        raise InputError("--band", f"{lo:g},{hi:g}", f"expected a band with at least 3 frequency bins; "
                                                      f"the resolution is {f[1]:g} Hz")
    fit = fit_jb(2.0 * np.pi * f[in_band], G[in_band], stiffness=stiffness)

    doc: dict[str, Any] = {
        "joint": joint,
        "method": method,
        "J": fit["J"],
        "B": fit["B"],
        "K": fit["K"],
        "tau_s": fit["J"] / fit["B"] if fit["B"] != 0 else None,
        "band_hz": [lo, hi],
        "residual": fit["residual"],
        "units": {"J": "kg m^2", "B": "N m s/rad", "K": "N m/rad", "tau_s": "s", "band_hz": "Hz",
                  "residual": "RMS of |G_fit - G|/|G| over the band", "frf": "rad/(N m)"},
        "model": "J*th'' + B*th' + K*th = u (u: the joint's total torque command, equivalent torque, N m)",
        "scenario": sc.name,
        "actuator": spec.actuator.to_dict(),
        "settings": settings,
        "diagnostics": {
            "bins_fitted": int(in_band.sum()),
            "q_min": float(np.min(q)), "q_max": float(np.max(q)),
            "u_peak": float(np.max(np.abs(u))),
            "u_exc_peak": float(np.max(np.abs(excitation))),
            "period_spread": float(np.max(spread[in_band])) if spread is not None else None,
            "simulated_s": float(len(trace) * h),
            "wall_time_s": wall,
        },
        "frf": {"f_hz": f[excited].tolist(), "re": G[excited].real.tolist(), "im": G[excited].imag.tolist(),
                "in_band": in_band[excited].tolist()},
    }
    if out is not None:
        write_outputs(out, doc)
    return doc


class IdentifyInterrupted(Interrupted):
    """A stop signal during the excitation run: ``signum`` the signal, ``str()`` what was written."""

    def __init__(self, signum: int, message: str):
        super().__init__(signum)
        self.message = message

    def __str__(self) -> str:
        return self.message


# --------------------------------------------------------------------------------------------------
# outputs


def write_outputs(out: str | Path, doc: dict) -> Path:
    """Write identify.json and bode.png into the directory ``out``, atomically (replaced whole)."""
    from hydrosim.outputs.rundir import write_json, write_whole

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError("--out", str(out), "expected a directory path, but a file is there")

    def write(tmp: Path) -> None:
        write_json(tmp / JSON_NAME, doc)
        bode_plot(doc, tmp / PLOT_NAME)

    return write_whole(out, write)


def bode_plot(doc: dict, path: str | Path) -> None:
    """A Bode plot (magnitude in dB re 1 rad/(N m), phase in degrees) of the measured and fitted FRF."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    frf = doc["frf"]
    f = np.asarray(frf["f_hz"])
    G = np.asarray(frf["re"]) + 1j * np.asarray(frf["im"])
    band = np.asarray(frf["in_band"], dtype=bool)
    lo, hi = doc["band_hz"]
    fd = np.logspace(np.log10(f.min() / 1.5), np.log10(f.max() * 1.5), 400)
    Gf = model_frf(2.0 * np.pi * fd, doc["J"], doc["B"], doc["K"] or 0.0)

    def deg(x):
        return np.degrees(np.unwrap(np.angle(x)))

    fig = Figure(figsize=(8.0, 7.0), dpi=110)
    FigureCanvasAgg(fig)
    ax_m, ax_p = fig.subplots(2, 1, sharex=True)
    k_txt = "" if doc["K"] is None else f" + K th ({0.0 if abs(doc['K']) < 0.5 else doc['K']:,.0f} N m/rad)"
    fit_label = f"fit: J = {doc['J']:,.1f} kg m², B = {doc['B']:,.0f} N m s/rad{k_txt}"
    for ax, fn in ((ax_m, db), (ax_p, deg)):
        ax.axvspan(lo, hi, color="0.92", label=f"band fitted {lo:g}-{hi:g} Hz")
        if (~band).any():
            ax.plot(f[~band], fn(G)[~band], "o", ms=3, color="0.6", label="measured (outside the band)")
        ax.plot(f[band], fn(G)[band], "o", ms=3, color="tab:blue", label="measured")
        ax.plot(fd, fn(Gf), "-", color="tab:red", lw=1.5, label=fit_label)
        ax.set_xscale("log")
        ax.grid(True, which="both", alpha=0.3)
    ax_m.set_ylabel("|Θ/U| (dB re 1 rad/(N m))")
    ax_p.set_ylabel("phase of Θ/U (deg)")
    ax_p.set_xlabel("frequency (Hz)")
    ax_m.legend(loc="lower left", fontsize=8)
    fig.suptitle(f"{doc['joint']}: torque command to angle, {doc['method'].upper()} excitation "
                 f"(residual {100 * doc['residual']:.2f} %)")
    fig.tight_layout()
    fig.savefig(str(path), format="png")
