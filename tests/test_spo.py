"""Tests of controllers.spo: the SPO state machine and the zero-torque ``spo`` controller."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from controllers import REGISTRY
from controllers.design import SMCSPOGains, SPOGains
from controllers.pid import PID, PIDGains
from controllers.smc import SMCSPO
from controllers.spo import SPO, SPOController

DT = 1e-3
J303, B303 = 303.0, 15355.0


class Plant:
    """J*th'' + B*th' = u + D (D constant), exact over each period dt with u held."""

    def __init__(self, J, B, D=0.0, dt=DT):
        A = np.zeros((4, 4))  # th, om, u, 1
        A[0, 1], A[1, 1], A[1, 2], A[1, 3] = 1.0, -B / J, 1.0 / J, D / J
        self.phi = expm(A * dt)
        self.z = np.array([0.0, 0.0, 0.0, 1.0])

    def step(self, u):
        self.z[2] = u
        self.z = self.phi @ self.z


def pid_303():
    """PID with velocity feedback placing the J = 303 plant's closed-loop poles at -30 (triple)."""
    return PID(PIDGains(kp=3 * 900 * J303, ki=27000 * J303, kd=3 * 30 * J303 - B303,
                        velocity_feedback=True), DT)


def test_spo_registry_and_interface():
    assert REGISTRY["spo"] is SPOController
    assert not SPOController.needs_velocity
    assert SPOController.signal_names == ("psi_hat", "D_hat", "x1_hat", "x2_hat", "x3_hat", "x1_err",
                                          "obs_in_layer", "ubar")
    ctrl = SPOController(SPOGains.from_lambda(30.0), DT)
    ctrl.reset(0.0, 0.2)
    assert ctrl.update(0.0, 0.25, 0.0, 0.0, 0.0) == 0.0
    assert ctrl.signals["x1_hat"] == 0.2 and ctrl.signals["x1_err"] == pytest.approx(-0.05)
    assert ctrl.signals["obs_in_layer"] == 1.0


def test_spo_reset_and_conversions():
    g = SPOGains.from_lambda(30.0)
    obs = SPO(g, DT)
    obs.reset(0.3, 2.0)
    e = obs.estimates
    assert (e.x1_hat, e.x2_hat, e.psi_hat, e.D_hat) == (0.3, 2.0, 0.0, 0.0)
    # Eq. 60 corrected: u = J*alpha3*ubar + B*x2_hat, and back
    assert obs.torque_from_ubar(1.5) == pytest.approx(g.J * g.alpha3 * 1.5 + g.B * 2.0)
    assert obs.ubar_from_torque(obs.torque_from_ubar(1.5)) == pytest.approx(1.5)
    with pytest.raises(ValueError):
        SPO(g, 0.0)


def test_spo_step_equals_innovation_then_advance():
    g = SPOGains.from_lambda(30.0, eps0=0.01)
    a, b = SPO(g, DT), SPO(g, DT)
    for k in range(200):
        y, ubar = np.sin(0.01 * k), 0.1 * np.cos(0.03 * k)
        a.step(y, ubar)
        b.advance(b.innovation(y), ubar)
        assert a.estimates == b.estimates


def test_spo_psi_hat_is_a_discrete_integrator():
    """With Euler on Eqs. 11-12 (+psi_hat): psi_hat[k+1] = psi_hat[k] - dt*alpha3^2*k2*sigma[k]."""
    g = SPOGains.from_lambda(30.0, eps0=0.05)
    obs = SPO(g, DT)
    obs.reset(0.0)
    for k in range(300):
        y = 0.2 * np.sin(0.02 * k) + 0.001 * k  # leaves the layer at times
        inn = obs.innovation(y)
        before = obs.psi_hat
        obs.advance(inn, 0.3)
        assert obs.psi_hat == pytest.approx(before - DT * g.alpha3 ** 2 * g.k2 * inn.sigma, abs=1e-9)


def test_spo_sigma_is_saturated_or_sign():
    g = SPOGains.from_lambda(30.0, eps0=0.1)
    obs = SPO(g, DT)
    obs.reset(0.0)
    assert obs.innovation(-0.05).sigma == pytest.approx(0.5)  # x1_err = +0.05, inside
    inn = obs.innovation(-0.5)
    assert (inn.sigma, inn.inside) == (1.0, False)
    obs0 = SPO(SPOGains(k1=1.0, k2=10.0, alpha3=1.0, eps0=0.0), DT)
    obs0.reset(0.0)
    assert obs0.innovation(1e-6).sigma == -1.0  # eps0 = 0: sign()
    assert obs0.innovation(0.0).sigma == 0.0


def test_spo_observes_torque_of_another_controller():
    """``spo`` watching a PID-held joint on the J = 303 plant with D = 5000 N m: told the torque
    (observe() before update), D_hat -> D within 1 % (plant-aware gains); never told (ubar = 0, paper
    gains: without the B*x2_hat term there is no b-loop, so the plant-aware gains would leave the observer
    poles at -0.18 +- 26.3j), psi_hat estimates the joint's acceleration, so D_hat -> J*th'' -> 0 at rest."""
    D = 5000.0
    for told in (True, False):
        gains = SPOGains.from_lambda(30.0, J=J303, B=B303, design="plant-aware" if told else "paper")
        plant, pid, spo = Plant(J303, B303, D), pid_303(), SPOController(gains, DT)
        pid.reset(0.0, 0.0)
        spo.reset(0.0, 0.0)
        for k in range(1500):
            y, y_dot = float(plant.z[0]), float(plant.z[1])
            u = pid.update(k * DT, y, 0.0, 0.0, 0.0, y_dot)
            if told:
                spo.observe(u)
            assert spo.update(k * DT, y, 0.0, 0.0, 0.0) == 0.0
            plant.step(u)
        if told:
            assert spo.signals["D_hat"] == pytest.approx(D, rel=0.01)
            assert spo.signals["ubar"] != 0.0
        else:
            assert abs(spo.signals["D_hat"]) < 0.01 * D
            assert spo.signals["ubar"] == 0.0


def test_spo_controller_matches_observer_inside_smcspo():
    """A standalone ``spo`` told SMCSPO's torque reproduces SMCSPO's own estimates (Eq. 60 inverse)."""
    g = SMCSPOGains.from_lambda(30.0, J=J303, B=B303, design="plant-aware")
    plant, ctrl, spo = Plant(J303, B303, 3000.0), SMCSPO(g, DT), SPOController(g.observer(), DT)
    ctrl.reset(0.0, 0.0)
    spo.reset(0.0, 0.0)
    for k in range(1000):
        y = float(plant.z[0])
        u = ctrl.update(k * DT, y, 1.0, 0.0, 0.0)
        spo.observe(u)
        spo.update(k * DT, y, 1.0, 0.0, 0.0)
        for name in ("psi_hat", "x1_hat", "x2_hat", "x3_hat", "ubar"):
            assert spo.signals[name] == pytest.approx(ctrl.signals[name], rel=1e-9, abs=1e-9)
        plant.step(u)
    spo.reset(0.0, 0.0)
    assert spo.signals["psi_hat"] == 0.0
