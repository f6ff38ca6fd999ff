"""Actuators: ideal torque and MuJoCo's native cylinder on the cylinder tendons."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from tests_support import ELBOW_STEP, ConstantTorque

import hydrosim
from hydrosim.core.actuators import CylinderActuator, moment_arm_index, tendon_jacobian_index
from hydrosim.core.simulation import Simulation
from hydrosim.errors import InputError


def test_moment_arm_index_matches_finite_difference_of_tendon_length():
    sc = hydrosim.load(ELBOW_STEP, {"joints.elbow.actuator": {"kind": "cylinder", "timeconst": 0.0}})
    sim = Simulation(sc)
    m, d = sim.model, sim.data
    act = sim.actuators["elbow"]
    tendon = m.tendon("elbow_cyl").id
    for q in (-0.8, 0.0, 0.6, 1.1):
        d.qpos[:] = 0.0
        d.qpos[m.jnt_qposadr[m.joint("elbow").id]] = q
        mujoco.mj_forward(m, d)
        h = 1e-6
        lengths = []
        for dq in (-h, h):
            d2 = mujoco.MjData(m)
            d2.qpos[:] = d.qpos
            d2.qpos[m.jnt_qposadr[m.joint("elbow").id]] += dq
            mujoco.mj_forward(m, d2)
            lengths.append(d2.ten_length[tendon])
        assert act.moment_arm(d) == pytest.approx((lengths[1] - lengths[0]) / (2 * h), rel=1e-6)
    # yaw does not change the cylinder's length: its Jacobian entry is zero where MuJoCo stores it (4.0) and
    # not stored at all where MuJoCo prunes structural zeros (4.1 and later)
    k = tendon_jacobian_index(m, tendon, int(m.jnt_dofadr[m.joint("base").id]))
    assert k is None or abs(d.ten_J[k]) < 1e-12


def test_a_cylinder_tendon_that_does_not_cross_its_joint_is_a_clear_error():
    sc = hydrosim.load(ELBOW_STEP, {"joints.elbow.actuator": {"kind": "cylinder", "timeconst": 0.0}})
    m = Simulation(sc).model
    # the shoulder's cylinder (turret to boom) lies before the elbow: no entry on any layout MuJoCo chooses
    with pytest.raises(ValueError, match="tendon shoulder_cyl does not depend on joint elbow"):
        moment_arm_index(m, m.tendon("shoulder_cyl").id, m.joint("elbow").id)


@pytest.mark.parametrize("joint, u", [("elbow", 2500.0), ("elbow", -1800.0), ("shoulder", 9000.0)])
def test_unfiltered_cylinder_applies_the_commanded_torque(joint, u):
    over = {"duration": 0.3, f"joints.{joint}.actuator": {"kind": "cylinder", "timeconst": 0.0}}
    trace = Simulation(hydrosim.load(ELBOW_STEP, over), {joint: ConstantTorque(u)}).run()
    # the pressure is recomputed from the current moment arm every step: torque = r(q) * A * p = u
    np.testing.assert_allclose(trace.col(joint, "applied"), u, rtol=1e-9)


def test_cylinder_filter_and_pressure_limit():
    area, tau, plim = 3.12e-3, 0.02, 50e5
    over = {"duration": 0.4, "physics_dt": 1e-4, "joints.elbow.control_dt": 1e-4,
            "joints.elbow.actuator": {"kind": "cylinder", "timeconst": tau, "pressure_limit": plim}}
    u = 2000.0
    trace = Simulation(hydrosim.load(ELBOW_STEP, over), {"elbow": ConstantTorque(u)}).run()
    applied = trace.col("elbow", "applied")
    # first-order lag of the pressure: after 5 time constants the torque is within 1 % of u ...
    assert abs(applied[trace.t > 5 * tau][0] / u - 1) < 0.01
    # ... and about 63 % of it after one time constant (the moment arm changes little meanwhile)
    assert applied[np.searchsorted(trace.t, tau)] / u == pytest.approx(1 - np.exp(-1), abs=0.02)
    # a torque beyond the pressure limit is capped at r(q) * A * p_max
    big = 50_000.0
    trace = Simulation(hydrosim.load(ELBOW_STEP, over), {"elbow": ConstantTorque(big)}).run()
    sim = Simulation(hydrosim.load(ELBOW_STEP, over))
    r0 = sim.scenario.joint("elbow").actuator
    assert isinstance(r0, CylinderActuator)
    cap = trace.col("elbow", "applied")[-1]
    assert 0.1 * area * plim < cap < 0.3 * area * plim  # moment arm between 0.1 and 0.3 m
    assert cap < big


def test_cylinder_needs_a_cylinder_tendon():
    with pytest.raises(InputError, match="joints.base.actuator.kind: a cylinder needs a cylinder tendon"):
        hydrosim.load(ELBOW_STEP, {"joints.base.actuator": {"kind": "cylinder"}})
    with pytest.raises(InputError, match="joints.elbow.actuator.area"):
        hydrosim.load(ELBOW_STEP, {"joints.elbow.actuator": {"kind": "cylinder", "area": 0.0}})
    with pytest.raises(InputError, match="joints.elbow.actuator.tendon"):
        hydrosim.load(ELBOW_STEP, {"joints.elbow.actuator": {"kind": "cylinder", "tendon": "nope"}})


def test_servo_motor_first_order_current_loop_and_limit():
    # base joint, a constant command of 900 N m limited to 600 N m through a 20 ms current loop:
    # applied torque = 600 (1 - exp(-t_k/T)) at the step starting at t_k (exact discretisation, held per step)
    T, lim = 0.02, 600.0
    over = {"duration": 0.2, "joints.base.actuator": {"kind": "servo_motor", "limit": lim, "time_constant": T}}
    trace = Simulation(hydrosim.load(ELBOW_STEP, over), {"base": ConstantTorque(900.0)}).run()
    np.testing.assert_allclose(trace.col("base", "applied"), lim * (1 - np.exp(-trace.t / T)), rtol=1e-9, atol=1e-9)
    # without a time constant it is an ideal limited torque source
    over["joints.base.actuator"] = {"kind": "servo_motor", "limit": lim}
    trace = Simulation(hydrosim.load(ELBOW_STEP, over), {"base": ConstantTorque(900.0)}).run()
    np.testing.assert_array_equal(trace.col("base", "applied"), lim)


class SpoolProfile(ConstantTorque):
    """Commands the equivalent torque that gives the spool command ``cmd(t)`` through the valve's x0 and g."""

    def __init__(self, actuator, cmd):
        super().__init__()
        self.actuator, self.cmd = actuator, cmd

    def update(self, t, y, xd, xd_dot, xd_ddot, y_dot=0.0):
        return (self.cmd(t) - self.actuator.x0) * self.actuator.g


@pytest.mark.slow  # a scipy Radau reference: seconds of CPU each (make test runs it, make check does not)
@pytest.mark.parametrize("case", ["extend", "retract"])
def test_servo_valve_in_mujoco_matches_a_radaureference(case):
    # The elbow alone (base and shoulder locked, link three hanging at 0) on the valve-controlled cylinder,
    # driven open loop into an end stop and reversed until a chamber cavitates, for 3 s at the default
    # 1 ms physics step: the testbed (MuJoCo + the sub-stepped hydraulics, coupled once per step) against
    # scipy's Radau on the continuous equations (tests/hydraulics_support.py builds that reference).
    from hydraulics_support import SCENARIOS, T_END, Y_MID, command, reference

    from hydrosim.core.hydraulics import linearise

    sc = hydrosim.from_dict({
        "name": "valve_radau", "duration": T_END + 1e-3, "physics_dt": 1e-3, "seed": 0,
        "plant": {"model": "arm", "lock": ["base", "shoulder"]},
        "joints": {"elbow": {"controller": "hold", "initial": {"q": 0.0}, "actuator": {"kind": "servo_valve"}}}})
    sim = Simulation(sc)
    valve = sim.actuators["elbow"]
    holder = {}

    def cmd(t):
        return holder["cmd"](t)

    sim.controllers["elbow"] = SpoolProfile(valve, cmd)
    # the actuator linearises at the run's initial piston position (mid-stroke, zero load): the same x0
    x0 = linearise(valve.params["hydraulics"], Y_MID).x0
    spec, holder["cmd"] = command(SCENARIOS[case], x0)
    trace = sim.run()
    assert trace.status == "complete"
    events = trace.events["elbow"]
    assert events["end_stop_hits"] >= 1 and events["cavitation_steps"] > 0

    ts = trace.t
    eq_p1, eq_p2 = trace.col("elbow", "p1")[0], trace.col("elbow", "p2")[0]
    ref = reference(spec, [0.0, 0.0, x0, 0.0, eq_p1, eq_p2], ts)
    angle_err = np.max(np.abs(trace.col("elbow", "q") - ref[:, 0]))
    p_err = max(np.max(np.abs(trace.col("elbow", "p1") - ref[:, 4])),
                np.max(np.abs(trace.col("elbow", "p2") - ref[:, 5])))
    print(f"{case}: angle error {angle_err * 1e3:.3f} mrad, pressure error {p_err / 1e5:.3f} bar")
    assert angle_err <= 2e-3
    assert p_err <= 5e5
