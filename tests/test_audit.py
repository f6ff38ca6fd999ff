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
from hydrosim.studies.report import effort, mapjudge, maps, mechanisms, regimes, rules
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
    assert (rules.rel_margin(a, b) > 0) == smaller(a, b)
    j = rules.smaller_rule(a, b, None)
    assert (j.verdict == "holds") == smaller(a, b) and j.margin == rules.rel_margin(a, b) and j.unit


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
    cells = [mapjudge.cell({"eps_c": e, "Ts": t}, rules.Judgement("holds" if (e == 0.2 and t == 1e-3)
                                                                  else "does_not_hold", 0.0, "u"))
             for e in (0.0, 0.2, 1.0) for t in (1e-3, 1e-4)]
    assert mapjudge.region_text(cells, "holds") == "at (eps_c = 0.2, Ts = 0.001)"
    assert mapjudge.region_text(cells, "holds", list_up_to=0) == "at eps_c in {0.2}; Ts in {0.001}"
    assert mapjudge.region_text(cells, "does_not_hold", list_up_to=0).startswith("at scattered points")
    s = mapjudge.summarize("x", cells)
    assert s["shares"] == {"does_not_hold": 5 / 6, "holds": 1 / 6}


# ------------------------------------------------------------------- judging only where the claim applies
def _step_result(settle_pd, settle_smc, settle_matched):
    m = {"pdsmcspo.settle": settle_pd, "smcspo.settle": settle_smc, "smcspo_matched.settle": settle_matched,
         "pdsmcspo.reach": 0.1, "smcspo.reach": 0.2, "smcspo_matched.reach": 0.1}
    return {"metrics": m}


def test_a_run_that_does_not_settle_is_not_testable_and_counted_apart_from_does_not_hold():
    results = {"step": [({"lam": 30.0, "eps_c": 0.5}, _step_result(0.3, math.nan, 0.3)),
                        ({"lam": 30.0, "eps_c": 1.0}, _step_result(0.3, 0.6, 0.3))]}
    cells = mapjudge.judge(results)["pdsmcspo_faster_step"]
    assert [c["verdict"] for c in cells] == ["not_testable", "holds_only_unmatched"]
    assert "did not settle" in cells[0]["reason"] and "conventional" in cells[0]["reason"]
    s = mapjudge.summarize("pdsmcspo_faster_step", cells)
    assert s["shares"] == {"holds_only_unmatched": 0.5, "not_testable": 0.5}
    assert "does_not_hold" not in s["shares"] and sum(s["not_testable_reasons"].values()) == 1


def _chatter_metrics(pd, smc, k_switch=550.0):
    m = {"K_switch": k_switch, "smc.u_peak": 600.0, "pdsmc.u_peak": 600.0, "smc_matched.u_peak": 600.0}
    for w in maps.WINDOWS:
        for crit in ("tv", "hf", "ripple"):
            m.update({f"pdsmc.{w}.{crit}": pd, f"smc.{w}.{crit}": smc, f"smc_matched.{w}.{crit}": pd})
    return {"metrics": m}


def test_cells_where_the_disturbance_exceeds_the_switching_gain_are_outside_the_domain_and_not_in_the_shares():
    """D = 1000 N m against K = K'/kd = 550 rad/s^2 on the unit mass: no sliding mode, so 'chatters less' does not
    apply; those cells are shown (outside_domain) and left out of the shares, whatever their numbers say."""
    results = {"chatter": [({"eps_c": 0.2, "Ts": 1e-3, "D": 500.0}, _chatter_metrics(1.0, 1e5)),
                           ({"eps_c": 0.2, "Ts": 1e-3, "D": 1000.0}, _chatter_metrics(1e5, 1e5)),
                           ({"eps_c": 0.0, "Ts": 1e-3, "D": 500.0}, _chatter_metrics(1e5, 1e5))]}
    cells = mapjudge.judge(results)["pdsmc_less_chattering"]
    out = [c for c in cells if c["verdict"] == rules.OUTSIDE]
    assert len(out) == 6 and all(c["point"]["D"] == 1000.0 and "above the switching gain" in c["reason"] for c in out)
    s = mapjudge.summarize("pdsmc_less_chattering", cells)
    assert s["excluded"] == 6 and s["judged_points"] == 12 and s["points"] == 18
    assert s["shares"] == {"does_not_hold": 0.5, "holds_only_unmatched": 0.5}
    assert rules.OUTSIDE not in s["shares"]


def test_bode_cells_outside_the_boundary_layer_are_outside_the_domain():
    g = {"in_layer.smcspo": 0.7, "in_layer.pdsmcspo": 1.0, "in_layer.smcspo_matched": 1.0}
    for lab in ("smcspo", "pdsmcspo", "smcspo_matched"):
        for sig in ("s_over_kd", "error"):
            for w in (3.0, 30.0):
                g[maps.gain_key(lab, sig, w)] = -20.0
    cells = mapjudge.judge({"spo_laws": [({"lam": 30.0, "D": 200.0, "Ts": 1e-3}, {"metrics": g})]})
    for cid in ("pdsmcspo_surface_attenuation", "pdsmcspo_error_attenuation"):
        (c,) = cells[cid]
        assert c["verdict"] == rules.OUTSIDE and "leaves its boundary layer" in c["reason"]


def test_headline_claims_judge_by_the_rules_module_only():
    """One judging rule per claim: the single-point claims call rules.RULES, none re-encodes a verdict."""
    import inspect

    from hydrosim.studies.report import claims_pdsmc, claims_response, claims_spo

    for mod in (claims_pdsmc, claims_response, claims_spo):
        src = inspect.getsource(mod)
        assert "classify(" not in src and "smaller(" not in src
        assert "RULES[" in src
    assert set(rules.RULES) == set(__import__("hydrosim.studies.report.claims", fromlist=["x"]).CLAIM_IDS)


def test_the_switching_gain_headline_and_map_share_one_bisection_and_one_hold_criterion():
    """smallest_holding_gain against a known threshold (k >= 3.7 holds): within hi / 2**n above it, the last
    holding gain's payload returned; nan when hi fails. Both the headline and the map call it and step_held."""
    import inspect

    from hydrosim.studies.report import claims_pdsmc
    from hydrosim.studies.report.claims import smallest_holding_gain

    asked = []

    def holds(k):
        asked.append(k)
        return k >= 3.7, f"run at {k}"

    k, what = smallest_holding_gain(holds, 10.0, 12)
    assert 3.7 <= k <= 3.7 + 10.0 / 2**12 and what == f"run at {k}" and len(asked) == 13
    k, what = smallest_holding_gain(holds, 1.0, 3)
    assert math.isnan(k) and what is None
    for mod in (claims_pdsmc, maps):
        src = inspect.getsource(mod)
        assert "smallest_holding_gain(" in src and "step_held(" in src and "<= HOLD_BAND" not in src


# --------------------------------------------------------------------------------- the sampled layer's bound
@pytest.mark.parametrize("c, ts", [(16.0, 1e-3), (16.0, 1e-4), (30.0, 5e-4), (0.0, 1e-3)])
def test_sampled_layer_bound_agrees_with_the_closed_forms(c, ts):
    """The loop matrix's critical gain (spectral radius 1) against Ts (g + c) = 2 (zero-order hold) and
    Ts g = 2 (2 - c Ts)/(2 + c Ts) (semi-implicit Euler), written out here independently."""
    assert mechanisms.critical_gain(c, ts, 0, "zoh") == pytest.approx(2.0 / ts - c, rel=1e-7)
    assert mechanisms.critical_gain(c, ts, 0) == pytest.approx(2 * (2 - c * ts) / ((2 + c * ts) * ts), rel=1e-7)


def _grows(g, c, ts, delay, steps=20000):
    """The sampled layer loop stepped directly (semi-implicit Euler, a queue of delayed commands): True if the
    state grows. Independent of the loop matrix."""
    x, v = 1e-3, 0.0
    queue = [0.0] * delay
    for _ in range(steps):
        u = -g * (v + c * x) - c * v
        queue.append(u)
        a = queue.pop(0)
        v = v + ts * a
        x = x + ts * v
        if abs(x) > 1.0:
            return True
    return abs(x) > 1e-3


@pytest.mark.parametrize("delay", [0, 1, 2, 3])
def test_critical_gain_with_a_delay_separates_decay_from_growth(delay):
    g = mechanisms.critical_gain(16.0, 1e-3, delay)
    assert not _grows(0.97 * g, 16.0, 1e-3, delay) and _grows(1.03 * g, 16.0, 1e-3, delay)
    if delay:
        assert g < mechanisms.critical_gain(16.0, 1e-3, delay - 1)  # a delay lowers the bound


@pytest.mark.parametrize("delay", [1, 3])
def test_chattering_onset_with_a_computational_delay_follows_the_bound(delay):
    """Table 2's step through MuJoCo with computation_delay = d: each law chatters (TV after 0.5 s above
    CHATTER_TV) just inside its predicted critical layer and not just outside it."""
    g = mechanisms.delay_group(False)
    crit = mechanisms.critical_layers(1e-3, delay)
    for p in g.points():
        d, law, f, eps = p["case"].split("|")
        if int(d) != delay or law != "smc":
            continue
        m = maps.run_point(g.payload(p))["metrics"]
        assert (m["smc.after.tv"] > mechanisms.CHATTER_TV) == (float(eps) < crit["smc"]), p
        assert (m["pdsmc.after.tv"] > mechanisms.CHATTER_TV) == (float(eps) < crit["pdsmc"]), p


# ------------------------------------------------------------------------ regimes, effort, printed forms
def test_gap_outcome_is_judged_against_the_spread():
    assert regimes.gap_outcome(0.030, 0.036, 1e-6) == "smaller"
    assert regimes.gap_outcome(0.030, 0.036, 0.004) == "same"  # within 2 spreads
    assert regimes.gap_outcome(0.036, 0.030, 1e-6) == "larger"
    assert regimes.gap_outcome(0.0350, 0.0355, 0.0) == "same"  # within the 5 % margin


def test_an_initial_offset_separates_the_laws_and_the_matched_law_explains_it():
    """Starting 0.3 rad off the reference at rest, the PD law's whole-run error is smaller than SMCSPO's (Fig. 16's
    shape), and the matched SMCSPO (the PD law's own torques) has exactly the PD law's error."""
    g = regimes.group(True)
    m = maps.run_point(g.payload({"regime": tuple(regimes.REGIMES)[1], "seed": 1}))["metrics"]
    assert m["pdsmcspo.whole.rms_e"] < 0.95 * m["smcspo.whole.rms_e"]
    assert m["pdsmcspo.whole.rms_e"] == m["smcspo_matched.whole.rms_e"]


def test_interpolation_on_a_front_is_log_log():
    x, y = [1.0, 10.0, 100.0], [1.0, 0.1, 0.01]
    assert effort.interp_loglog(x, y, math.sqrt(10.0)) == pytest.approx(10 ** -0.5)
    assert math.isnan(effort.interp_loglog(x, y, 1000.0))
    k1, K, Kp = effort.reaching_gain("unit")
    assert k1 == pytest.approx(90.0) and K > k1 ** 2 and Kp == pytest.approx(0.5 * K)


def test_printed_eq47_leaves_a_slow_observer_pole():
    poles = mechanisms.printed_mechanisms([])["poles"]
    assert poles["unit_corrected"]["slowest_real"] == pytest.approx(-30.0, rel=1e-3)
    p = poles["unit_eq47_printed"]
    roots = np.roots([1.0, 90.0, 30.0, 30.0 * 30.0 / 3.0])  # p^3 + 3 lam p^2 + lam p + lam^2/3, lam = 30
    slow = roots[np.argmax(roots.real)]
    assert p["slowest_real"] == pytest.approx(slow.real, rel=1e-6) and p["slowest_imag"] == pytest.approx(
        abs(slow.imag), rel=1e-6)


def _delay_run(delay: int):
    import hydrosim

    sc = hydrosim.from_dict({"name": "delay", "duration": 0.2, "physics_dt": 1e-3, "seed": 1,
                             "plant": {"model": "mass_damper", "J": 1.0, "B": 0.0},
                             "joints": {"link": {"controller": "smc", "computation_delay": delay,
                                                 "gains": {"K": 5.0, "c": 10.0, "eps_c": 0.5, "J": 1.0, "B": 0.0},
                                                 "reference": {"kind": "sine", "amplitude": 0.3, "omega": 4.0}}}})
    return hydrosim.run(sc)


@pytest.mark.parametrize("delay", [1, 3, 8])
def test_a_computational_delay_of_d_samples_applies_the_command_of_sample_k_minus_d(delay):
    """The torque applied in row k (MuJoCo's qfrc_actuator, logged as `applied`) is the command the law computed
    at row k - d; 0 N m before the first one arrives."""
    tr = _delay_run(delay)
    u, applied = tr.col("link", "u"), tr.col("link", "applied")
    assert np.all(applied[:delay] == 0.0)
    np.testing.assert_array_equal(applied[delay:], u[:-delay])
    assert np.any(u[:-delay] != u[delay:])  # the command changes, so the shift is seen


def test_a_computational_delay_above_the_bound_is_bad_input():
    import hydrosim
    from hydrosim.core.scenario import MAX_COMPUTATION_DELAY
    from hydrosim.errors import InputError

    with pytest.raises(InputError, match="computation_delay"):
        _delay_run(MAX_COMPUTATION_DELAY + 1)
    with pytest.raises(InputError, match="computation_delay"):
        hydrosim.load(__import__("pathlib").Path(__file__).parents[1] / "scenarios" / "paper" / "table2_step.toml",
                      {"joints.link.computation_delay": 1.5})
