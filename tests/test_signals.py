"""Tests of hydrosim.core.signals: values against closed forms, analytic derivatives against finite differences,
step_info, the scenario-table parser's errors, and the table round trip.

Finite differences: central, step H = 1e-5 s. For the signals below |x'''| <= ~1e3, so the truncation
error H^2 |x'''| / 6 is below ~2e-8 and rounding (~1e-16 |x| / H) below ~1e-10; the tolerance
FD_TOL * max(1, |analytic|) with FD_TOL = 1e-6 leaves a wide margin while still catching a wrong factor.
"""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest
import tomli_w
from hypothesis import given, settings
from hypothesis import strategies as st

from hydrosim.core.signals import (
    KINDS,
    ZERO,
    Chirp,
    Constant,
    Ramp,
    Sine,
    SmoothStep,
    Step,
    Sum,
    parse_signal,
    signal_to_dict,
)
from hydrosim.errors import InputError

H = 1e-5
FD_TOL = 1e-6
SRC = "scenarios/test.toml"
PATH = "joints.elbow.reference"

# One instance of every kind, with the points where x, x', x'' or x''' is discontinuous (finite
# differences are not taken within 1e-3 s of them: a jump of x''' alone already gives the central
# difference of x' an O(H) error, e.g. at the ends of a smooth_step blend).
SIGNALS = {
    "constant": (Constant(0.7), ()),
    "step": (Step(0.3, time=0.2, offset=-0.1), (0.2,)),
    "sine": (Sine(0.7, 3.0, phase=0.4, offset=0.2), ()),
    "cosine": (Sine(1.3, 2.0, phase=-0.3, offset=-0.5, cosine=True), ()),
    "chirp": (Chirp(0.5, 1.0, 8.0, 2.0, time=0.5, offset=0.1), (0.5, 2.5)),
    "ramp": (Ramp(2.0, time=0.5, duration=1.0, offset=-0.3), (0.5, 1.5)),
    "smooth_step": (SmoothStep(0.3, 2.0, time=0.5, offset=0.1), (0.5, 2.5)),
    "sum": (Sum((Step(0.2, 1.0), Sine(0.1, 5.0, phase=1.0), Constant(0.05),
                 Sum((SmoothStep(-0.4, 1.5, time=0.7), Ramp(0.3, time=0.1, duration=2.0))))),
            (1.0, 0.7, 2.2, 0.1, 2.1)),
}
T_END = 4.0


def _smooth_times(breaks, n=801):
    t = np.linspace(0.0, T_END, n)
    keep = np.ones_like(t, dtype=bool)
    for b in breaks:
        keep &= np.abs(t - b) > 1e-3
    return t[keep]


def _close(fd, exact, what):
    scale = np.maximum(1.0, np.abs(exact))
    err = np.abs(fd - exact) / scale
    assert np.all(err <= FD_TOL), f"{what}: worst scaled error {err.max():.3g} > {FD_TOL}"


def test_every_kind_is_covered():
    assert set(SIGNALS) == set(KINDS)


# --- value(): arrays and floats ---------------------------------------------------------------------------


@pytest.mark.parametrize("kind", list(SIGNALS))
def test_value_on_floats_returns_python_floats(kind):
    sig, _ = SIGNALS[kind]
    for t in (0.0, 0.3, 1.7, 3, np.float64(2.2)):
        out = sig.value(t)
        assert isinstance(out, tuple) and len(out) == 3
        assert all(type(v) is float for v in out), [type(v) for v in out]


@pytest.mark.parametrize("kind", list(SIGNALS))
def test_value_on_arrays_matches_float_evaluation(kind):
    sig, _ = SIGNALS[kind]
    t = np.linspace(0.0, T_END, 37)
    arrays = sig.value(t)
    for a in arrays:
        assert isinstance(a, np.ndarray) and a.shape == t.shape and a.dtype == float
    for i, ti in enumerate(t):
        x, xd, xdd = sig.value(float(ti))
        assert (arrays[0][i], arrays[1][i], arrays[2][i]) == pytest.approx((x, xd, xdd), rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("kind", list(SIGNALS))
def test_value_keeps_array_shape(kind):
    sig, _ = SIGNALS[kind]
    t = np.linspace(0.0, 3.0, 12).reshape(3, 4)
    x, xd, xdd = sig.value(t)
    assert x.shape == xd.shape == xdd.shape == (3, 4)
    np.testing.assert_allclose(x.ravel(), sig.value(t.ravel())[0], rtol=0, atol=0)


# --- analytic derivatives against central finite differences ------------------------------------------------


@pytest.mark.parametrize("kind", list(SIGNALS))
def test_first_derivative_matches_finite_difference_of_x(kind):
    sig, breaks = SIGNALS[kind]
    t = _smooth_times(breaks)
    _, xd, _ = sig.value(t)
    fd = (sig.value(t + H)[0] - sig.value(t - H)[0]) / (2 * H)
    _close(fd, xd, f"{kind} x'")


@pytest.mark.parametrize("kind", list(SIGNALS))
def test_second_derivative_matches_finite_difference_of_xdot(kind):
    sig, breaks = SIGNALS[kind]
    t = _smooth_times(breaks)
    _, _, xdd = sig.value(t)
    fd = (sig.value(t + H)[1] - sig.value(t - H)[1]) / (2 * H)
    _close(fd, xdd, f"{kind} x''")


def test_derivative_checks_are_not_vacuous():
    """The moving signals have non-trivial derivatives on the sampled times (else the FD tests prove little)."""
    for kind in ("sine", "cosine", "chirp", "smooth_step", "sum"):
        sig, breaks = SIGNALS[kind]
        _, xd, xdd = sig.value(_smooth_times(breaks))
        assert np.max(np.abs(xd)) > 0.1 and np.max(np.abs(xdd)) > 0.1, kind
    _, xd, _ = SIGNALS["ramp"][0].value(_smooth_times(SIGNALS["ramp"][1]))
    assert np.max(xd) == 2.0


@settings(max_examples=60, deadline=None)
@given(a=st.floats(-5, 5), w=st.floats(0.1, 10), ph=st.floats(-4, 4), off=st.floats(-2, 2),
       t=st.floats(0, 10), cos=st.booleans())
def test_sine_derivatives_property(a, w, ph, off, t, cos):
    sig = Sine(a, w, ph, off, cosine=cos)
    x, xd, xdd = sig.value(t)
    fd1 = (sig.value(t + H)[0] - sig.value(t - H)[0]) / (2 * H)
    fd2 = (sig.value(t + H)[1] - sig.value(t - H)[1]) / (2 * H)
    assert abs(fd1 - xd) <= FD_TOL * max(1.0, abs(xd))
    assert abs(fd2 - xdd) <= FD_TOL * max(1.0, abs(xdd))
    # x'' = -w^2 (x - offset) for any harmonic signal
    assert xdd == pytest.approx(-w * w * (x - off), abs=1e-9 * max(1.0, abs(a) * w * w))


# --- specific values ---------------------------------------------------------------------------------------


def test_constant():
    x, xd, xdd = Constant(-2.5).value(np.array([0.0, 1.0, 100.0]))
    np.testing.assert_array_equal(x, [-2.5, -2.5, -2.5])
    np.testing.assert_array_equal(xd, 0.0)
    np.testing.assert_array_equal(xdd, 0.0)
    assert ZERO.value(3.0) == (0.0, 0.0, 0.0)


def test_step_before_at_and_after_its_time():
    sig = Step(0.3, time=0.2, offset=0.1)
    assert sig.value(0.0)[0] == pytest.approx(0.1)
    assert sig.value(0.2 - 1e-9)[0] == pytest.approx(0.1)
    assert sig.value(0.2)[0] == pytest.approx(0.4)  # x = offset + amplitude for t >= time
    assert sig.value(5.0) == pytest.approx((0.4, 0.0, 0.0))
    assert Step(-1.0).value(0.0)[0] == -1.0  # default time 0


def test_sine_at_known_phases():
    a, w, ph, off = 2.0, math.pi, math.pi / 6, 1.0
    sig = Sine(a, w, phase=ph, offset=off)
    # t = 0: sin(pi/6) = 1/2
    assert sig.value(0.0) == pytest.approx((off + 1.0, a * w * math.cos(ph), -a * w * w * 0.5))
    # t = 1/3: argument pi/2, the crest
    assert sig.value(1 / 3) == pytest.approx((off + a, 0.0, -a * w * w), abs=1e-12)
    # t = 5/6: argument pi, a falling zero crossing
    assert sig.value(5 / 6) == pytest.approx((off, -a * w, 0.0), abs=1e-12)


def test_cosine_is_cos_of_the_same_argument():
    a, w, ph, off = 1.5, 2.0, 0.3, -0.2
    sig = Sine(a, w, phase=ph, offset=off, cosine=True)
    assert sig.kind == "cosine" and Sine(a, w).kind == "sine"
    t = np.linspace(0, 5, 51)
    x, xd, xdd = sig.value(t)
    np.testing.assert_allclose(x, off + a * np.cos(w * t + ph), atol=1e-12)
    np.testing.assert_allclose(xd, -a * w * np.sin(w * t + ph), atol=1e-12)
    np.testing.assert_allclose(xdd, -a * w * w * np.cos(w * t + ph), atol=1e-12)
    assert sig.value(0.0)[0] == pytest.approx(off + a * math.cos(ph))


def test_ramp_rises_then_saturates_after_duration():
    sig = Ramp(2.0, time=1.0, duration=0.5, offset=-1.0)
    assert sig.value(0.5) == pytest.approx((-1.0, 0.0, 0.0))  # before the start
    assert sig.value(1.25) == pytest.approx((-0.5, 2.0, 0.0))  # moving at the slope
    assert sig.value(1.5)[0] == pytest.approx(0.0)  # offset + slope * duration
    assert sig.value(1.5)[1] == 0.0
    assert sig.value(50.0) == pytest.approx((0.0, 0.0, 0.0))  # saturated, no velocity


def test_ramp_without_duration_never_saturates():
    sig = Ramp(-0.5, time=2.0)
    assert sig.duration == math.inf
    assert sig.value(1000.0) == pytest.approx((-0.5 * 998.0, -0.5, 0.0))


def test_smooth_step_endpoints_midpoint_and_peak_velocity():
    a, d, t0, off = 0.3, 2.0, 0.5, 0.1
    sig = SmoothStep(a, d, time=t0, offset=off)
    assert sig.value(0.0) == pytest.approx((off, 0.0, 0.0))
    assert sig.value(t0) == pytest.approx((off, 0.0, 0.0))
    assert sig.value(t0 + d) == pytest.approx((off + a, 0.0, 0.0), abs=1e-15)
    assert sig.value(t0 + 10 * d) == pytest.approx((off + a, 0.0, 0.0), abs=1e-15)
    x, xd, xdd = sig.value(t0 + d / 2)
    assert x == pytest.approx(off + 0.5 * a)
    # the quintic's peak velocity is 15/8 amplitude/duration, at mid-blend, where x'' = 0
    assert xd == pytest.approx(1.875 * a / d)
    assert xdd == pytest.approx(0.0, abs=1e-12)
    t = np.linspace(0, 4, 401)
    assert np.all(np.diff(sig.value(t)[0]) >= 0)  # monotone for a > 0
    assert np.max(sig.value(t)[1]) <= 1.875 * a / d + 1e-12


def test_chirp_before_its_start_is_the_offset():
    sig = Chirp(0.5, 1.0, 8.0, 2.0, time=0.5, offset=0.1)
    x, xd, xdd = sig.value(np.linspace(0.0, 0.49, 20))
    np.testing.assert_array_equal(x, 0.1)
    np.testing.assert_array_equal(xd, 0.0)
    np.testing.assert_array_equal(xdd, 0.0)


def _chirp_phase(tau, w0, w1, d):
    """Independent phase of the linear sweep (then constant frequency w1)."""
    tau = np.asarray(tau, dtype=float)
    inside = w0 * tau + (w1 - w0) * tau**2 / (2 * d)
    end = w0 * d + (w1 - w0) * d / 2
    return np.where(tau <= d, inside, end + w1 * (tau - d))


def test_chirp_instantaneous_frequency_via_derivative():
    a, w0, w1, d, t0, off = 0.5, 1.0, 8.0, 2.0, 0.5, 0.1
    sig = Chirp(a, w0, w1, d, time=t0, offset=off)
    tau = np.linspace(0.01, 3.5, 300)
    phase = _chirp_phase(tau, w0, w1, d)
    x, xd, _ = sig.value(t0 + tau)
    np.testing.assert_allclose(x, off + a * np.sin(phase), atol=1e-12)
    # x' = A cos(phase) * omega_inst; divide out where cos(phase) is not small
    ok = np.abs(np.cos(phase)) > 0.2
    w_inst = xd[ok] / (a * np.cos(phase[ok]))
    expected = np.where(tau[ok] <= d, w0 + (w1 - w0) * tau[ok] / d, w1)
    np.testing.assert_allclose(w_inst, expected, rtol=1e-10)


def test_chirp_zero_crossings_follow_the_linear_sweep():
    """Zero crossings of x - offset are at phase = k pi: tau_k solves rate/2 tau^2 + w0 tau = k pi."""
    a, w0, w1, d, t0, off = 1.0, 2.0, 20.0, 3.0, 0.0, 0.0
    sig = Chirp(a, w0, w1, d, time=t0, offset=off)
    t = np.linspace(1e-6, d, 600_001)
    x = sig.value(t)[0] - off
    idx = np.nonzero(np.sign(x[:-1]) != np.sign(x[1:]))[0]
    # linear interpolation of each crossing
    crossings = t[idx] - x[idx] * (t[idx + 1] - t[idx]) / (x[idx + 1] - x[idx])
    rate = (w1 - w0) / d
    k = np.arange(1, len(crossings) + 1)
    expected = (-w0 + np.sqrt(w0 * w0 + 2 * rate * k * math.pi)) / rate
    assert len(crossings) == int(_chirp_phase(d, w0, w1, d) // math.pi)  # no crossing missed or extra
    np.testing.assert_allclose(crossings, expected, atol=1e-6)
    # the spacing shrinks as the frequency rises: half period pi / omega_inst at the midpoint
    spacing = np.diff(crossings)
    mid = 0.5 * (crossings[1:] + crossings[:-1])
    np.testing.assert_allclose(spacing, math.pi / (w0 + rate * mid), rtol=2e-3)


def test_chirp_after_the_sweep_holds_omega1_and_is_continuous():
    a, w0, w1, d, t0 = 0.5, 1.0, 8.0, 2.0, 0.5
    sig = Chirp(a, w0, w1, d, time=t0)
    tend = t0 + d
    left, right = sig.value(tend - 1e-9), sig.value(tend + 1e-9)
    assert right[0] == pytest.approx(left[0], abs=1e-7)
    assert right[1] == pytest.approx(left[1], abs=1e-6)
    # beyond the sweep: a pure sinusoid of omega1, so x'' = -omega1^2 (x - offset)
    t = np.linspace(tend + 0.01, tend + 5, 200)
    x, _, xdd = sig.value(t)
    np.testing.assert_allclose(xdd, -w1 * w1 * x, atol=1e-10)


def test_sum_is_termwise_sum():
    sig, _ = SIGNALS["sum"]
    t = np.linspace(0, T_END, 101)
    parts = [term.value(t) for term in sig.terms]
    for i in range(3):
        np.testing.assert_allclose(sig.value(t)[i], sum(p[i] for p in parts), atol=1e-15)
    assert sig.value(2.5) == pytest.approx(tuple(sum(p) for p in zip(*(tm.value(2.5) for tm in sig.terms),
                                                                       strict=True)))


# --- step_info -----------------------------------------------------------------------------------------------


def test_step_info():
    assert Step(0.3, time=0.2, offset=0.1).step_info() == pytest.approx((0.2, 0.1, 0.4))
    assert SmoothStep(-0.5, 2.0, time=1.0, offset=0.25).step_info() == pytest.approx((1.0, 0.25, -0.25))
    assert Sum((Step(0.3, time=0.2), Constant(0.5))).step_info() == pytest.approx((0.2, 0.5, 0.8))
    assert Sum((Constant(1.0), SmoothStep(1.0, 1.0, time=0.5, offset=0.1), Constant(-0.25))).step_info() \
        == pytest.approx((0.5, 0.85, 1.85))


@pytest.mark.parametrize("sig", [
    Sine(1.0, 1.0), Sine(1.0, 1.0, cosine=True), Constant(1.0), Ramp(1.0), Chirp(1.0, 1.0, 2.0, 1.0),
    Sum((Step(1.0), Sine(0.1, 1.0))), Sum((Step(1.0), Step(1.0, time=1.0))), Sum((Constant(1.0),)),
])
def test_step_info_none_for_non_steps(sig):
    assert sig.step_info() is None


def test_step_info_values_agree_with_the_signal():
    for sig in (Step(0.3, time=0.2, offset=0.1), SmoothStep(0.3, 2.0, time=0.5, offset=0.1),
                Sum((Step(0.3, time=0.2), Constant(0.5)))):
        t0, x0, x1 = sig.step_info()
        assert sig.value(t0 - 1e-6)[0] == pytest.approx(x0)
        assert sig.value(t0 + 100.0)[0] == pytest.approx(x1)


# --- parse_signal --------------------------------------------------------------------------------------------


def _parse_err(spec, path=PATH) -> str:
    with pytest.raises(InputError) as info:
        parse_signal(spec, path, SRC)
    msg = str(info.value)
    assert msg.startswith(f"{SRC}: ")
    assert "\n" not in msg
    return msg


def test_parse_every_kind():
    cases = {
        "constant": ({"kind": "constant", "value": 0.7}, Constant(0.7)),
        "step": ({"kind": "step", "amplitude": 0.3, "time": 0.2}, Step(0.3, 0.2, 0.0)),
        "sine": ({"kind": "sine", "amplitude": 1, "omega": 2}, Sine(1.0, 2.0)),
        "cosine": ({"kind": "cosine", "amplitude": 1, "omega": 2, "phase": 0.5, "offset": 1},
                   Sine(1.0, 2.0, 0.5, 1.0, cosine=True)),
        "chirp": ({"kind": "chirp", "amplitude": 1, "omega0": 1, "omega1": 5, "duration": 2},
                  Chirp(1.0, 1.0, 5.0, 2.0)),
        "ramp": ({"kind": "ramp", "slope": 0.5}, Ramp(0.5, 0.0, math.inf, 0.0)),
        "smooth_step": ({"kind": "smooth_step", "amplitude": 0.3, "duration": 2, "time": 0.5},
                        SmoothStep(0.3, 2.0, 0.5, 0.0)),
        "sum": ({"kind": "sum", "terms": [{"kind": "constant", "value": 1}, {"kind": "step", "amplitude": 2}]},
                Sum((Constant(1.0), Step(2.0)))),
    }
    assert set(cases) == set(KINDS)
    for kind, (spec, expected) in cases.items():
        got = parse_signal(spec, PATH, SRC)
        assert got == expected, kind
        assert got.kind == kind


def test_parse_unknown_kind_suggests():
    msg = _parse_err({"kind": "sin", "amplitude": 1, "omega": 1})
    assert f"{PATH}.kind: unknown value 'sin' (did you mean 'sine'?)" in msg
    assert "smooth_step" in msg  # the choices are listed
    assert "did you mean 'smooth_step'" in _parse_err({"kind": "smoothstep", "amplitude": 1, "duration": 1})


def test_parse_unknown_key_suggests():
    msg = _parse_err({"kind": "sine", "amplitude": 1, "omega": 1, "phse": 0.1})
    assert f"{PATH}.phse: unknown key (did you mean 'phase'?)" in msg
    # a key valid for another kind is still unknown here
    assert f"{PATH}.omega: unknown key" in _parse_err({"kind": "step", "amplitude": 1, "omega": 1})


def test_parse_missing_keys():
    assert f"{PATH}.omega: missing value" in _parse_err({"kind": "sine", "amplitude": 1})
    assert f"{PATH}.amplitude: missing value" in _parse_err({"kind": "step"})
    assert f"{PATH}.duration: missing value" in _parse_err({"kind": "smooth_step", "amplitude": 1})
    assert f"{PATH}.kind: missing value" in _parse_err({"amplitude": 1})


@pytest.mark.parametrize("spec", [3.0, "step", [1, 2], None])
def test_parse_non_table(spec):
    assert f"{PATH}: expected a signal table with a 'kind'" in _parse_err(spec)


@pytest.mark.parametrize("value, got", [("0.3", "string '0.3'"), (True, "boolean true"), ([0.3], "an array")])
def test_parse_non_number(value, got):
    assert f"{PATH}.amplitude: expected a number, got {got}" in _parse_err({"kind": "step", "amplitude": value})


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("key", ["amplitude", "omega", "offset"])
def test_parse_non_finite(key, value):
    spec = {"kind": "sine", "amplitude": 1.0, "omega": 1.0, key: value}
    assert f"{PATH}.{key}: expected a finite number, got {value}" in _parse_err(spec)


@pytest.mark.parametrize("spec, key", [
    ({"kind": "sine", "amplitude": 1, "omega": -1}, "omega"),
    ({"kind": "cosine", "amplitude": 1, "omega": -0.1}, "omega"),
    ({"kind": "chirp", "amplitude": 1, "omega0": -1, "omega1": 2, "duration": 1}, "omega0"),
    ({"kind": "chirp", "amplitude": 1, "omega0": 1, "omega1": -2, "duration": 1}, "omega1"),
])
def test_parse_negative_omega(spec, key):
    assert f"{PATH}.{key}: expected a number >= 0.0, got -" in _parse_err(spec)


@pytest.mark.parametrize("spec", [
    {"kind": "chirp", "amplitude": 1, "omega0": 1, "omega1": 2, "duration": 0},
    {"kind": "smooth_step", "amplitude": 1, "duration": 0.0},
    {"kind": "smooth_step", "amplitude": 1, "duration": -2},
    {"kind": "ramp", "slope": 1, "duration": 0},
])
def test_parse_non_positive_duration(spec):
    assert f"{PATH}.duration: expected a number > 0.0" in _parse_err(spec)


@pytest.mark.parametrize("kind", ["step", "chirp", "ramp", "smooth_step"])
def test_parse_negative_start_time(kind):
    spec = {"step": {"amplitude": 1}, "chirp": {"amplitude": 1, "omega0": 1, "omega1": 2, "duration": 1},
            "ramp": {"slope": 1}, "smooth_step": {"amplitude": 1, "duration": 1}}[kind]
    assert f"{PATH}.time: expected a number >= 0.0, got -0.5" in _parse_err({"kind": kind, "time": -0.5, **spec})


@pytest.mark.parametrize("terms", [[], None, "x", {"kind": "constant", "value": 1}])
def test_parse_sum_needs_non_empty_terms(terms):
    spec = {"kind": "sum"} if terms is None else {"kind": "sum", "terms": terms}
    assert f"{PATH}.terms: expected a non-empty array of signal tables" in _parse_err(spec)


def test_parse_nested_error_names_the_term_index():
    spec = {"kind": "sum", "terms": [{"kind": "constant", "value": 0.1},
                                     {"kind": "sine", "amplitude": 1, "omega": -2}]}
    msg = _parse_err(spec)
    assert msg.startswith(f"{SRC}: joints.elbow.reference.terms[1].omega: expected a number >= 0.0")
    deep = {"kind": "sum", "terms": [{"kind": "sum", "terms": [{"kind": "step", "amplitude": 1},
                                                               {"kind": "ramp", "slpe": 1}]}]}
    assert f"{PATH}.terms[0].terms[1].slpe: unknown key (did you mean 'slope'?)" in _parse_err(deep)
    assert f"{PATH}.terms[0]: expected a signal table" in _parse_err({"kind": "sum", "terms": [3]})


def test_parse_error_uses_the_given_path():
    msg = _parse_err({"kind": "step"}, path="joints.base.disturbance")
    assert msg == f"{SRC}: joints.base.disturbance.amplitude: missing value"


# --- round trip ------------------------------------------------------------------------------------------------

ROUND_TRIP = [
    {"kind": "constant", "value": -0.25},
    {"kind": "step", "amplitude": 0.3, "time": 0.2, "offset": 0.1},
    {"kind": "step", "amplitude": 1},
    {"kind": "sine", "amplitude": 0.4, "omega": 0.5},
    {"kind": "cosine", "amplitude": 0.4, "omega": 0.5, "phase": 1.0, "offset": -0.2},
    {"kind": "chirp", "amplitude": 1, "omega0": 0.5, "omega1": 8, "duration": 3, "time": 1, "offset": 0.2},
    {"kind": "ramp", "slope": 0.1},
    {"kind": "ramp", "slope": -0.1, "time": 1, "duration": 2, "offset": 0.3},
    {"kind": "smooth_step", "amplitude": 0.3, "time": 0.5, "duration": 2.0},
    {"kind": "sum", "terms": [{"kind": "constant", "value": 0.5}, {"kind": "sine", "amplitude": 1, "omega": 2},
                              {"kind": "sum", "terms": [{"kind": "ramp", "slope": 1, "duration": 1}]}]},
]


@pytest.mark.parametrize("spec", ROUND_TRIP, ids=[s["kind"] for s in ROUND_TRIP])
def test_signal_to_dict_round_trips(spec):
    sig = parse_signal(spec, PATH, SRC)
    table = signal_to_dict(sig)
    assert table["kind"] == spec["kind"]
    again = parse_signal(table, PATH, SRC)
    assert again == sig
    assert signal_to_dict(again) == table
    # the table is what goes into scenario.toml: it must survive TOML as well
    via_toml = tomllib.loads(tomli_w.dumps({"s": table}))["s"]
    assert parse_signal(via_toml, PATH, SRC) == sig
    t = np.linspace(0, 5, 51)
    for a, b in zip(sig.value(t), again.value(t), strict=True):
        np.testing.assert_array_equal(a, b)


def test_signal_to_dict_fills_defaults_and_omits_infinite_duration():
    assert signal_to_dict(parse_signal({"kind": "step", "amplitude": 1}, PATH, SRC)) == \
        {"kind": "step", "amplitude": 1.0, "time": 0.0, "offset": 0.0}
    ramp = signal_to_dict(Ramp(0.5))
    assert "duration" not in ramp
    assert ramp == {"kind": "ramp", "slope": 0.5, "time": 0.0, "offset": 0.0}


@settings(max_examples=50, deadline=None)
@given(a=st.floats(-1e3, 1e3), w0=st.floats(0, 100), w1=st.floats(0, 100), d=st.floats(1e-3, 100),
       t=st.floats(0, 100), off=st.floats(-1e3, 1e3))
def test_chirp_round_trip_property(a, w0, w1, d, t, off):
    spec = {"kind": "chirp", "amplitude": a, "omega0": w0, "omega1": w1, "duration": d, "time": t, "offset": off}
    sig = parse_signal(spec, PATH, SRC)
    assert sig == Chirp(a, w0, w1, d, t, off)
    assert parse_signal(signal_to_dict(sig), PATH, SRC) == sig
