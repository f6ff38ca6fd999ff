"""Tests of controllers.smc (SMC, PDSMC, SMCSPO, PDSMCSPO) against a numpy plant.

Plant: J*th'' + B*th' = u + D(t), D(t) = D0 + Da*sin(w*t), integrated *exactly* over each control period
(u held, zero-order hold) by the matrix exponential of the system augmented with the sinusoid's
oscillator, so the only discretisation is the controller's own (dt = 1e-3 s).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.linalg import expm

from controllers import REGISTRY
from controllers.design import PDSMCGains, PDSMCSPOGains, SMCGains, SMCSPOGains
from controllers.kernels import sat_layer
from controllers.smc import PDSMC, PDSMCSPO, SMC, SMCSPO

DT = 1e-3
J303, B303 = 303.0, 15355.0


class Plant:
    """J*th'' + B*th' = u + D0 + Da*sin(w*t), exact over each period dt with u held."""

    def __init__(self, J, B, dt=DT, D0=0.0, Da=0.0, w=0.0, th0=0.0, om0=0.0):
        A = np.zeros((6, 6))  # state: th, om, sin(wt), cos(wt), u, 1
        A[0, 1] = 1.0
        A[1, 1], A[1, 2], A[1, 4], A[1, 5] = -B / J, Da / J, 1.0 / J, D0 / J
        A[2, 3], A[3, 2] = w, -w
        self.phi = expm(A * dt)
        self.z = np.array([th0, om0, 0.0, 1.0, 0.0, 1.0])
        self.D0, self.Da, self.dt = D0, Da, dt

    @property
    def D(self):
        return self.D0 + self.Da * self.z[2]

    def step(self, u):
        self.z[4] = u
        self.z = self.phi @ self.z


def step_ref(t):
    return 1.0, 0.0, 0.0


def zero_ref(t):
    return 0.0, 0.0, 0.0


def run(ctrl, plant, T, ref=step_ref, signals=()):
    """Run ctrl on plant for T s; columns t, u, y, y_dot, D and the requested signals (numpy arrays)."""
    n = int(round(T / plant.dt))
    ctrl.reset(0.0, float(plant.z[0]), float(plant.z[1]))
    out = {k: np.empty(n) for k in ("t", "u", "y", "y_dot", "D", *signals)}
    for k in range(n):
        t = k * plant.dt
        xd, xd_dot, xd_ddot = ref(t)
        y, y_dot = float(plant.z[0]), float(plant.z[1])
        out["D"][k] = plant.D
        u = ctrl.update(t, y, xd, xd_dot, xd_ddot, y_dot)
        out["t"][k], out["u"][k], out["y"][k], out["y_dot"][k] = t, u, y, y_dot
        for name in signals:
            out[name][k] = ctrl.signals[name]
        plant.step(u)
    return out


def fit_amplitude(t, x, w):
    """Amplitude of the w rad/s component of x(t), least squares on sin, cos and a constant."""
    m = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    c, *_ = np.linalg.lstsq(m, x, rcond=None)
    return math.hypot(c[0], c[1])


def db(x):
    return 20.0 * math.log10(abs(x))


# ------------------------------------------------------------------------------------------------
# Interface
# ------------------------------------------------------------------------------------------------
def test_smc_registry_and_interface():
    for name, cls in [("smc", SMC), ("pdsmc", PDSMC), ("smcspo", SMCSPO), ("pdsmcspo", PDSMCSPO)]:
        assert REGISTRY[name] is cls and cls.name == name
        assert isinstance(cls.signal_names, tuple)
        assert hasattr(cls.Gains, "from_mapping")
    assert SMC.needs_velocity and PDSMC.needs_velocity
    assert not SMCSPO.needs_velocity and not PDSMCSPO.needs_velocity
    for cls in (SMCSPO, PDSMCSPO):
        for sig in ("s", "s_hat", "psi_hat", "D_hat", "x1_hat", "x2_hat", "x3_hat", "x1_err",
                    "obs_in_layer", "ctrl_in_layer", "ubar"):
            assert sig in cls.signal_names
    ctrl = SMCSPO(SMCSPOGains.table4(), DT)
    ctrl.reset(0.0, 0.0)
    ctrl.update(0.0, 0.0, 1.0, 0.0, 0.0)
    assert set(ctrl.signals) == set(SMCSPO.signal_names)
    assert all(isinstance(v, float) for v in ctrl.signals.values())
    with pytest.raises(TypeError):
        ctrl.signals["s"] = 1.0  # read-only view


def test_smcspo_velocity_is_only_logged():
    """The observer laws never use y_dot for the torque; it only feeds the logged true-state s."""
    a, b = SMCSPO(SMCSPOGains.table4(), DT), SMCSPO(SMCSPOGains.table4(), DT)
    a.reset(0.0, 0.0)
    b.reset(0.0, 0.0)
    for k in range(50):
        y = 0.01 * k
        ua = a.update(k * DT, y, 1.0, 0.0, 0.0, y_dot=0.0)
        ub = b.update(k * DT, y, 1.0, 0.0, 0.0, y_dot=123.0)
        assert ua == ub
    assert b.signals["s"] == pytest.approx(1.0 * (123.0 - 0.0) + 30.0 * (0.49 - 1.0))


def test_smcspo_first_step_matches_one_control_step():
    """Hand evaluation of "One control step" at t0 for a +1 step from rest (Table 4, J = 303 plant)."""
    g = PDSMCSPOGains.table4()
    ctrl = PDSMCSPO(g, DT)
    ctrl.reset(0.0, 0.0)
    u = ctrl.update(0.0, 0.0, 1.0, 0.0, 0.0)
    # x1_hat = y = 0, x2_hat = 0, psi_hat = 0: s_hat = kp*(0 - 1) = -15 -> sat = -1
    assert ctrl.signals["s_hat"] == -15.0
    a = g.K / g.kd  # -(K'/kd)*sat(-15) = +60 rad/s^2
    assert u == pytest.approx(g.J * a)
    assert ctrl.signals["ubar"] == pytest.approx(a / g.alpha3)


# ------------------------------------------------------------------------------------------------
# Matched gains: PD laws are rescaled SMC laws
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("J,B,D", [(1.0, 0.0, 500.0), (J303, B303, J303 * 500.0)])
@pytest.mark.parametrize("kd", [0.5, 0.3])
def test_pdsmc_matched_smc_torques_equal(J, B, D, kd):
    """PDSMC(K', kp, kd, eps_c) and SMC(K'/kd, kp/kd, eps_c/kd): same torques to 1e-9 N m (absolute).

    Table 2 (K' = 275, kp = 8, kd = 0.5) with D = 500 (J*500 on the J = 303 plant), step of +1 rad.
    Measured: exactly 0 for kd = 0.5 (a power of two); 6e-13 N m (unit plant) and 1.2e-10 N m
    (J = 303 plant, torques up to 3e5 N m; 4e-16 relative) for kd = 0.3.
    """
    pd = PDSMCGains(K=275.0 * kd / 0.5, kp=8.0 * kd / 0.5, kd=kd, eps_c=1.0, J=J, B=B)
    a = run(PDSMC(pd, DT), Plant(J, B, D0=D), 1.0)
    b = run(SMC(pd.matched(), DT), Plant(J, B, D0=D), 1.0)
    assert np.max(np.abs(a["u"] - b["u"])) <= 1e-9
    assert np.max(np.abs(a["u"])) > 10.0 * J  # a real step response, not zeros


def test_pdsmc_table2_matches_smc_column():
    """Table 2's PDSMC column (K' = 275, kp = 8, kd = 0.5) is matched to its SMC column (550, 16)."""
    m = PDSMCGains(K=275.0, kp=8.0, kd=0.5, eps_c=1.0, J=1.0, B=0.0).matched()
    assert (m.K, m.c, m.eps_c) == (550.0, 16.0, 2.0)


@pytest.mark.parametrize("J,B,D", [(1.0, 0.0, 50.0), (J303, B303, J303 * 50.0)])
@pytest.mark.parametrize("kd", [0.5, 0.3])
def test_pdsmcspo_matched_smcspo_torques_equal(J, B, D, kd):
    """PDSMCSPO and PDSMCSPOGains.matched() SMCSPO: same torques to 1e-9 N m (absolute), 1.5 s step
    with a constant disturbance. Measured: 0 (kd = 0.5), ~1e-12 / ~1e-10 N m (kd = 0.3, J = 1 / 303)."""
    pg = PDSMCSPOGains.from_lambda(30.0, kd=kd, J=J, B=B)
    a = run(PDSMCSPO(pg, DT), Plant(J, B, D0=D), 1.5)
    b = run(SMCSPO(pg.matched(), DT), Plant(J, B, D0=D), 1.5)
    assert np.max(np.abs(a["u"] - b["u"])) <= 1e-9
    assert np.max(np.abs(a["u"])) > 10.0 * J


# ------------------------------------------------------------------------------------------------
# Perturbation estimation
# ------------------------------------------------------------------------------------------------
def _psi_gain_run(gains, J, B, w, settle=1.0, cls=SMCSPO, a=10.0):
    """psi_hat under SMCSPO regulation with D = J*a*sin(w t); returns (t, psi_hat, psi_full, D/J) in
    steady state over whole periods (about 2 s)."""
    period = 2.0 * math.pi / w
    nper = max(1, math.ceil(2.0 / period))
    T = settle + nper * period
    out = run(cls(gains, DT), Plant(J, B, Da=J * a, w=w), T, ref=zero_ref,
              signals=("psi_hat", "x2_hat", "obs_in_layer"))
    assert out["obs_in_layer"].min() == 1.0  # linear observer throughout
    m = out["t"] >= T - nper * period - 1e-12
    d_over_j = out["D"][m] / J
    # psi of Eq. 8 on the J, B plant driven with u = J*a + B*x2_hat: D/J + (B/J)*(x2_hat - x2)
    psi_full = d_over_j + (B / J) * (out["x2_hat"][m] - out["y_dot"][m])
    return out["t"][m], out["psi_hat"][m], psi_full, d_over_j


def _cubic_gain(w, a1, a2, al2):
    p = 1j * w
    return al2 * a2 / (((p + a1) * p + a2) * p + al2 * a2)


@pytest.mark.parametrize("w", [3.0, 10.0, 30.0])
def test_smcspo_psi_hat_gain_unit_plant_paper_design(w):
    """lam = 30, J = 1, B = 0, Eq. 47 gains: |psi_hat/psi| within 0.3 dB of lam^3/(p+lam)^3 (Eq. 48).

    Measured: -0.126, -1.332, -9.066 dB vs theory -0.130, -1.373, -9.031 dB (diff <= 0.041 dB).
    """
    lam = 30.0
    g = SMCSPOGains.from_lambda(lam, J=1.0, B=0.0, design="paper")
    t, psi_hat, psi, _ = _psi_gain_run(g, 1.0, 0.0, w)
    measured = db(fit_amplitude(t, psi_hat, w) / fit_amplitude(t, psi, w))
    assert measured == pytest.approx(db(lam ** 3 / (1j * w + lam) ** 3), abs=0.3)


def test_pdsmcspo_psi_hat_gain_unit_plant():
    """The observer's transfer does not depend on the control law: same gain under PDSMCSPO."""
    lam, w = 30.0, 10.0
    g = PDSMCSPOGains.from_lambda(lam, J=1.0, B=0.0)
    t, psi_hat, psi, _ = _psi_gain_run(g, 1.0, 0.0, w, cls=PDSMCSPO)
    measured = db(fit_amplitude(t, psi_hat, w) / fit_amplitude(t, psi, w))
    assert measured == pytest.approx(db(lam ** 3 / (1j * w + lam) ** 3), abs=0.3)


@pytest.mark.parametrize("w", [3.0, 10.0, 30.0])
def test_smcspo_psi_hat_gain_j303_plant_aware(w):
    """lam = 30 on the J = 303, B = 15355 plant, plant-aware observer.

    There psi = D/J + b*(x2_hat - x2), b = B/J = 50.68 1/s. The observer sees psi whatever it is made of,
    so psi_hat/psi = alpha3^2*a2/(p^3 + a1 p^2 + a2 p + alpha3^2*a2) with the plant-aware a1 = k1/eps0 =
    39.32, a2 = k2/eps0 = 707.2, alpha3^2 = 38.18: a lightly damped cubic, NOT lam^3/(p+lam)^3. What the
    plant-aware design puts at -lam is psi_hat/(D/J) (the b*x2_err part closes a loop around the observer):
    - psi_hat/(D/J) within 0.3 dB of lam^3/(p+lam)^3. Measured -0.126, -1.332, -8.917 dB vs -0.130, -1.373,
      -9.031 dB.
    - psi_hat/psi_full within 0.3 dB of its own cubic: measured +0.086, +1.065, +8.225 dB vs theory +0.088,
      +1.076, +8.463 dB, i.e. 0.22, 2.45 and 17.5 dB above lam^3/(p+lam)^3: the 0.3 dB against
      lam^3/(p+lam)^3 cannot hold for the full psi at 10 and 30 rad/s (asserted below).
    """
    lam = 30.0
    g = SMCSPOGains.from_lambda(lam, J=J303, B=B303, design="plant-aware")
    t, psi_hat, psi_full, d_over_j = _psi_gain_run(g, J303, B303, w)
    ref = db(lam ** 3 / (1j * w + lam) ** 3)
    a_hat = fit_amplitude(t, psi_hat, w)
    assert db(a_hat / fit_amplitude(t, d_over_j, w)) == pytest.approx(ref, abs=0.3)
    full = db(a_hat / fit_amplitude(t, psi_full, w))
    theory_full = db(_cubic_gain(w, g.k1 / g.eps0, g.k2 / g.eps0, g.alpha3 ** 2))
    assert full == pytest.approx(theory_full, abs=0.3)
    if w >= 10.0:
        assert abs(full - ref) > 2.0


def test_smcspo_psi_hat_gain_j303_paper_design():
    """With the paper's Eq. 47 gains on the J = 303 plant psi_hat/psi_full is exactly Eq. 48 again, but
    psi_hat/(D/J) loses bandwidth (poles -4.02 and -68.3 +- 45.2j): measured -1.91 dB at 3 rad/s vs
    -1.92 dB predicted (Eq. 48: -0.13 dB)."""
    lam, w = 30.0, 3.0
    g = SMCSPOGains.from_lambda(lam, J=J303, B=B303, design="paper")
    t, psi_hat, psi_full, d_over_j = _psi_gain_run(g, J303, B303, w, settle=2.5)
    a_hat = fit_amplitude(t, psi_hat, w)
    assert db(a_hat / fit_amplitude(t, psi_full, w)) == pytest.approx(db(lam ** 3 / (1j * w + lam) ** 3),
                                                                      abs=0.3)
    b = B303 / J303
    p = 1j * w
    a1, a2, al2 = g.k1, g.k2, g.alpha3 ** 2
    theory_d = al2 * a2 / (p ** 3 + (a1 + b) * p ** 2 + (a1 * b + a2) * p + al2 * a2)
    assert db(a_hat / fit_amplitude(t, d_over_j, w)) == pytest.approx(db(theory_d), abs=0.3)
    assert db(theory_d) < -1.5


@pytest.mark.parametrize("J,B,design,T", [(1.0, 0.0, "paper", 1.0), (J303, B303, "plant-aware", 1.0),
                                          (J303, B303, "paper", 2.5)])
@pytest.mark.parametrize("cls", [SMCSPO, PDSMCSPO])
def test_smcspo_constant_disturbance_estimate(J, B, design, T, cls):
    """A constant D during a +1 rad step: D_hat = J*psi_hat -> D within 1 %.

    Measured (SMCSPO): within 1 % from t = 0.28 s (unit plant and J = 303 plant-aware, poles at -30),
    1.16 s (J = 303, paper design, slow pole -4.0); relative error at the end 2e-6 / 8e-5 / 5e-5.
    """
    D = 50.0 * J
    gcls = SMCSPOGains if cls is SMCSPO else PDSMCSPOGains
    g = gcls.from_lambda(30.0, J=J, B=B, design=design)
    out = run(cls(g, DT), Plant(J, B, D0=D), T, signals=("D_hat", "psi_hat"))
    assert out["D_hat"][-1] == pytest.approx(D, rel=0.01)
    assert out["D_hat"][-1] == pytest.approx(J * out["psi_hat"][-1])
    assert abs(out["y"][-1] - 1.0) < 1e-2  # and the step is being tracked


# ------------------------------------------------------------------------------------------------
# Switching term and reaching
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("cls,gcls", [(SMC, SMCGains), (PDSMC, PDSMCGains)])
def test_smc_eps_c_zero_is_sign(cls, gcls):
    """eps_c = 0: the switching acceleration is +-K'/kd at every sample; first torque J*K'/kd (+1 step).

    Unit plant, Table 2 gains, D = 500: reaching time <= |s0|/eta (Eq. 53) with eta = K' - kd*|D/J|.
    """
    g = (SMCGains(K=550.0, c=16.0, eps_c=0.0, J=1.0, B=0.0) if cls is SMC
         else PDSMCGains(K=275.0, kp=8.0, kd=0.5, eps_c=0.0, J=1.0, B=0.0))
    kd = getattr(g, "kd", 1.0)
    out = run(cls(g, DT), Plant(1.0, 0.0, D0=500.0), 0.5, signals=("a_sw", "s"))
    assert set(np.abs(out["a_sw"])) == {g.K / kd}
    assert out["u"][0] == pytest.approx(g.K / kd)
    s0 = abs(out["s"][0])
    eta = g.K - kd * 500.0
    reached = np.flatnonzero(np.diff(np.sign(out["s"])) != 0)[0] * DT
    assert reached <= s0 / eta
    assert np.max(np.abs(out["s"][int(0.4 / DT):])) <= 2.0 * DT * (g.K + kd * 500.0)


@pytest.mark.parametrize("cls", [SMCSPO, PDSMCSPO])
def test_smcspo_eps_c_zero_is_sign(cls):
    """eps_c = 0 under the observer laws: a_sw = +-K'/kd (sign()), torque J*K'/kd at t0 of a +1 step;
    then |s_hat| reaches the discrete switching band 2*K'*dt within |s0|/K' + 2 dt (Eq. 53, D = 0, eta = K')
    and stays there. Unit plant, Table 4 gains (s0 = -30 for SMCSPO, -15 for PDSMCSPO; reached at
    0.998 s and 0.497 s)."""
    g = (SMCSPOGains.table4(J=1.0, B=0.0) if cls is SMCSPO else PDSMCSPOGains.table4(J=1.0, B=0.0))
    g = dataclasses.replace(g, eps_c=0.0)
    kd = getattr(g, "kd", 1.0)
    out = run(cls(g, DT), Plant(1.0, 0.0), 1.5, signals=("a_sw", "s_hat", "ctrl_in_layer"))
    assert set(np.abs(out["a_sw"])) == {g.K / kd}
    assert out["u"][0] == pytest.approx(g.K / kd)
    s0 = abs(out["s_hat"][0])
    assert s0 == pytest.approx(g.c if cls is SMCSPO else g.kp)  # Eqs. 56, 59 with r' = 0
    band = 2.0 * g.K * DT
    inside = np.flatnonzero(np.abs(out["s_hat"]) <= band)
    assert inside[0] * DT <= s0 / g.K + 2 * DT
    assert np.all(np.abs(out["s_hat"][inside[0]:]) <= band)


@pytest.mark.parametrize("cls", [SMCSPO, PDSMCSPO])
def test_smcspo_reaches_boundary_layer(cls):
    """eps_c = 1 (Table 4), unit plant, D = 0: |s_hat| <= eps_c within (|s0| - eps_c)/K' + 2 dt and stays
    (Eq. 53 with eta = K'; SMCSPO 0.967 s, PDSMCSPO 0.467 s: the Table 4 gains are not matched);
    the error then converges (|e| < 1e-4 rad at 1.5 s)."""
    g = (SMCSPOGains.table4(J=1.0, B=0.0) if cls is SMCSPO else PDSMCSPOGains.table4(J=1.0, B=0.0))
    out = run(cls(g, DT), Plant(1.0, 0.0), 1.5, signals=("s_hat", "ctrl_in_layer"))
    s0 = abs(out["s_hat"][0])
    k = int(np.argmax(out["ctrl_in_layer"] == 1.0))
    assert out["ctrl_in_layer"][k] == 1.0
    assert k * DT <= (s0 - g.eps_c) / g.K + 2 * DT
    assert k * DT >= (s0 - g.eps_c) / g.K - 2 * DT
    assert np.all(out["ctrl_in_layer"][k:] == 1.0)
    assert abs(out["y"][-1] - 1.0) < 1e-4


def test_smc_boundary_layer_is_linear():
    """Inside the layer the switching term is -(K'/kd)*s/eps_c (Eq. 22 with s/eps_c)."""
    g = PDSMCGains(K=30.0, kp=15.0, kd=0.5, eps_c=2.0, J=1.0, B=0.0)
    ctrl = PDSMC(g, DT)
    ctrl.reset(0.0, 0.0)
    ctrl.update(0.0, 0.95, 1.0, 0.0, 0.0, 0.1)  # s = 0.5*0.1 + 15*(-0.05) = -0.7
    assert ctrl.signals["s"] == pytest.approx(-0.7)
    assert ctrl.signals["a_sw"] == pytest.approx(-(30.0 / 0.5) * (-0.7 / 2.0))
    assert ctrl.signals["ctrl_in_layer"] == 1.0
    assert ctrl.signals["s_over_kd"] == pytest.approx(-1.4)
    assert sat_layer(-0.7, 0.0) == -1.0


def test_smc_warnings_delegate_to_gains():
    assert any("Eq. 26" in w for w in SMCSPO(SMCSPOGains.table4(), DT).warnings())
    assert any("Eq. 42" in w for w in PDSMCSPO(PDSMCSPOGains.table4(), DT).warnings())
    g = SMCGains(K=400.0, c=16.0, J=1.0, B=0.0, psi_max=500.0)
    assert any("Eq. 30" in w for w in SMC(g, DT).warnings())
