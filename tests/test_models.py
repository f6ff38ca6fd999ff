"""Tests of the MJCF models in models/: names, masses/inertias, gravity, cylinder geometry, mass-damper.

Every numeric property is checked against an independent computation (closed-form geometry, Newton-Euler
torque of gravity about the joint axis, analytic first-order response), not just "it compiles".
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

MODELS = Path(__file__).resolve().parents[1] / "models"
ARM_XML = MODELS / "arm" / "arm.xml"
SCENE_XML = MODELS / "arm" / "scene.xml"
MASS_DAMPER_XML = MODELS / "mass_damper" / "mass_damper.xml"

G = 9.81
M3, L3 = 462.0, 1.4  # link three mass [kg] and length [m]
J3 = 303.0  # link three inertia about the elbow axis [kg m^2]

# Elbow cylinder geometry (hydraulics.md): pins at a (boom) and b (link three) from the elbow axis,
# angle phi0 between them at elbow = 0; phi = phi0 + elbow.
ELBOW_A, ELBOW_B, ELBOW_PHI0 = 0.85, 0.28, np.radians(83.6)
ELBOW_STROKE = (0.63, 1.10)
SHOULDER_STROKE = (1.04, 1.89)


def law_of_cosines(a: float, b: float, phi: float) -> tuple[float, float]:
    """Pin-to-pin length and moment arm a*b*sin(phi)/L of a cylinder between pins at a and b from the axis."""
    length = np.sqrt(a * a + b * b - 2.0 * a * b * np.cos(phi))
    return length, a * b * np.sin(phi) / length


# ----------------------------------------------------------------------------------------------------
# helpers


@pytest.fixture(scope="module")
def arm():
    m = mujoco.MjModel.from_xml_path(str(SCENE_XML))
    return m, mujoco.MjData(m)


def set_pose(m, d, base=0.0, shoulder=0.0, elbow=0.0):
    d.qpos[:] = 0.0
    d.qvel[:] = 0.0
    d.qpos[m.joint("base").qposadr[0]] = base
    d.qpos[m.joint("shoulder").qposadr[0]] = shoulder
    d.qpos[m.joint("elbow").qposadr[0]] = elbow
    mujoco.mj_forward(m, d)


def dense_ten_J(m, d) -> np.ndarray:
    """ten_J is always sparse in MuJoCo 4 (rownnz/rowadr/colind live in mjModel)."""
    out = np.zeros((m.ntendon, m.nv))
    mujoco.mju_sparse2dense(out, d.ten_J, m.ten_J_rownnz, m.ten_J_rowadr, m.ten_J_colind)
    return out


def moment_arm(m, d, tendon: str, joint: str) -> float:
    return dense_ten_J(m, d)[m.tendon(tendon).id, m.joint(joint).dofadr[0]]


def joint_range(m, joint: str) -> tuple[float, float]:
    lo, hi = m.joint(joint).range
    return float(lo), float(hi)


def in_plane_angle(u: np.ndarray, v: np.ndarray) -> float:
    return float(np.arccos(np.dot(u, v) / (np.linalg.norm(u) * np.linalg.norm(v))))


def set_mass_damper(spec: mujoco.MjSpec, J: float, B: float) -> None:
    """Set J (z component of the rotor's diagonal inertia; A+B>=C forces x, y >= J/2) and B (damping)."""
    spec.body("rotor").inertia = [J / 2.0, J / 2.0, J]
    spec.joint("link").damping = [B, 0.0, 0.0]  # [linear, quadratic, cubic] coefficients in MuJoCo 4


# ----------------------------------------------------------------------------------------------------
# names, structure


def test_arm_compiles_alone_and_in_scene():
    m_arm = mujoco.MjModel.from_xml_path(str(ARM_XML))
    m_scene = mujoco.MjModel.from_xml_path(str(SCENE_XML))
    assert m_arm.nq == m_scene.nq == 3
    assert m_arm.nv == m_scene.nv == 3


def test_arm_names_and_structure(arm):
    m, _ = arm
    for name in ("base", "shoulder", "elbow"):
        assert m.joint(name).type[0] == mujoco.mjtJoint.mjJNT_HINGE
    assert [m.joint(i).name for i in range(m.njnt)] == ["base", "shoulder", "elbow"]
    for name in ("elbow_cyl_base", "elbow_cyl_rod", "shoulder_cyl_base", "shoulder_cyl_rod"):
        m.site(name)  # raises KeyError if missing
    # pins sit on the right bodies
    assert m.body(m.site("elbow_cyl_base").bodyid[0]).name == "boom"
    assert m.body(m.site("elbow_cyl_rod").bodyid[0]).name == "link3"
    assert m.body(m.site("shoulder_cyl_base").bodyid[0]).name == "turret"
    assert m.body(m.site("shoulder_cyl_rod").bodyid[0]).name == "boom"
    # joint -> body mapping, chain turret -> boom -> link3 on a fixed pedestal
    assert m.body(m.joint("base").bodyid[0]).name == "turret"
    assert m.body(m.joint("shoulder").bodyid[0]).name == "boom"
    assert m.body(m.joint("elbow").bodyid[0]).name == "link3"
    assert m.body("turret").parentid[0] == 0
    assert m.body("link3").parentid[0] == m.body("boom").id
    # tendons: spatial, limited to the stroke, rendered with a width
    for name, stroke in (("elbow_cyl", ELBOW_STROKE), ("shoulder_cyl", SHOULDER_STROKE)):
        i = m.tendon(name).id  # (the tendon view exposes few fields in 4.0: use the arrays)
        assert m.tendon_limited[i] == 1
        np.testing.assert_allclose(m.tendon_range[i], stroke)
        assert m.tendon_width[i] == pytest.approx(0.03)
        assert m.tendon_type[i] == mujoco.mjtTendon.mjTENDON_SPATIAL
    # no actuators, no armature, no passive damping/friction, timestep and integrator
    assert m.nu == 0
    np.testing.assert_array_equal(m.dof_armature, 0.0)
    np.testing.assert_array_equal(m.dof_damping, 0.0)
    np.testing.assert_array_equal(m.dof_frictionloss, 0.0)
    assert m.opt.timestep == pytest.approx(1e-3)
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    # visual geoms don't collide (the floor may)
    for i in range(m.ngeom):
        if m.geom(i).name != "floor":
            assert m.geom_contype[i] == 0 and m.geom_conaffinity[i] == 0, m.geom(i).name
    m.camera("overview")


def test_masses(arm):
    m, _ = arm
    assert m.body("link3").mass[0] == pytest.approx(M3)
    assert m.body("boom").mass[0] == pytest.approx(300.0)
    assert m.body("turret").mass[0] == pytest.approx(200.0)
    # geoms add no mass: total = the three explicit inertials
    assert m.body_subtreemass[0] == pytest.approx(962.0)


# ----------------------------------------------------------------------------------------------------
# inertia and gravity of link three


def test_elbow_inertia(arm):
    m, d = arm
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    e = m.joint("elbow").dofadr[0]
    assert M[e, e] == pytest.approx(J3, abs=0.5)
    # independently: parallel-axis theorem from the compiled body inertia and COM offset
    com = m.body("link3").ipos
    iyy_com = m.body("link3").inertia[1]
    assert iyy_com + M3 * (com[0] ** 2 + com[2] ** 2) == pytest.approx(J3, abs=0.5)
    assert np.linalg.norm(com) == pytest.approx(0.5 * L3)
    # small inertia about the link's own long axis
    assert m.body("link3").inertia[2] < 5.0
    # elbow-shoulder coupling at home equals the elbow diagonal (boom horizontal, link hanging)
    s = m.joint("shoulder").dofadr[0]
    assert M[s, e] == pytest.approx(J3, abs=0.5)


@pytest.mark.parametrize("shoulder", [0.0, 0.3, -0.4])
@pytest.mark.parametrize("elbow", [-0.8, -0.3, 0.0, 0.25, 0.6, 1.1])
def test_elbow_gravity_torque(arm, shoulder, elbow):
    """qfrc_bias is what must be overcome: M qacc + qfrc_bias = applied, so qfrc_bias = -tau_gravity.

    Physically, a positive elbow swings link three forward (+x); gravity pulls it back to hanging, so
    tau_gravity = -0.5 M g L sin(shoulder + elbow) and qfrc_bias[elbow] = +0.5 M g L sin(shoulder + elbow).
    """
    m, d = arm
    set_pose(m, d, shoulder=shoulder, elbow=elbow)
    e = m.joint("elbow").dofadr[0]
    # independent Newton-Euler torque of gravity about the elbow axis
    b = m.body("link3").id
    r = d.xipos[b] - d.xanchor[m.joint("elbow").id]
    tau_gravity = np.dot(np.cross(r, np.array([0.0, 0.0, -M3 * G])), d.xaxis[m.joint("elbow").id])
    assert tau_gravity == pytest.approx(-0.5 * M3 * G * L3 * np.sin(shoulder + elbow), abs=1.0)
    assert d.qfrc_bias[e] == pytest.approx(-tau_gravity, abs=1.0)
    if shoulder == 0.0:
        assert d.qfrc_bias[e] == pytest.approx(0.5 * M3 * G * L3 * np.sin(elbow), abs=1.0)
        # the physical direction: positive elbow moves the COM forward (+x of the boom / world)
        if elbow > 0:
            assert r[0] > 0


def test_sign_conventions(arm):
    m, d = arm
    tip = m.site("link3_tip").id
    boom_tip = m.body("link3").id
    set_pose(m, d)
    tip0, elbow_pos0 = d.site_xpos[tip].copy(), d.xpos[boom_tip].copy()
    np.testing.assert_allclose(elbow_pos0, [2.0, 0.0, 1.6], atol=1e-9)
    np.testing.assert_allclose(tip0 - elbow_pos0, [0.0, 0.0, -L3], atol=1e-9)  # hanging straight down
    set_pose(m, d, shoulder=0.2)
    assert d.xpos[boom_tip][2] > elbow_pos0[2]  # positive shoulder raises the boom
    set_pose(m, d, elbow=0.2)
    assert d.site_xpos[tip][0] > tip0[0]  # positive elbow swings link three out (+x)
    set_pose(m, d, base=0.2)
    assert d.xpos[boom_tip][1] > 0  # positive base turns +x towards +y


# ----------------------------------------------------------------------------------------------------
# cylinders


def test_elbow_pin_geometry(arm):
    """The sites realise a = 0.85, b = 0.28 and phi0 = 83.6 deg in the pitch plane of the elbow."""
    m, d = arm
    set_pose(m, d)
    anchor = d.xanchor[m.joint("elbow").id]
    axis = d.xaxis[m.joint("elbow").id]
    pa = d.site_xpos[m.site("elbow_cyl_base").id] - anchor
    pb = d.site_xpos[m.site("elbow_cyl_rod").id] - anchor
    # both pins in the pitch plane through the elbow axis
    assert abs(np.dot(pa, axis)) < 1e-9 and abs(np.dot(pb, axis)) < 1e-9
    assert np.linalg.norm(pa) == pytest.approx(ELBOW_A, abs=1e-5)
    assert np.linalg.norm(pb) == pytest.approx(ELBOW_B, abs=1e-5)
    assert in_plane_angle(pa, pb) == pytest.approx(ELBOW_PHI0, abs=1e-4)


def test_elbow_tendon_mid_stroke(arm):
    m, d = arm
    set_pose(m, d)
    length = d.tendon("elbow_cyl").length[0]
    r = moment_arm(m, d, "elbow_cyl", "elbow")
    L_ref, r_ref = law_of_cosines(ELBOW_A, ELBOW_B, ELBOW_PHI0)
    assert length == pytest.approx(0.865, abs=5e-3)
    assert r == pytest.approx(0.273, abs=5e-3)
    assert r > 0
    assert length == pytest.approx(L_ref, abs=1e-5)
    assert r == pytest.approx(r_ref, abs=1e-5)
    # the elbow cylinder does not depend on the shoulder or the base
    J = dense_ten_J(m, d)[m.tendon("elbow_cyl").id]
    assert abs(J[m.joint("shoulder").dofadr[0]]) < 1e-9
    assert abs(J[m.joint("base").dofadr[0]]) < 1e-9


def test_elbow_tendon_range_ends(arm):
    m, d = arm
    lo, hi = joint_range(m, "elbow")
    assert np.degrees(lo) == pytest.approx(-52.0, abs=1.0)
    assert np.degrees(hi) == pytest.approx(66.0, abs=1.0)
    expected_r = {lo: 0.20, hi: 0.11}
    for q, stroke_end in ((lo, ELBOW_STROKE[0]), (hi, ELBOW_STROKE[1])):
        set_pose(m, d, elbow=q)
        length = d.tendon("elbow_cyl").length[0]
        r = moment_arm(m, d, "elbow_cyl", "elbow")
        L_ref, r_ref = law_of_cosines(ELBOW_A, ELBOW_B, ELBOW_PHI0 + q)
        assert length == pytest.approx(stroke_end, abs=3e-3)
        assert length == pytest.approx(L_ref, abs=1e-5)
        assert r == pytest.approx(r_ref, abs=1e-5)
        assert r == pytest.approx(expected_r[q], abs=5e-3)
    # joint range lies inside the stroke (joint stop engages first, by at most 0.3 deg)
    for q, stroke_end in ((lo, ELBOW_STROKE[0]), (hi, ELBOW_STROKE[1])):
        phi_end = np.arccos((ELBOW_A**2 + ELBOW_B**2 - stroke_end**2) / (2 * ELBOW_A * ELBOW_B))
        q_end = phi_end - ELBOW_PHI0
        assert abs(q - q_end) < np.radians(0.3)
        assert abs(q) <= abs(q_end) + 1e-12


@pytest.mark.parametrize(("tendon", "joint"), [("elbow_cyl", "elbow"), ("shoulder_cyl", "shoulder")])
def test_moment_arm_positive_and_equals_dL_dq(arm, tendon, joint):
    """Positive joint angle extends the cylinder over the whole range; ten_J matches a finite difference."""
    m, d = arm
    lo, hi = joint_range(m, joint)
    h = 1e-6
    arms = []
    for q in np.linspace(lo, hi, 41):
        set_pose(m, d, **{joint: q})
        r = moment_arm(m, d, tendon, joint)
        set_pose(m, d, **{joint: q + h})
        lp = d.tendon(tendon).length[0]
        set_pose(m, d, **{joint: q - h})
        lm = d.tendon(tendon).length[0]
        assert r == pytest.approx((lp - lm) / (2 * h), abs=1e-6)
        arms.append(r)
    arms = np.array(arms)
    assert np.all(arms > 0)
    if joint == "shoulder":
        assert arms.min() >= 0.15


def test_shoulder_range_and_stroke(arm):
    m, d = arm
    lo, hi = joint_range(m, "shoulder")
    assert np.degrees(lo) == pytest.approx(-30.0, abs=3.0)
    assert np.degrees(hi) == pytest.approx(50.0, abs=3.0)
    # independent law-of-cosines check from the pin positions relative to the shoulder pivot
    set_pose(m, d)
    anchor = d.xanchor[m.joint("shoulder").id]
    pa = d.site_xpos[m.site("shoulder_cyl_base").id] - anchor
    pb = d.site_xpos[m.site("shoulder_cyl_rod").id] - anchor
    a, b, phi0 = np.linalg.norm(pa), np.linalg.norm(pb), in_plane_angle(pa, pb)
    for q, stroke_end in ((lo, SHOULDER_STROKE[0]), (hi, SHOULDER_STROKE[1])):
        set_pose(m, d, shoulder=q)
        length = d.tendon("shoulder_cyl").length[0]
        L_ref, r_ref = law_of_cosines(a, b, phi0 + q)
        assert length == pytest.approx(stroke_end, abs=3e-3)
        assert length == pytest.approx(L_ref, abs=1e-5)
        assert moment_arm(m, d, "shoulder_cyl", "shoulder") == pytest.approx(r_ref, abs=1e-5)
    # a buildable cylinder: retracted length exceeds the stroke
    assert SHOULDER_STROKE[0] > SHOULDER_STROKE[1] - SHOULDER_STROKE[0]
    # shoulder cylinder is not affected by the elbow
    set_pose(m, d, elbow=0.5)
    assert abs(moment_arm(m, d, "shoulder_cyl", "elbow")) < 1e-12


def test_home_keyframe(arm):
    m, d = arm
    key = m.key("home")
    np.testing.assert_array_equal(key.qpos, 0.0)
    np.testing.assert_array_equal(key.qvel, 0.0)
    mujoco.mj_resetDataKeyframe(m, d, key.id)
    mujoco.mj_forward(m, d)
    e = m.joint("elbow").dofadr[0]
    # elbow hanging: no gravity torque at the elbow, link three vertical below the elbow
    assert abs(d.qfrc_bias[e]) < 1e-6
    tip = d.site_xpos[m.site("link3_tip").id]
    np.testing.assert_allclose(tip - d.xanchor[m.joint("elbow").id], [0.0, 0.0, -L3], atol=1e-9)
    assert tip[2] > 0.0  # above the floor
    # at rest: with base and shoulder held (locked), the elbow stays put under gravity
    spec = mujoco.MjSpec.from_file(str(SCENE_XML))
    for name in ("base", "shoulder"):
        spec.delete(spec.joint(name))
    spec.delete(spec.key("home"))  # its qpos has the size of the full arm
    m1 = spec.compile()
    d1 = mujoco.MjData(m1)
    mujoco.mj_resetData(m1, d1)
    for _ in range(1000):
        mujoco.mj_step(m1, d1)
    assert abs(d1.qpos[0]) < 1e-9 and abs(d1.qvel[0]) < 1e-9
    # mid-stroke of the elbow cylinder at home
    mid = 0.5 * (ELBOW_STROKE[0] + ELBOW_STROKE[1])
    assert d.tendon("elbow_cyl").length[0] == pytest.approx(mid, abs=0.02)


# ----------------------------------------------------------------------------------------------------
# mass-damper


def test_mass_damper_structure():
    m = mujoco.MjModel.from_xml_path(str(MASS_DAMPER_XML))
    assert m.nq == m.nv == 1 and m.nu == 0
    j = m.joint("link")
    assert j.type[0] == mujoco.mjtJoint.mjJNT_HINGE
    assert j.limited[0] == 0
    np.testing.assert_allclose(j.axis, [0.0, 0.0, 1.0])
    np.testing.assert_array_equal(m.opt.gravity, 0.0)
    assert m.opt.timestep == pytest.approx(1e-3)
    assert m.dof_damping[0] == 0.0 and m.dof_armature[0] == 0.0
    # axis through the COM: joint at the body origin, COM at the body origin
    np.testing.assert_allclose(j.pos, 0.0)
    np.testing.assert_allclose(m.body("rotor").ipos, 0.0)
    d = mujoco.MjData(m)
    M = np.zeros((1, 1))
    mujoco.mj_forward(m, d)
    mujoco.mj_fullM(m, d, M)
    assert M[0, 0] == pytest.approx(1.0)  # default J
    d.qpos[0] = 1.0
    mujoco.mj_forward(m, d)
    assert abs(d.qfrc_bias[0]) < 1e-12  # no gravity torque at any angle


def test_mass_damper_set_J_B_via_mjspec():
    J, B = 303.0, 15355.0
    spec = mujoco.MjSpec.from_file(str(MASS_DAMPER_XML))
    set_mass_damper(spec, J, B)
    m = spec.compile()
    d = mujoco.MjData(m)
    M = np.zeros((1, 1))
    mujoco.mj_forward(m, d)
    mujoco.mj_fullM(m, d, M)
    assert M[0, 0] == pytest.approx(J)
    assert m.dof_damping[0] == pytest.approx(B)
    # forward dynamics at an arbitrary state: J*qacc + B*qvel = u
    u, v = 2000.0, 0.05
    d.qvel[0] = v
    d.qfrc_applied[0] = u
    mujoco.mj_forward(m, d)
    assert J * d.qacc[0] + B * v == pytest.approx(u, rel=1e-9)


def test_mass_damper_step_response():
    """Constant u for 1 s: theta' = u/B (1 - exp(-B t / J)) within 1 % (dt = 1e-4, implicitfast)."""
    J, B, u = 303.0, 15355.0, 1000.0
    spec = mujoco.MjSpec.from_file(str(MASS_DAMPER_XML))
    set_mass_damper(spec, J, B)
    spec.option.timestep = 1e-4
    m = spec.compile()
    d = mujoco.MjData(m)
    n = int(round(1.0 / m.opt.timestep))
    t, v, th = np.zeros(n), np.zeros(n), np.zeros(n)
    for k in range(n):
        d.qfrc_applied[0] = u
        mujoco.mj_step(m, d)
        t[k], v[k], th[k] = d.time, d.qvel[0], d.qpos[0]
    tau = J / B
    v_ref = u / B * (1.0 - np.exp(-t / tau))
    np.testing.assert_allclose(v, v_ref, rtol=0.01)
    th_ref = u / B * (t - tau * (1.0 - np.exp(-t / tau)))
    np.testing.assert_allclose(th[-1], th_ref[-1], rtol=0.01)
    # th'' consistent with the ODE: finite-difference acceleration vs (u - B v)/J
    acc = np.diff(v) / m.opt.timestep
    acc_ref = (u - B * v[1:]) / J
    np.testing.assert_allclose(acc, acc_ref, atol=0.01 * u / J)
