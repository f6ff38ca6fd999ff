<!--
  hydrosim: three-link hydraulic manipulator (turret / boom / link three).

  Kinematic chain (world frame: z up, the arm reaches along +x when base = 0):
    pedestal (fixed, 0.6 m tall)
      turret  (link 1)  joint "base"     : hinge, axis +z (yaw), electric servo (not modelled here)
        boom  (link 2)  joint "shoulder" : hinge, axis -y (pitch), pivot 1.0 m above the turret floor
          link3 (link 3) joint "elbow"   : hinge, axis -y (pitch), pivot at the boom tip (2.0 m along the boom)

  SIGN CONVENTIONS (radians)
    base     > 0 : the arm turns counter-clockwise seen from above (+x towards +y).
    shoulder = 0 : boom horizontal (along +x); shoulder > 0 RAISES the boom (tip moves up, +z).
    elbow    = 0 : link three perpendicular to the boom, i.e. hanging straight down (-z) when shoulder = 0;
    elbow    > 0 : link three swings OUT/forward (its tip moves away from the turret, towards +x).
    With both pitch axes along -y, the absolute angle of link three from the vertical is shoulder + elbow, so the
    gravity torque on the elbow is tau_g = -0.5*M*g*L*sin(shoulder + elbow) = -3172*sin(shoulder + elbow) N m
    (restoring towards hanging); MuJoCo's qfrc_bias[elbow] at zero velocity is +3172*sin(shoulder + elbow).
    Both cylinders EXTEND for a positive joint angle: tendon length grows with the angle and the moment arm
    dL/dq = ten_J[tendon, dof] > 0 over the whole range.

  ELBOW CYLINDER (tendon "elbow_cyl", geometry of /work/shared/reference/hydraulics.md)
    base pin  site "elbow_cyl_base" on the boom, a = 0.85 m from the elbow axis, 6.4 deg below the boom axis
              (pointing back towards the turret): (-0.844703, 0, -0.094749) from the elbow pivot.
    rod eye   site "elbow_cyl_rod" on link three, b = 0.28 m from the elbow axis, on the link axis.
    angle between them seen from the elbow axis: phi = 83.6 deg + elbow.
    L = sqrt(a^2 + b^2 - 2ab cos(phi)); moment arm r = a*b*sin(phi)/L.
      elbow = 0       : L = 0.8648 m (mid-stroke), r = 0.2735 m
      retracted 0.63 m: elbow = -0.90190 rad (-51.67 deg), r = 0.1998 m
      extended  1.10 m: elbow = +1.14590 rad (+65.66 deg), r = 0.1106 m
    stroke 0.47 m = tendon range [0.63, 1.10] (limited: end stops). Joint range = [-0.9018, 1.1458] rad,
    rounded inwards (< 0.01 deg inside the stroke ends), so the joint limits engage first.

  SHOULDER CYLINDER (tendon "shoulder_cyl")
    base pin  site "shoulder_cyl_base" on the turret, 0.8 m below the shoulder pivot and 0.1 m behind it:
              (-0.1, 0, -0.8) from the pivot, a = 0.8062 m.
    rod eye   site "shoulder_cyl_rod" on the boom, 1.2 m along the boom, 0.2 m below its axis:
              (1.2, 0, -0.2) from the pivot, b = 1.2166 m.
    angle between them seen from the shoulder axis: phi = 87.66 deg + shoulder.
      shoulder = 0    : L = 1.4318 m, r = 0.6845 m
      retracted 1.04 m: shoulder = -0.52307 rad (-29.97 deg), r = 0.7971 m
      extended  1.89 m: shoulder = +0.86669 rad (+49.66 deg), r = 0.3518 m
    stroke 0.85 m = tendon range [1.04, 1.89] (retracted length 1.04 > stroke + 0.19 m dead length, i.e. a
    buildable cylinder; a base pin slightly forward of the pivot would need a retracted length shorter than the
    stroke). Joint range = [-0.5230, 0.8666] rad, rounded inwards.

  MASSES (explicit <inertial> everywhere, inertiafromgeom="false": geoms are visual only and add no mass)
    turret 200 kg, COM 0.5 m up, solid cylinder r = 0.35 m, h = 1.0 m.
    boom   300 kg, COM at 1.0 m, beam 2.0 m x 0.2 m x 0.2 m: I = 2 (long axis), 101 (transverse) kg m^2.
    link3  462 kg, COM at 0.7 m along the link, I_com = 76.62 kg m^2 transverse (303 - 462*0.7^2) and
           1.5 kg m^2 about its long axis: inertia about the elbow axis = 303 kg m^2. No armature anywhere.

  No actuators: the testbed adds them with mujoco.MjSpec.
-->
<mujoco model="hydrosim_arm">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>

  <option timestep="0.001" integrator="implicitfast"/>

  <default>
    <default class="arm">
      <joint type="hinge" damping="0" armature="0" frictionloss="0"/>
      <default class="yaw">
        <joint axis="0 0 1"/>
      </default>
      <default class="pitch">
        <joint axis="0 -1 0"/>
      </default>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" density="0" rgba="0.9 0.6 0.1 1"/>
        <default class="steel">
          <geom rgba="0.35 0.35 0.38 1"/>
        </default>
      </default>
      <default class="pin">
        <site type="sphere" size="0.04" group="3" rgba="0.1 0.1 0.1 1"/>
      </default>
      <default class="cylinder">
        <tendon width="0.03" rgba="0.75 0.75 0.8 1" limited="true"/>
      </default>
    </default>
  </default>

  <worldbody>
    <geom name="pedestal" class="steel" type="cylinder" size="0.3 0.3" pos="0 0 0.3"/>

    <body name="turret" childclass="arm" pos="0 0 0.6">
      <inertial pos="0 0 0.5" mass="200" diaginertia="22.8 22.8 12.25"/>
      <joint name="base" class="yaw" range="-3.14159 3.14159"/>
      <geom name="turret" class="visual" type="box" size="0.3 0.25 0.5" pos="0 0 0.5"/>
      <site name="shoulder_cyl_base" class="pin" pos="-0.1 0 0.2"/>

      <body name="boom" pos="0 0 1.0">
        <inertial pos="1.0 0 0" mass="300" diaginertia="2 101 101"/>
        <joint name="shoulder" class="pitch" range="-0.5230 0.8666"/>
        <geom name="boom" class="visual" type="box" size="1.0 0.1 0.1" pos="1.0 0 0"/>
        <geom name="shoulder_pivot" class="steel" type="cylinder" size="0.12 0.16" zaxis="0 1 0"/>
        <site name="shoulder_cyl_rod" class="pin" pos="1.2 0 -0.2"/>
        <site name="elbow_cyl_base" class="pin" pos="1.155297 0 -0.094749"/>

        <body name="link3" pos="2.0 0 0">
          <inertial pos="0 0 -0.7" mass="462" diaginertia="76.62 76.62 1.5"/>
          <joint name="elbow" class="pitch" range="-0.9018 1.1458"/>
          <geom name="link3" class="visual" type="capsule" size="0.08" fromto="0 0 0 0 0 -1.4"/>
          <geom name="elbow_pivot" class="steel" type="cylinder" size="0.1 0.14" zaxis="0 1 0"/>
          <site name="elbow_cyl_rod" class="pin" pos="0 0 -0.28"/>
          <site name="link3_tip" class="pin" pos="0 0 -1.4"/>
        </body>
      </body>
    </body>
  </worldbody>

  <tendon>
    <spatial name="shoulder_cyl" class="cylinder" range="1.04 1.89">
      <site site="shoulder_cyl_base"/>
      <site site="shoulder_cyl_rod"/>
    </spatial>
    <spatial name="elbow_cyl" class="cylinder" range="0.63 1.10">
      <site site="elbow_cyl_base"/>
      <site site="elbow_cyl_rod"/>
    </spatial>
  </tendon>
</mujoco>
