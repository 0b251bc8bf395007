<!-- Tsiclon angle manipulator on a shop floor, with a pick station at each
     end of its +-90 deg swing and one straight ahead (visual only). -->
<mujoco model="tsiclon scene">
  <include file="tsiclon.xml"/>

  <statistic center="0.2 0 0.6" extent="1.4"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="150" elevation="-25"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512" height="3072"/>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
      rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5" reflectance="0.2"/>
  </asset>

  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" size="0 0 0.05" type="plane" material="groundplane" contype="0" conaffinity="0"/>
    <!-- stations under the gripper at phi = -pi/2, 0, +pi/2 (top 30 mm below the payload) -->
    <geom name="station_left" type="box" pos="0 0.6 0.39" size="0.12 0.12 0.39" rgba="0.5 0.45 0.35 1"
      contype="0" conaffinity="0"/>
    <geom name="station_front" type="box" pos="0.6 0 0.39" size="0.12 0.12 0.39" rgba="0.5 0.45 0.35 1"
      contype="0" conaffinity="0"/>
    <geom name="station_right" type="box" pos="0 -0.6 0.39" size="0.12 0.12 0.39" rgba="0.5 0.45 0.35 1"
      contype="0" conaffinity="0"/>
  </worldbody>
</mujoco>
