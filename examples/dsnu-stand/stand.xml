<mujoco model="dsnu-stand">
  <!-- The DSNU-20 stand of A. Voronin's thesis (Brno University of Technology, 2021): a vertical
       Festo DSNU-20-200-PPS-A lifting its guided carriage and a 6.25 kg load. Every number and its
       source: README.md in this folder. -->
  <compiler angle="radian"/>
  <option timestep="0.001" gravity="0 0 -9.81"/>
  <default>
    <!-- end stops: the joint's range, rigid (the drive's); the dampers and cushions are the drive's (stand.toml) -->
    <joint solreflimit="0.004 1"/>
    <geom contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <geom name="base" type="box" pos="0 0 -0.01" size="0.12 0.12 0.01" rgba="0.8 0.8 0.8 1"/>
    <geom name="barrel" type="cylinder" pos="0 0 0.13" size="0.012 0.13" rgba="0.55 0.6 0.7 1"/>
    <body name="carriage" pos="0 0 0.3">
      <!-- +z up: chamber A (cap side, below the piston) pushes the carriage up, against gravity -->
      <!-- the stand's stops: 0 and 193.82 mm of the 200 mm stroke (models/params.m line 212, gp = 0.19382) -->
      <joint name="x" type="slide" axis="0 0 1" range="0 0.19382"/>
      <!-- moving parts besides the load: 6.7798 kg, the thesis' estimate (models/params.m line 56) -->
      <geom name="carriage" type="box" size="0.06 0.05 0.015" mass="6.7798462575453" rgba="0.85 0.45 0.1 1"/>
      <!-- the load: 6.25 kg (the records' Settings.Load; models/params.m line 57) -->
      <geom name="load" type="box" pos="0 0 0.045" size="0.05 0.04 0.03" mass="6.25" rgba="0.7 0.3 0.2 1"/>
    </body>
  </worldbody>
  <actuator>
    <!-- ctrl = piston force (N), gear 1: actuator length = the piston's position (m) -->
    <motor name="x" joint="x"/>
  </actuator>
  <keyframe><key name="home" qpos="0"/></keyframe>
</mujoco>
