"""What makes an environment's reset cheap changes no number: the valve's holding equilibrium solved by the
compiled solver is the plain Python one's, bit for bit, and an episode's scenario is the one loading the file
with the drawn values gives."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import hydrosim
from hydrosim.core.hydraulics import equilibrium as eq
from hydrosim.core.hydraulics.physics import valve_consts

LPM = 1e-3 / 60.0


def _draws(n):
    h = hydrosim.load("elbow_hydraulic_sine").joint("elbow").actuator.params["hydraulics"]
    rng = np.random.default_rng(7)
    for _ in range(n):
        p = dataclasses.replace(h, supply_pressure=float(rng.uniform(150e5, 250e5)),
                                bulk_modulus=float(rng.uniform(0.8e9, 1.6e9)),
                                rated_flow=float(rng.uniform(20, 60) * LPM),
                                coulomb_friction=float(rng.uniform(300, 1100)),
                                viscous_friction=float(rng.uniform(1000, 3000)))
        load = float(rng.choice([rng.uniform(-20e3, 20e3), rng.uniform(-1e6, 1e6)]))  # held, or beyond reach
        yield p, load, float(rng.choice([0.0, rng.uniform(-0.05, 0.05)]))


def test_the_compiled_equilibrium_is_the_plain_pythons_bit_for_bit():
    settle, holding = eq.solvers()
    if settle is eq.settle:
        pytest.skip("numba is off: one path only")
    codes = set()
    for p, load, v in _draws(60):
        k = eq.float_consts(valve_consts(p))
        tol = eq.tolerance(k, v)
        floor = -p.atmospheric_pressure + 1.0
        p0 = 0.5 * (p.supply_pressure + p.tank_pressure)
        target = load + eq.friction_force(p, v)
        args = (k, v, target, float(p.spool_limit), floor, tol, p0, p.bore_area, p.rod_side_area)
        got, want = holding(*args), eq.holding(*args)  # compiled, plain
        assert got == want  # every float equal (the code and the pressures, the bracket's forces)
        codes.add(want[0])
        for x in (-1.0, -0.3, 0.0, 0.2, 1.0):
            assert settle(k, x, v, p0, p0, floor, tol) == eq.settle(k, x, v, p0, p0, floor, tol)
    assert codes == {0, 1}  # loads held, and loads beyond the valve's reach, both met


def test_holding_equilibrium_holds_the_load_with_settled_pressures():
    """An independent check of what the solver returns: A1 p1 - A2 p2 - F_f = load, net flows ~ 0."""
    from hydrosim.core.hydraulics.physics import net_flows

    for p, load, _ in _draws(10):
        try:
            x0, p1, p2 = eq.holding_equilibrium(p, 0.5 * p.stroke, load)
        except ValueError:
            continue
        assert p.bore_area * p1 - p.rod_side_area * p2 - eq.friction_force(p, 0.0) == pytest.approx(load, abs=1e-3)
        n1, n2, _, _ = net_flows(valve_consts(p), x0, p1, p2, 0.0)
        assert abs(n1) + abs(n2) < 1e-8 * p.rated_flow


def test_an_episode_scenario_is_the_file_loaded_with_the_drawn_values():
    """Scenario.replace (the given document parsed once, signals checked once per grid) gives what loading the
    file with those overrides gives, and a bad drawn value is still refused naming its key."""
    from hydrosim.errors import InputError

    base = hydrosim.load("elbow_hydraulic_sine")
    for amp in (0.4, 0.55, 0.4):
        ov = {"joints.elbow.reference.amplitude": amp, "joints.elbow.actuator.bulk_modulus": 1.1e9}
        assert base.replace(ov).document == hydrosim.load("elbow_hydraulic_sine", ov).document
    with pytest.raises(InputError, match=r"joints\.elbow\.reference.*expected values within"):
        base.replace({"joints.elbow.reference.amplitude": 1e6})
    with pytest.raises(InputError, match=r"joints\.elbow\.reference.*expected values within"):
        base.replace({"joints.elbow.reference.amplitude": 1e6})  # a fault found before is found again
    assert base.given() is not base.given() and base.given() == base.given()
