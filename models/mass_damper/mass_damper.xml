<!--
  hydrosim: the paper's identified one-DOF plant  J*th'' + B*th' = u + D.

  A single body "rotor" on the hinge joint "link" (axis +z) that passes through the body's COM, and gravity is
  switched off, so the only forces are the joint damping and what the testbed applies (actuator / qfrc_applied).

  HOW THE TESTBED SETS J AND B (mujoco.MjSpec, before compiling):
    J : the Z component (index 2) of the body's diagonal inertia, spec.body("rotor").inertia[2].
        The compiler requires A + B >= C for the diagonal inertia, so set all three components, e.g.
        spec.body("rotor").inertia = [J/2, J/2, J]   (a flat disc; only the z component matters).
    B : the linear coefficient (index 0) of the joint damping, which is a 3-vector [a, b, c] in MuJoCo 4
        (f = -(a v + b v|v| + c v^3)): spec.joint("link").damping = [B, 0, 0].
  Defaults here: J = 1 kg m^2, B = 0.  Theta = qpos[0], theta' = qvel[0] (positive counter-clockwise about +z).
  The joint is unlimited. The mass (1 kg) is irrelevant: the axis passes through the COM.
-->
<mujoco model="hydrosim_mass_damper">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>

  <option timestep="0.001" integrator="implicitfast" gravity="0 0 0"/>

  <default>
    <default class="mass_damper">
      <joint type="hinge" axis="0 0 1" damping="0" armature="0" frictionloss="0" limited="false"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" density="0"/>
      </default>
    </default>
  </default>

  <statistic center="0.2 0 0.1" extent="1.2"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="-90" elevation="-60"/>
  </visual>

  <worldbody>
    <light name="top" pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="ground" class="visual" type="plane" size="1 1 0.05" rgba="0.2 0.3 0.4 1"/>
    <geom name="zero_mark" class="visual" type="box" size="0.3 0.005 0.002" pos="0.3 0 0.001"
          rgba="0.8 0.8 0.8 1"/>
    <camera name="top" pos="0 0 2.5" xyaxes="1 0 0 0 1 0"/>

    <body name="rotor" childclass="mass_damper" pos="0 0 0.1">
      <inertial pos="0 0 0" mass="1" diaginertia="0.5 0.5 1"/>
      <joint name="link"/>
      <geom name="hub" class="visual" type="cylinder" size="0.06 0.03" rgba="0.35 0.35 0.38 1"/>
      <!-- 0.5 m pointer along the body's +x: shows theta. -->
      <geom name="pointer" class="visual" type="box" size="0.25 0.02 0.02" pos="0.25 0 0"
            rgba="0.9 0.6 0.1 1"/>
    </body>
  </worldbody>
</mujoco>
