"""Tests of hydrosim.outputs.metrics: each metric against a hand-computed or analytic case."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hydrosim.outputs.metrics import (
    METRIC_KEYS,
    STEP_METRIC_KEYS,
    db,
    joint_metrics,
    perturbation_rms_error,
    rms,
)

EXPECTED_KEYS = {
    "rms_error",
    "max_abs_error",
    "iae",
    "ise",
    "itae",
    "steady_state_error",
    "overshoot_pct",
    "rise_time_s",
    "settling_time_s",
    "u_rms",
    "u_peak",
    "u_total_variation_per_s",
}


def _assert_plain(m: dict) -> None:
    assert set(m) == EXPECTED_KEYS
    for k, v in m.items():
        assert v is None or type(v) is float, (k, type(v))
        assert v is None or math.isfinite(v), (k, v)
    json.dumps(m, allow_nan=False)


# --------------------------------------------------------------------------------------------------
# Tiny hand-worked array (non-uniform sampling)
# --------------------------------------------------------------------------------------------------
#   t   = [0,   1,    3,   4  ]      dt = [1, 2, 1], duration 4
#   q   = [1.5, -1.5, 1.5, 4  ]
#   ref = [0.5, 0.5,  1.0, 1  ]
#   e   = [1,   -2,   0.5, 3  ]      |e| = [1, 2, 0.5, 3]
#   u   = [0,   2,    -1,  -1 ]
#
# Left-rectangle (ZOH) integrals use samples 0..2 only (the last sample has no weight):
#   iae  = 1*1 + 2*2 + 0.5*1               = 5.5
#   ise  = 1*1 + 4*2 + 0.25*1              = 9.25
#   itae = (0)*1*1 + (1)*2*2 + (3)*0.5*1   = 0 + 4 + 1.5 = 5.5
# Sample RMS over all 4 samples:
#   rms_error = sqrt((1 + 4 + 0.25 + 9)/4) = sqrt(3.5625)
#   max_abs_error = 3
#   u_rms = sqrt((0 + 4 + 1 + 1)/4) = sqrt(1.5);  u_peak = 2
#   TV(u) = |2-0| + |-1-2| + |-1-(-1)| = 2 + 3 + 0 = 5  ->  5 / 4 s = 1.25 N m/s
HAND_T = [0.0, 1.0, 3.0, 4.0]
HAND_Q = [1.5, -1.5, 1.5, 4.0]
HAND_REF = [0.5, 0.5, 1.0, 1.0]
HAND_U = [0.0, 2.0, -1.0, -1.0]


def test_hand_array_tracking_and_effort():
    m = joint_metrics(HAND_T, HAND_Q, HAND_REF, HAND_U)
    _assert_plain(m)
    assert m["iae"] == pytest.approx(5.5)
    assert m["ise"] == pytest.approx(9.25)
    assert m["itae"] == pytest.approx(5.5)
    assert m["rms_error"] == pytest.approx(math.sqrt(3.5625))
    assert m["max_abs_error"] == pytest.approx(3.0)
    assert m["u_rms"] == pytest.approx(math.sqrt(1.5))
    assert m["u_peak"] == pytest.approx(2.0)
    assert m["u_total_variation_per_s"] == pytest.approx(1.25)
    for k in STEP_METRIC_KEYS:
        assert m[k] is None


def test_error_sign_convention_is_q_minus_ref():
    # e = q - ref = [+1, +1]: a signed metric would show it; iae/ise/max are sign-free, so check via a
    # step whose steady-state error must be q - x_to = 1.1 - 1 = +0.1 (signed, not |.|).
    t = [0.0, 1.0, 2.0]
    q = [0.0, 1.1, 1.1]
    m = joint_metrics(t, q, [0.0, 1.0, 1.0], [0.0, 0.0, 0.0], step=(0.0, 0.0, 1.0))
    # 3 post-step samples -> last ceil(0.3) = 1 sample -> 1.1 - 1 = +0.1
    assert m["steady_state_error"] == pytest.approx(0.1)


def test_itae_is_relative_to_first_sample_time():
    # Same hand data shifted by 100 s: t - t[0] is unchanged, so itae is unchanged (5.5).
    m = joint_metrics(np.array(HAND_T) + 100.0, HAND_Q, HAND_REF, HAND_U)
    assert m["itae"] == pytest.approx(5.5)
    assert m["iae"] == pytest.approx(5.5)


# --------------------------------------------------------------------------------------------------
# Tiny hand-worked step
# --------------------------------------------------------------------------------------------------
#   t = 0..9 (10 samples, dt = 1), step (t_step=0, x_from=0, x_to=1), A = 1, y_n = q
#   q = [0, 0.5, 1.0, 1.2, 1.0, 1.01, 1.0, 1.0, 1.0, 0.99]
# steady_state_error: last ceil(0.1*10) = 1 sample: 0.99 - 1 = -0.01
# overshoot: max(y_n) = 1.2 -> 20 %
# rise: 0.1 crossed between t=0 (0) and t=1 (0.5): 0 + (0.1-0)/(0.5-0)*1 = 0.2
#       0.9 crossed between t=1 (0.5) and t=2 (1.0): 1 + (0.9-0.5)/(1.0-0.5)*1 = 1.8
#       rise = 1.8 - 0.2 = 1.6 s
# settling (band 0.02): |q-1| = [1, .5, 0, .2, 0, .01, 0, 0, 0, .01]; last out-of-band index is 3
#       -> final in-band run starts at index 4 -> settling = t[4] - 0 = 4 s
STEP_T = np.arange(10.0)
STEP_Q = np.array([0.0, 0.5, 1.0, 1.2, 1.0, 1.01, 1.0, 1.0, 1.0, 0.99])


def test_hand_step():
    ref = np.ones(10)
    m = joint_metrics(STEP_T, STEP_Q, ref, np.zeros(10), step=(0.0, 0.0, 1.0))
    _assert_plain(m)
    assert m["steady_state_error"] == pytest.approx(-0.01)
    assert m["overshoot_pct"] == pytest.approx(20.0)
    assert m["rise_time_s"] == pytest.approx(1.6)
    assert m["settling_time_s"] == pytest.approx(4.0)


def test_hand_step_negative_direction_mirrors():
    # Step from 1 to 0 with q' = 1 - q: A = -1, y_n = (q' - 1)/(-1) = q, so overshoot, rise and settling
    # are identical; steady_state_error = q'[-1] - 0 = 1 - 0.99 = +0.01 (sign flips).
    q = 1.0 - STEP_Q
    m = joint_metrics(STEP_T, q, np.zeros(10), np.zeros(10), step=(0.0, 1.0, 0.0))
    assert m["steady_state_error"] == pytest.approx(0.01)
    assert m["overshoot_pct"] == pytest.approx(20.0)
    assert m["rise_time_s"] == pytest.approx(1.6)
    assert m["settling_time_s"] == pytest.approx(4.0)


def test_hand_step_scaled_amplitude_and_offset():
    # Step from 2 to 4 (A = 2) with q = 2 + 2*STEP_Q: y_n = STEP_Q, so same overshoot/rise/settling;
    # band is 0.02*2 = 0.04 on |q - 4| = 2*|STEP_Q - 1| -> same in/out pattern; sse = 2*(-0.01) = -0.02.
    q = 2.0 + 2.0 * STEP_Q
    m = joint_metrics(STEP_T, q, np.full(10, 4.0), np.zeros(10), step=(0.0, 2.0, 4.0))
    assert m["steady_state_error"] == pytest.approx(-0.02)
    assert m["overshoot_pct"] == pytest.approx(20.0)
    assert m["rise_time_s"] == pytest.approx(1.6)
    assert m["settling_time_s"] == pytest.approx(4.0)


def test_samples_before_t_step_are_ignored():
    # Prepend 3 pre-step samples at t = -3, -2, -1 with q = 5 (would be a 400 % overshoot and would be out
    # of band) -- they must be ignored. The step starts at t_step = 0, so the results equal test_hand_step.
    t = np.concatenate([[-3.0, -2.0, -1.0], STEP_T])
    q = np.concatenate([[5.0, 5.0, 5.0], STEP_Q])
    m = joint_metrics(t, q, np.ones(13), np.zeros(13), step=(0.0, 0.0, 1.0))
    assert m["overshoot_pct"] == pytest.approx(20.0)
    assert m["rise_time_s"] == pytest.approx(1.6)
    assert m["settling_time_s"] == pytest.approx(4.0)
    assert m["steady_state_error"] == pytest.approx(-0.01)


def test_settling_measured_from_t_step_not_t0():
    # t_step = 0.5 (between samples): post-step samples are t = 1..9, q from index 1 on.
    # Last out-of-band post-step sample is still t = 3 -> settling = t[4] - 0.5 = 3.5 s.
    # Rise: first post-step sample q(1) = 0.5 already >= 0.1 -> t10 = 1 (no extrapolation back);
    #       t90 = 1.8 as before -> rise = 0.8 s.
    m = joint_metrics(STEP_T, STEP_Q, np.ones(10), np.zeros(10), step=(0.5, 0.0, 1.0))
    assert m["settling_time_s"] == pytest.approx(3.5)
    assert m["rise_time_s"] == pytest.approx(0.8)


def test_steady_state_window_is_last_ten_percent():
    # 20 post-step samples -> window = last ceil(2.0) = 2 samples; q ends [..., 1.1, 1.3]
    # -> mean(q - 1) = (0.1 + 0.3)/2 = 0.2
    t = np.arange(20.0)
    q = np.ones(20)
    q[-2:] = [1.1, 1.3]
    q[0] = 0.0
    m = joint_metrics(t, q, np.ones(20), np.zeros(20), step=(0.0, 0.0, 1.0))
    assert m["steady_state_error"] == pytest.approx(0.2)
    # 11 post-step samples -> ceil(1.1) = 2 samples
    m = joint_metrics(t, q, np.ones(20), np.zeros(20), step=(9.0, 0.0, 1.0))
    assert m["steady_state_error"] == pytest.approx(0.2)
    # 30 post-step samples -> exactly 3 (float 0.1*30 = 3.0000000000000004 must not round up to 4);
    # q ends [..., 1.0, 1.3, 1.3, 1.3] -> mean(q - 1) over last 3 = 0.3
    t = np.arange(30.0)
    q = np.ones(30)
    q[0] = 0.0
    q[-3:] = 1.3
    m = joint_metrics(t, q, np.ones(30), np.zeros(30), step=(0.0, 0.0, 1.0))
    assert m["steady_state_error"] == pytest.approx(0.3)


# --------------------------------------------------------------------------------------------------
# Analytic responses
# --------------------------------------------------------------------------------------------------
def test_first_order_step_response():
    # q = 1 - exp(-t/tau): y_n = q reaches level L at t = -tau ln(1 - L):
    #   t10 = tau ln(10/9), t90 = tau ln(10)  -> rise = tau ln 9      (0.5 * 2.1972 = 1.0986 s)
    #   |q - 1| = exp(-t/tau) <= 0.02  for t >= tau ln 50             (0.5 * 3.9120 = 1.9560 s)
    #   no overshoot.
    # Error vs ref = 1: e = -exp(-t/tau), integrals on [0, T=5] (T/tau = 10):
    #   iae  = tau (1 - e^-10)      ~ 0.5
    #   ise  = tau/2 (1 - e^-20)    ~ 0.25
    #   itae = tau^2 (1 - 11 e^-10) ~ 0.25
    #   steady-state error: mean of -exp(-t/tau) over t in [4.5, 5] ~ -(e^-9 - e^-10) = -7.80e-5
    tau = 0.5
    t = np.linspace(0.0, 5.0, 50001)
    q = 1.0 - np.exp(-t / tau)
    m = joint_metrics(t, q, np.ones_like(t), np.zeros_like(t), step=(0.0, 0.0, 1.0))
    _assert_plain(m)
    assert m["rise_time_s"] == pytest.approx(tau * math.log(9.0), rel=0.01)
    assert m["settling_time_s"] == pytest.approx(tau * math.log(50.0), rel=0.01)
    assert m["overshoot_pct"] == 0.0
    assert m["iae"] == pytest.approx(tau * (1 - math.exp(-10)), rel=1e-3)
    assert m["ise"] == pytest.approx(tau / 2 * (1 - math.exp(-20)), rel=1e-3)
    assert m["itae"] == pytest.approx(tau**2 * (1 - 11 * math.exp(-10)), rel=1e-3)
    assert m["steady_state_error"] == pytest.approx(-(math.exp(-9) - math.exp(-10)), rel=0.01)
    assert m["max_abs_error"] == pytest.approx(1.0)


def test_second_order_underdamped_overshoot():
    # q = 1 - exp(-zeta wn t) / sqrt(1 - zeta^2) * sin(wd t + acos(zeta)),  wd = wn sqrt(1 - zeta^2)
    # Peak overshoot = exp(-zeta pi / sqrt(1 - zeta^2)); zeta = 0.3 -> exp(-0.98793) = 0.37233 -> 37.23 %
    zeta, wn = 0.3, 2.0 * math.pi
    wd = wn * math.sqrt(1 - zeta**2)
    t = np.linspace(0.0, 10.0, 100001)
    q = 1.0 - np.exp(-zeta * wn * t) / math.sqrt(1 - zeta**2) * np.sin(wd * t + math.acos(zeta))
    m = joint_metrics(t, q, np.ones_like(t), np.zeros_like(t), step=(0.0, 0.0, 1.0))
    _assert_plain(m)
    expected = 100.0 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    assert m["overshoot_pct"] == pytest.approx(expected, rel=0.005)
    # The envelope exp(-zeta wn t)/sqrt(1-zeta^2) is an upper bound of |q - 1|, so it is inside the 2 %
    # band by t = ln(50 / sqrt(1-zeta^2)) / (zeta wn) ~ 2.13 s at the latest.
    bound = math.log(50 / math.sqrt(1 - zeta**2)) / (zeta * wn)
    assert m["settling_time_s"] is not None and 0.0 < m["settling_time_s"] <= bound


# --------------------------------------------------------------------------------------------------
# None cases
# --------------------------------------------------------------------------------------------------
def test_never_settles_gives_none():
    # Undamped oscillation q = 1 - cos(t) around x_to = 1: |q - 1| = |cos t| leaves the band forever,
    # and the last sample (t = 20, |cos 20| = 0.41) is outside it.
    t = np.linspace(0.0, 20.0, 2001)
    q = 1.0 - np.cos(t)
    m = joint_metrics(t, q, np.ones_like(t), np.zeros_like(t), step=(0.0, 0.0, 1.0))
    _assert_plain(m)
    assert m["settling_time_s"] is None
    assert m["overshoot_pct"] == pytest.approx(100.0, rel=1e-3)  # max y_n = 2


def test_last_sample_outside_band_gives_none_even_if_settled_before():
    q = STEP_Q.copy()
    q[-1] = 1.05  # outside 2 % band
    m = joint_metrics(STEP_T, q, np.ones(10), np.zeros(10), step=(0.0, 0.0, 1.0))
    assert m["settling_time_s"] is None


def test_rise_never_reaching_ninety_percent_gives_none():
    # q saturates at 0.8 of the step: 0.1 is crossed but 0.9 never -> rise None; no overshoot;
    # never settles (|0.8 - 1| = 0.2 > 0.02); steady-state error = 0.8 - 1 = -0.2.
    t = np.linspace(0.0, 5.0, 501)
    q = 0.8 * (1.0 - np.exp(-t / 0.3))
    q[-60:] = 0.8
    m = joint_metrics(t, q, np.ones_like(t), np.zeros_like(t), step=(0.0, 0.0, 1.0))
    _assert_plain(m)
    assert m["rise_time_s"] is None
    assert m["settling_time_s"] is None
    assert m["overshoot_pct"] == 0.0
    assert m["steady_state_error"] == pytest.approx(-0.2)


def test_step_none_gives_none_step_metrics():
    m = joint_metrics(STEP_T, STEP_Q, np.ones(10), np.zeros(10), step=None)
    _assert_plain(m)
    for k in STEP_METRIC_KEYS:
        assert m[k] is None
    assert m["iae"] is not None


def test_zero_amplitude_step_gives_none():
    m = joint_metrics(STEP_T, STEP_Q, np.ones(10), np.zeros(10), step=(0.0, 1.0, 1.0))
    for k in STEP_METRIC_KEYS:
        assert m[k] is None


def test_step_after_last_sample_gives_none():
    m = joint_metrics(STEP_T, STEP_Q, np.ones(10), np.zeros(10), step=(100.0, 0.0, 1.0))
    for k in STEP_METRIC_KEYS:
        assert m[k] is None


# --------------------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("bad", ["q", "ref", "u"])
def test_unequal_lengths_raise_naming_argument(bad):
    args = {"t": [0.0, 1.0, 2.0], "q": [0.0, 1.0, 2.0], "ref": [0.0, 1.0, 2.0], "u": [0.0, 1.0, 2.0]}
    args[bad] = [0.0, 1.0]
    with pytest.raises(ValueError, match=bad):
        joint_metrics(args["t"], args["q"], args["ref"], args["u"])


def test_too_short_raises():
    with pytest.raises(ValueError, match="t"):
        joint_metrics([0.0], [0.0], [0.0], [0.0])


def test_non_increasing_time_raises():
    with pytest.raises(ValueError, match="t must be strictly increasing"):
        joint_metrics([0.0, 1.0, 1.0], [0, 0, 0], [0, 0, 0], [0, 0, 0])


def test_nan_input_raises():
    with pytest.raises(ValueError, match="q"):
        joint_metrics([0.0, 1.0], [0.0, float("nan")], [0.0, 0.0], [0.0, 0.0])


def test_2d_input_raises():
    with pytest.raises(ValueError, match="ref"):
        joint_metrics([0.0, 1.0], [0.0, 0.0], [[0.0, 0.0]], [0.0, 0.0])


def test_malformed_step_raises():
    with pytest.raises(ValueError, match="step"):
        joint_metrics(STEP_T, STEP_Q, np.ones(10), np.zeros(10), step=(0.0, 1.0))


# --------------------------------------------------------------------------------------------------
# Helpers and output types
# --------------------------------------------------------------------------------------------------
def test_rms_helper():
    # sqrt((9 + 16)/2) = sqrt(12.5)
    assert rms([3.0, -4.0]) == pytest.approx(math.sqrt(12.5))
    assert type(rms(np.array([1.0]))) is float
    with pytest.raises(ValueError):
        rms([])


def test_db_helper():
    # a float for a scalar (the report's gains), an array for an array (identify's Bode plot)
    assert db(10.0) == pytest.approx(20.0)
    assert type(db(-0.1 + 0.0j)) is float and db(-0.1 + 0.0j) == pytest.approx(-20.0)
    g = db(np.array([1.0, 1j * 100.0]))
    assert isinstance(g, np.ndarray) and g == pytest.approx([0.0, 40.0])
    with np.errstate(divide="ignore"):
        assert db(0.0) == -math.inf


def test_perturbation_rms_error():
    # estimate - truth = [1, -1, 3] -> sqrt((1 + 1 + 9)/3) = sqrt(11/3)
    assert perturbation_rms_error([1.0, 1.0, 5.0], [0.0, 2.0, 2.0]) == pytest.approx(math.sqrt(11 / 3))
    with pytest.raises(ValueError, match="truth"):
        perturbation_rms_error([1.0, 2.0], [1.0])


def test_keys_and_json_from_numpy_inputs():
    m = joint_metrics(
        np.arange(10, dtype=np.float32),
        STEP_Q.astype(np.float32),
        np.ones(10),
        np.zeros(10, int),
        step=(np.float64(0.0), np.int64(0), np.float32(1.0)),
    )
    _assert_plain(m)
    assert tuple(m) == METRIC_KEYS
    assert set(METRIC_KEYS) == EXPECTED_KEYS


@settings(max_examples=200, deadline=None)
@given(
    data=st.lists(
        st.tuples(
            st.floats(1e-3, 10.0),
            st.floats(-10.0, 10.0),
            st.floats(-10.0, 10.0),
            st.floats(-100.0, 100.0),
        ),
        min_size=2,
        max_size=30,
    ),
    step=st.one_of(st.none(), st.tuples(st.floats(-1.0, 50.0), st.floats(-3.0, 3.0), st.floats(-3.0, 3.0))),
)
def test_random_inputs_give_plain_json_floats(data, step):
    dts, q, ref, u = (np.array(c) for c in zip(*data, strict=True))
    t = np.concatenate([[0.0], np.cumsum(dts[1:])])
    m = joint_metrics(t, q, ref, u, step=step)
    _assert_plain(m)
    assert m["iae"] >= 0.0 and m["ise"] >= 0.0 and m["itae"] >= 0.0
    assert m["rms_error"] <= m["max_abs_error"] + 1e-12
    assert m["u_rms"] <= m["u_peak"] + 1e-12
    if m["overshoot_pct"] is not None:
        assert m["overshoot_pct"] >= 0.0
    if m["rise_time_s"] is not None:
        assert m["rise_time_s"] >= 0.0
    if m["settling_time_s"] is not None:
        assert m["settling_time_s"] >= 0.0
