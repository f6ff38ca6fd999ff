<!-- A one-degree-of-freedom boom lifted by a valve-controlled hydraulic cylinder: the MuJoCo actuator plugin
     hydrosim.valve_cylinder (docs/plugin.md). Register it first: `import hydrosim.plugin`.
     Geometry of docs/valve_cylinder.md: base pin 0.85 m from the hinge, rod eye 0.28 m along the boom, 83.6 deg
     apart at q = 0; retracted pin-to-pin length 0.63 m, stroke 0.47 m (the elbow cylinder, 63/36 mm).
     ctrl = the spool command (normalised, -1..1); the force acts along the tendon "cylinder". -->
<mujoco model="boom">
  <compiler angle="radian"/>
  <option timestep="0.001" gravity="0 0 -9.81"/>
  <extension>
    <plugin plugin="hydrosim.valve_cylinder">
      <instance name="boom_cylinder">
        <config key="size" value="elbow"/>
        <config key="supply_pressure" value="210e5"/>
        <config key="retracted_length" value="0.63"/>
        <config key="initial_position" value="0.234763"/>
        <config key="initial_load" value="7000"/>
      </instance>
    </plugin>
  </extension>
  <worldbody>
    <site name="base_pin" pos="0.094733 0 -0.844704" size="0.02"/>
    <geom type="box" pos="0 0 -0.5" size="0.05 0.05 0.5" contype="0" conaffinity="0" rgba="0.5 0.5 0.5 1"/>
    <body name="boom">
      <joint name="hinge" type="hinge" axis="0 -1 0" range="-1.2 1.2"/>
      <inertial pos="0.7 0 0" mass="300" diaginertia="2 49 49"/>
      <geom type="capsule" fromto="0 0 0 1.4 0 0" size="0.05" contype="0" conaffinity="0" rgba="0.9 0.6 0.1 1"/>
      <site name="rod_eye" pos="0.28 0 0" size="0.02"/>
    </body>
  </worldbody>
  <tendon>
    <spatial name="cylinder" width="0.02" rgba="0.2 0.4 0.9 1">
      <site site="base_pin"/>
      <site site="rod_eye"/>
    </spatial>
  </tendon>
  <actuator>
    <plugin name="cylinder" instance="boom_cylinder" tendon="cylinder"/>
  </actuator>
  <sensor>
    <plugin name="hydraulics" instance="boom_cylinder"/>
    <jointpos name="angle" joint="hinge"/>
  </sensor>
</mujoco>
