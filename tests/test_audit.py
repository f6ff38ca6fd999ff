"""The audit's pieces: the printed forms of the laws (switchable, default bit-identical), the verdict maps'
judging, and the chattering map against the sampled boundary layer's stability bound."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers import kernels
from controllers.base import GainError
from controllers.design import PRINTED, PDSMCSPOGains, SMCSPOGains, SPOGains, observer_polynomial
from controllers.smc import PDSMCSPO, SMCSPO
from controllers.spo import SPO
from hydrosim.studies.report import maps
from hydrosim.studies.report.claims import smaller


def _gains(**kw):
    return SMCSPOGains.from_mapping({"lam": 30.0, "eps0": 1.0, "eps_c": 1.0, "J": 1.0, "B": 0.0, **kw})


def test_default_is_the_corrected_law_and_printed_flags_are_off():
    g = _gains()
    assert g.printed == ()
    p = kernels.OBSERVER_PARAMS.unpack(SMCSPO(g, 1e-3).params)
    assert p["printed_eq11"] == 0.0 and p["printed_eq24"] == 0.0
    assert p["g_in"] == g.k2 + g.c * g.k1 - g.k1 ** 2 / g.eps0
    assert kernels.SPO_PARAMS.unpack(__import__("controllers.spo", fromlist=["SPOController"])
                                     .SPOController(g.observer(), 1e-3).params)["printed_eq11"] == 0.0


def test_printed_names_are_checked():
    with pytest.raises(GainError, match="eq11"):
        _gains(printed=["eq1"])
    assert _gains(printed="eq11").printed == ("eq11",)
    assert set(PRINTED) == {"eq11", "eq24", "eq47"}
    with pytest.raises(GainError, match="paper"):
        _gains(printed=["eq47"], design="plant-aware", J=303.0, B=15355.0)


def test_printed_eq47_is_k2_equal_lam_and_moves_the_observer_poles():
    lam = 30.0
    g = _gains(printed=["eq47"])
    assert (g.k1, g.k2, g.alpha3) == (3 * lam, lam, math.sqrt(lam / 3))
    assert _gains().k2 == 3 * lam ** 2
    # Eq. 45's cubic, from the gains, against (p + lam)^3: only the corrected k2 gives the triple root
    ok = _gains()
    roots_ok = np.roots(observer_polynomial(ok.k1, ok.k2, ok.alpha3, ok.eps0))
    assert np.allclose(roots_ok, -lam, atol=1e-3 * lam)
    roots_pr = np.roots(observer_polynomial(g.k1, g.k2, g.alpha3, g.eps0))
    assert np.allclose(sorted(roots_pr.real), sorted(np.roots([1, 3 * lam, lam, lam ** 2 / 3]).real))
    assert max(roots_pr.real) > -0.2 * lam  # a slow pole: the printed design is far from lam


def test_printed_eq24_equals_the_corrected_inside_the_layer_at_eps0_1_and_differs_otherwise():
    def torque(printed, eps0, x1_err):
        law = PDSMCSPO(PDSMCSPOGains.from_mapping({"lam": 30.0, "kd": 0.5, "eps0": eps0, "eps_c": 1.0, "J": 2.0,
                                                   "B": 0.0, "printed": printed}), 1e-3)
        law.reset(0.0, 0.0)
        law.state[0] = x1_err  # x1_hat = x1_err at y = 0
        return law.update(0.0, 0.0, 0.0, 0.0, 0.0), law.gains

    for x1_err in (0.3, -0.7):
        a, _ = torque((), 1.0, x1_err)
        b, _ = torque(("eq24",), 1.0, x1_err)
        assert a == b
    # eps0 = 0.5: u_printed - u_corrected = J*(k1^2/eps0 - k1^2)*x1_err/eps0 inside the layer (independent)
    a, g = torque((), 0.5, 0.2)
    b, _ = torque(("eq24",), 0.5, 0.2)
    assert b - a == pytest.approx(g.J * (g.k1 ** 2 / 0.5 - g.k1 ** 2) * 0.2 / 0.5, rel=1e-12)
    # outside the layer the printed form is linear in x1_err, the corrected one saturated
    a, g = torque((), 1.0, 3.0)
    b, _ = torque(("eq24",), 1.0, 3.0)
    c = 30.0  # kp/kd = lam
    assert b - a == pytest.approx(g.J * ((g.k2 + c * g.k1 - g.k1 ** 2) * 3.0 - (g.k2 + c * g.k1)), rel=1e-12)


def test_printed_eq11_biases_the_velocity_estimate_by_k1_psi_over_k2():
    """SPO alone on x'' = psi (constant), ubar = 0: corrected, x2_hat -> x2 and psi_hat -> psi; printed Eq. 11,
    the linear steady state x2_hat - x2 = -k1*psi/k2 (from the error equations, eps0 = 1)."""
    psi, ts = 4.0, 1e-4
    out = {}
    for printed in ((), ("eq11",)):
        g = SPOGains.from_mapping({"lam": 30.0, "eps0": 1.0, "J": 1.0, "B": 0.0, "printed": printed})
        obs = SPO(g, ts)
        obs.reset(0.0)
        x1 = x2 = 0.0
        for _ in range(int(2.0 / ts)):
            obs.step(x1, 0.0)
            x1 += ts * x2 + 0.5 * ts * ts * psi
            x2 += ts * psi
        out[printed] = (obs.x2_hat - x2, obs.psi_hat, g)
    e2, ph, g = out[()]
    assert abs(e2) < 1e-2 and ph == pytest.approx(psi, rel=1e-2)
    e2, ph, g = out[("eq11",)]
    assert e2 == pytest.approx(-g.k1 * psi / g.k2, rel=2e-2)


@pytest.mark.parametrize("a, b", [(0.5, 1.0), (0.96, 1.0), (0.94, 1.0), (2.0, 1.0), (1e-3, 2e-3)])
def test_margin_sign_is_the_verdict(a, b):
    assert (maps._rel_margin(a, b) > 0) == smaller(a, b)


def test_chattering_map_follows_the_sampled_layer_bound():
    """Inside the layer the sampled loop's gain per period is Ts*K/eps_c (SMC) and Ts*(K'/kd)/(eps_c/kd) =
    Ts*K'/eps_c (PDSMC); above 2 the layer is unstable and the torque chatters. Table 2: K = 550, K' = 275,
    Ts = 1 ms: SMC chatters for eps_c < 0.275, PDSMC for eps_c < 0.1375."""
    g = maps.groups(True)[0]
    for eps_c in (0.1, 0.2, 0.4):
        m = maps.run_point(g.payload({"eps_c": eps_c, "Ts": 1e-3, "D": 500.0}))["metrics"]
        for law, k in (("smc", 550.0), ("pdsmc", 275.0)):
            chatters = m[f"{law}.after.tv"] > 100.0
            assert chatters == (1e-3 * k / eps_c > 2.0), (law, eps_c, m[f"{law}.after.tv"])
        assert m["pdsmc.after.tv"] == m["smc_matched.after.tv"]


def test_region_text_names_the_axis_values():
    cells = [maps._cell({"eps_c": e, "Ts": t}, "holds" if (e == 0.2 and t == 1e-3) else "does_not_hold", 0.0)
             for e in (0.0, 0.2, 1.0) for t in (1e-3, 1e-4)]
    assert maps.region_text(cells, "holds") == "at (eps_c = 0.2, Ts = 0.001)"
    assert maps.region_text(cells, "holds", list_up_to=0) == "at eps_c in {0.2}; Ts in {0.001}"
    assert maps.region_text(cells, "does_not_hold", list_up_to=0).startswith("at scattered points")
    s = maps.summarize("x", cells)
    assert s["shares"] == {"does_not_hold": 5 / 6, "holds": 1 / 6}
