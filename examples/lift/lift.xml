<mujoco model="lift">
  <!-- A vertical lift: a guided carriage with its payload, 15 kg in all, raised by a 32 mm
       ISO 15552 cylinder (Festo DSBC-32-300 class: bore 32 mm, rod 12 mm, stroke 300 mm) standing
       under it. Every number and its source: README.md in this folder. -->
  <compiler angle="radian"/>
  <option timestep="0.001" gravity="0 0 -9.81"/>
  <default>
    <!-- end stops: the cylinder's own cushioned heads, assumed 4 ms time constant as the Tsiclon's bumpers -->
    <joint solreflimit="0.004 1"/>
    <geom contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="0.5 0.5 0.01" rgba="0.8 0.8 0.8 1"/>
    <geom name="column" type="box" pos="0 -0.09 0.35" size="0.04 0.03 0.35" rgba="0.5 0.5 0.55 1"/>
    <geom name="barrel" type="cylinder" pos="0 0 0.2" size="0.023 0.18" rgba="0.55 0.6 0.7 1"/>
    <body name="carriage" pos="0 0 0.45">
      <!-- +z up: the piston's A (cap) side pushes the carriage up, against gravity -->
      <joint name="lift" type="slide" axis="0 0 1" range="0 0.3"/>
      <!-- carriage: guide plate, rod clevis, piston and 12 mm rod, 3 kg (assumed) -->
      <geom name="carriage" type="box" size="0.08 0.06 0.015" mass="3" rgba="0.85 0.45 0.1 1"/>
      <!-- payload: a 12 kg stack of tiles on the plate (assumed) -->
      <geom name="payload" type="box" pos="0 0 0.06" size="0.075 0.055 0.045" mass="12" rgba="0.7 0.3 0.2 1"/>
    </body>
  </worldbody>
  <actuator>
    <!-- ctrl = piston force (N), gear 1: actuator_length = the piston's position (m) -->
    <motor name="lift" joint="lift"/>
  </actuator>
  <keyframe><key name="home" qpos="0.05"/></keyframe>
</mujoco>
