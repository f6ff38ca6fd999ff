"""System identification (hydrosim.studies.identify): excitation, FRF fit, and J, B recovered through MuJoCo."""

from __future__ import annotations

import json
import math

import mujoco
import numpy as np
import pytest

import hydrosim
from hydrosim.core.simulation import build_model
from hydrosim.errors import InputError
from hydrosim.studies.identify import (
    DEFAULT_KD,
    DEFAULT_KP,
    ExcitationController,
    chirp,
    default_scenario,
    fit_jb,
    frf_periodic,
    identify,
    model_frf,
    tsp,
)

pytestmark = pytest.mark.slow  # make check leaves this module out; make test runs it

J_PAPER, B_PAPER = 303.0, 15_355.0


@pytest.fixture(scope="module")
def mass_damper():
    return hydrosim.from_dict({"name": "md_identify", "duration": 1.0, "physics_dt": 1e-3,
                               "plant": {"model": "mass_damper", "J": J_PAPER, "B": B_PAPER}})


# ----------------------------------------------------------------------------------------------- excitation

def test_tsp_flat_spectrum_periodic_and_swept():
    n, fs, f_max, amp = 10_000, 1000.0, 3.0, 6000.0
    x = tsp(n, fs, f_max, amp)
    assert x.shape == (n,)
    assert np.max(np.abs(x)) == pytest.approx(amp)
    X = np.fft.rfft(x)
    k_max = 30  # f_max * n / fs
    mag = np.abs(X[1:k_max + 1])
    assert 20 * np.log10(mag.max() / mag.min()) < 0.1  # flat within 0.1 dB (exactly flat by construction)
    assert np.abs(X[0]) < 1e-9 * mag.max()  # no DC: the joint does not drift
    assert np.abs(X[k_max + 1:]).max() < 1e-9 * mag.max()  # nothing above f_max
    # periodic: two periods back to back are a signal of period n (odd bins of the 2n-point DFT vanish),
    # and the wrap-around is no larger a jump than any step inside the period
    X2 = np.fft.rfft(np.tile(x, 2))
    assert np.abs(X2[1::2]).max() < 1e-9 * np.abs(X2).max()
    assert abs(x[0] - x[-1]) <= np.max(np.abs(np.diff(x)))
    # S = N: the instantaneous frequency rises from 0 to f_max over the period, so the first quarter of
    # the period holds mostly the lowest quarter of the band
    q = np.abs(np.fft.rfft(x[: n // 4], n)) ** 2
    assert q[: k_max // 4 + 3].sum() / q.sum() > 0.8
    # a sweep: a low crest factor (peak/RMS; a single pulse would have sqrt(n/(2K)) = 13)
    assert np.max(np.abs(x)) / np.sqrt(np.mean(x**2)) < 2.0


def test_tsp_rejects_an_empty_band():
    with pytest.raises(ValueError):
        tsp(1000, 1000.0, 0.5, 1.0)  # f_max below the first bin (1 Hz)


def test_chirp_tapered_sweep_then_rest():
    fs = 1000.0
    x = chirp(5000, fs, 0.5, 5.0, 100.0, sweep=4000)
    assert x[0] == 0.0 and np.all(x[3999:] == 0.0)
    assert np.max(np.abs(x)) <= 100.0 + 1e-9
    assert np.max(np.abs(x[1000:3000])) > 99.0


def test_excitation_controller_law_and_lookup():
    exc = np.array([1.0, 2.0, 3.0])
    c = ExcitationController(exc, 0.01, kp=10.0, kd=2.0)
    c.reset(0.0, 0.5)
    assert c.update(0.0, 0.5, 0.0, 0.0, 0.0) == pytest.approx(10 * -0.5 + 1.0)
    # y' is the backward difference of y: (0.6 - 0.5)/0.01 = 10 rad/s
    assert c.update(0.01, 0.6, 0.0, 0.0, 0.0) == pytest.approx(10 * -0.6 - 2 * 10.0 + 2.0)
    assert c.signals["u_exc"] == 2.0
    assert c.update(0.03, 0.6, 0.0, 0.0, 0.0) == pytest.approx(-6.0 + 1.0)  # index 3 wraps to 0
    once = ExcitationController(exc, 0.01, kp=0.0, periodic=False)
    once.reset(0.0, 0.0)
    assert once.update(0.05, 0.0, 0.0, 0.0, 0.0) == 0.0  # after the end: no excitation


# ------------------------------------------------------------------------------------------------- the fit

def test_fit_recovers_exact_frf():
    w = 2 * np.pi * np.arange(1, 31) * 0.1
    G = model_frf(w, J_PAPER, B_PAPER)
    for stiffness in (False, True):
        fit = fit_jb(w, G, stiffness=stiffness)
        assert fit["J"] == pytest.approx(J_PAPER, rel=1e-6)
        assert fit["B"] == pytest.approx(B_PAPER, rel=1e-6)
        assert fit["residual"] < 1e-9
    assert abs(fit_jb(w, G)["K"]) < 1e-6 * J_PAPER * w[0] ** 2
    fit = fit_jb(w, model_frf(w, J_PAPER, 0.0, 3172.5))  # a stiffness and no damping (the hanging link)
    assert (fit["J"], fit["B"], fit["K"]) == pytest.approx((J_PAPER, 0.0, 3172.5), abs=1e-6)


def test_fit_with_multiplicative_noise():
    w = 2 * np.pi * np.arange(5, 151) * 0.02  # 0.1-3 Hz at the resolution of a 50 s period
    G = model_frf(w, J_PAPER, B_PAPER)
    rng = np.random.default_rng(1)
    for _ in range(5):
        noise = 0.05 * (rng.standard_normal(w.size) + 1j * rng.standard_normal(w.size)) / math.sqrt(2)
        for stiffness in (False, True):
            fit = fit_jb(w, G * (1 + noise), stiffness=stiffness)
            assert fit["J"] == pytest.approx(J_PAPER, rel=0.03)
            assert fit["B"] == pytest.approx(B_PAPER, rel=0.01)
            assert 0.03 < fit["residual"] < 0.07  # the noise level shows in the residual


def test_frf_periodic_of_a_known_filter():
    # theta = u delayed by one sample: G = exp(-j w h), read exactly at every bin of the averaged period
    n = 64
    u = np.tile(np.random.default_rng(0).standard_normal(n), 3)
    theta = np.roll(u, 1)
    bins, G, spread = frf_periodic(u, theta, n, skip=1)
    k = bins[1:]
    np.testing.assert_allclose(G[1:], np.exp(-2j * np.pi * k / n), atol=1e-12)
    assert np.max(spread[1:]) < 1e-12


# ------------------------------------------------------------------------------- through MuJoCo: mass-damper

@pytest.mark.parametrize("method", ["tsp", "chirp"])
def test_mass_damper_recovers_table_1(mass_damper, method):
    # Measured (1 ms, implicitfast): TSP J = 302.99 (-0.005 %), B = 15,373 (+0.12 %); chirp J = 302.99
    # (-0.005 %), B = 15,373 (+0.12 %); residual 1e-3. What is left is MuJoCo's implicit damping
    # (+J*w^2*h/2 in Im(1/G)), not the method.
    doc = identify(mass_damper, joint="link", method=method, amplitude={"tsp": 6000.0, "chirp": 3000.0}[method])
    assert doc["J"] == pytest.approx(J_PAPER, rel=0.01)
    assert doc["B"] == pytest.approx(B_PAPER, rel=0.01)
    assert abs(doc["K"]) < 0.01 * J_PAPER * (2 * np.pi * 0.1) ** 2
    assert doc["residual"] < 0.01
    assert doc["method"] == method and doc["band_hz"] == [0.1, 3.0]
    d = doc["diagnostics"]
    assert -0.2 < d["q_min"] < d["q_max"] < 0.2  # the joint stays near its operating point
    if method == "tsp":
        assert d["bins_fitted"] == 30 and d["period_spread"] < 1e-3  # a periodic steady state
    else:
        assert d["bins_fitted"] > 100


def test_mass_damper_without_the_hold_correction_shows_the_half_sample_delay(mass_damper):
    # uncorrected, the half-sample delay of the zero-order hold adds B*h/2 = 7.7 kg m^2 to J
    doc = identify(mass_damper, joint="link", zoh=False)
    assert doc["J"] - J_PAPER == pytest.approx(B_PAPER * 1e-3 / 2, rel=0.02)


# -------------------------------------------------------------------------------- through MuJoCo: arm elbow

def torque_arm() -> hydrosim.Scenario:
    """The default identification scenario with every joint on an ideal torque actuator, base and shoulder
    held by PIDs (continuous-time models of which the linearised FRF below uses)."""
    held = {"base": {"kp": 2.0e4, "ki": 2.0e4, "kd": 4.0e3, "tf": 0.005},
            "shoulder": {"kp": 3.0e5, "ki": 3.0e5, "kd": 3.0e4, "tf": 0.005}}
    over = {}
    for joint, gains in held.items():
        over[f"joints.{joint}.controller"] = "pid"
        over[f"joints.{joint}.gains"] = gains
        over[f"joints.{joint}.actuator"] = {"kind": "torque"}
    return default_scenario({"kind": "torque"}).replace(over)


def _linear_elbow_frf(f_hz):
    """Elbow FRF u -> q of the arm linearised at home, base and shoulder under their PIDs."""
    sc = torque_arm()
    m = build_model(sc)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)

    def bias(q):
        d.qpos[:] = q
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        return d.qfrc_bias.copy()

    eps = 1e-6
    K = np.column_stack([(bias(eps * e) - bias(-eps * e)) / (2 * eps) for e in np.eye(m.nv)])  # gravity
    dof = {j: int(m.jnt_dofadr[m.joint(j).id]) for j in ("base", "shoulder", "elbow")}
    out = []
    for f in f_hz:
        s = 2j * np.pi * f
        Z = (M * s**2 + K).astype(complex)
        for j in ("base", "shoulder"):
            g = sc.joint(j).gains
            Z[dof[j], dof[j]] += g.kp + g.ki / s + g.kd * s / (g.tf * s + 1)
        out.append(np.linalg.inv(Z)[dof["elbow"], dof["elbow"]])
    return np.array(out), M[dof["elbow"], dof["elbow"]], K[dof["elbow"], dof["elbow"]]


@pytest.mark.parametrize("method", ["tsp", "chirp"])
def test_arm_elbow_torque_actuator(method):
    # What to expect: M[elbow, elbow] = 303 and the gravity gradient 3,172.5 N m/rad at the hanging pose,
    # but the boom is held by a PID (not rigid; M[shoulder, elbow] = 303), which lowers the apparent J:
    # fitting the linearised model's FRF over the same bins gives J = 296.7, B = 1.9, K = 3,109, residual
    # 9.5 % (the boom mode at ~1.7 Hz does not fit a 2nd-order model). Measured at 3,000 N m: TSP
    # J = 296.6, B = 5.7, K = 3,102; chirp J = 296.8, B = 2.5, K = 3,101.
    res = 0.1 if method == "tsp" else 0.025
    f = np.arange(round(0.1 / res), round(3.0 / res) + 1) * res
    G_lin, m_ee, k_ee = _linear_elbow_frf(f)
    assert m_ee == pytest.approx(303.0, rel=1e-3) and k_ee == pytest.approx(3172.5, rel=1e-3)
    expected = fit_jb(2 * np.pi * f, G_lin)
    assert expected["J"] == pytest.approx(296.7, abs=1.0)

    doc = identify(torque_arm(), method=method, amplitude={"tsp": 3000.0, "chirp": 1500.0}[method])
    assert doc["actuator"]["kind"] == "torque"
    assert doc["J"] == pytest.approx(expected["J"], rel=0.01)
    assert doc["J"] == pytest.approx(303.0, rel=0.05)
    assert doc["K"] == pytest.approx(expected["K"], rel=0.02)
    assert abs(doc["B"]) < 0.1 * doc["J"] * 2 * np.pi * 0.1  # B ~ 0 against J*w over the whole band
    assert doc["residual"] == pytest.approx(expected["residual"], abs=0.02)
    assert -0.2 < doc["diagnostics"]["q_min"] < doc["diagnostics"]["q_max"] < 0.2


# ------------------------------------------------------------------------------------------- outputs, input

def test_identify_writes_json_and_png(tmp_path, mass_damper):
    out = tmp_path / "ident"
    doc = identify(mass_damper, joint="link", out=out, band_hz=(0.2, 3.0), periods=2)
    data = json.loads((out / "identify.json").read_text())
    for key in ("J", "B", "band_hz", "residual", "method", "settings"):
        assert key in data
    assert data["J"] == pytest.approx(doc["J"]) and data["band_hz"] == [0.2, 3.0] and data["method"] == "tsp"
    assert data["settings"]["kp"] == DEFAULT_KP and data["settings"]["kd"] == DEFAULT_KD
    png = (out / "bode.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    assert sorted(p.name for p in out.iterdir()) == [".hydrosim-output", "bode.png", "identify.json"]
    # written again: replaced whole, nothing left beside it
    (out / "stale.txt").write_text("x")
    identify(mass_damper, joint="link", method="chirp", out=out, band_hz="0.2,3", sweep_s=10.0, settle_s=5.0,
             lead_s=0.0)
    assert json.loads((out / "identify.json").read_text())["method"] == "chirp"
    assert not (out / "stale.txt").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ident"]


@pytest.mark.parametrize("kwargs, source", [
    ({"method": "prbs"}, "--method"),
    ({"band_hz": (3.0, 0.1)}, "--band"),
    ({"band_hz": (0.0, 3.0)}, "--band"),
    ({"band_hz": (0.1, 500.0)}, "--band"),
    ({"band_hz": "0.1"}, "--band"),
    ({"band_hz": (0.1, math.nan)}, "--band"),
    ({"joint": "wrist"}, "--joint"),
    ({"amplitude": -1.0}, "--amplitude"),
    ({"kp": math.inf}, "--kp"),
    ({"periods": 1}, "--periods"),
])
def test_bad_input(kwargs, source, tmp_path):
    with pytest.raises(InputError) as err:
        identify(None, out=tmp_path / "x", **kwargs)
    assert err.value.source == source
    assert not (tmp_path / "x").exists()


def test_joint_not_in_plant(mass_damper):
    with pytest.raises(InputError, match="--joint.*elbow.*link"):
        identify(mass_damper)  # the mass-damper's joint is "link"


@pytest.mark.parametrize("method", ["tsp", "chirp"])
def test_default_hydraulic_elbow_recovers_table_1(method):
    # The default: the arm's elbow on the valve-controlled cylinder (servo_valve), base and shoulder held,
    # excitation 0.15 of the spool range. Measured: TSP J = 331.8, B = 15,914; chirp J = 327.8, B = 15,728
    # (the identified J absorbs the 200 Hz spool lag, about B*2*z_v/w_v = +17 kg m^2, and Coulomb friction).
    doc = identify(method=method)
    assert doc["actuator"]["kind"] == "servo_valve"
    assert doc["J"] == pytest.approx(303.0, rel=0.15)
    assert doc["B"] == pytest.approx(15_355.0, rel=0.10)
    assert doc["residual"] < 0.05
