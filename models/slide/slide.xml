<!--
  hydrosim: a linear plant, a hydraulic cylinder driving a mass on a spring (Hopsan's "Position Servo" load).

  One body "carriage" on the slide joint "piston" (axis +x, through the body's COM), gravity off. The joint
  coordinate is the piston's extension y (m): 0 = fully retracted, the range [0, 1] m is the cylinder's
  stroke (a joint limit). The spring to the fixed attachment is the joint stiffness (springref 0): the
  spring force on the carriage is -k y. The cylinder force (N, positive extends) is applied by the testbed
  along the joint (qfrc_applied[0]); the model has no actuator.

  HOW THE TESTBED SETS THE LOAD (mujoco.MjSpec, before compiling):
    mass : spec.body("carriage").mass (and a matching diagonal inertia; only the mass matters on a slide)
    k    : spec.joint("piston").stiffness[0]  (N/m; MuJoCo 4 takes a 3-vector of polynomial coefficients)
  Defaults here: mass = 100 kg, k = 100 N/m, no damping, timestep 1e-4 s (Hopsan's step for this model).
-->
<mujoco model="hydrosim_slide">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>

  <option timestep="0.0001" integrator="implicitfast" gravity="0 0 0"/>

  <default>
    <default class="slide">
      <joint type="slide" axis="1 0 0" damping="0" armature="0" frictionloss="0" stiffness="100" springref="0"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" density="0"/>
      </default>
    </default>
  </default>

  <statistic center="0.5 0 0.1" extent="1.5"/>

  <worldbody>
    <light name="top" pos="0.5 0 3" dir="0 0 -1" directional="true"/>
    <geom name="ground" class="visual" type="plane" size="1.5 0.5 0.05" rgba="0.2 0.3 0.4 1"/>
    <geom name="barrel" class="visual" type="box" size="0.5 0.05 0.05" pos="-0.5 0 0.1" rgba="0.35 0.35 0.38 1"/>
    <camera name="side" pos="0.5 -2.5 0.6" xyaxes="1 0 0 0 0.2 1"/>

    <body name="carriage" childclass="slide" pos="0 0 0.1">
      <inertial pos="0 0 0" mass="100" diaginertia="1 1 1"/>
      <joint name="piston" range="0 1"/>
      <geom name="rod" class="visual" type="box" size="0.5 0.015 0.015" pos="-0.5 0 0" rgba="0.8 0.8 0.8 1"/>
      <geom name="load" class="visual" type="box" size="0.08 0.12 0.12" pos="0.08 0 0" rgba="0.9 0.6 0.1 1"/>
    </body>
  </worldbody>
</mujoco>
