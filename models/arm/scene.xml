<!-- hydrosim: scene for the three-link hydraulic arm (arm.xml) with a floor, a light, a camera and the home pose. -->
<mujoco model="hydrosim_arm_scene">
  <include file="arm.xml"/>

  <statistic center="1.2 0 1.0" extent="3.0"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <rgba haze="0.15 0.25 0.35 1"/>
    <global azimuth="-120" elevation="-20" offwidth="1280" offheight="720"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512" height="3072"/>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4" rgb2="0.1 0.2 0.3"
             markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5" reflectance="0.2"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 6" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="groundplane"/>
    <!-- Fixed camera at (3.2, -4.8, 2.6) looking at (1.1, 0, 1.0): the arm seen from the front-right side. -->
    <camera name="overview" pos="3.2 -4.8 2.6" xyaxes="0.9162 0.4008 0 -0.1171 0.2676 0.9564" fovy="50"/>
  </worldbody>

  <keyframe>
    <!-- base 0, boom horizontal, link three hanging straight down, at rest (qvel = 0). -->
    <key name="home" qpos="0 0 0" qvel="0 0 0"/>
  </keyframe>
</mujoco>
