<!-- Single-axis test bench: the seed's X axis alone. A 46 kg carriage on an
     Origa P210 rodless cylinder, 1200 mm stroke (seed, section 3.1). The
     pneumatic drive (pneumanip.actuators) writes the piston force to the
     motor "x"; its friction goes into the joint's frictionloss. -->
<mujoco model="bench">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001"/>
  <default>
    <!-- end stops: rubber bumpers, assumed 4 ms time constant (2 x the step is the stiffest stable), where no drive
         acts (the pneumatic layer makes a driven joint's range a rigid, inelastic stop).
         solimpfriction near 1 makes the frictionloss constraint hard: a carriage held just
         below breakaway creeps about 2 um in 70 ms, the order of real seals pre-sliding
         displacement; the default (0.9) creeps ten times as far. -->
    <joint solreflimit="0.004 1" solimpfriction="0.99 0.999 0.001"/>
    <geom contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <light pos="0 -1 2" dir="0 0.5 -1"/>
    <geom name="floor" type="plane" size="2 1 0.1" rgba="0.8 0.8 0.8 1"/>
    <geom name="barrel" type="box" pos="0.6 0 0.1" size="0.65 0.02 0.02" rgba="0.6 0.6 0.65 1"/>
    <body name="carriage" pos="0 0 0.14">
      <joint name="x" type="slide" axis="1 0 0" range="0 1.2"/>
      <!-- 46 kg: the seed's payload including carriage -->
      <geom name="carriage" type="box" size="0.06 0.05 0.02" mass="46" rgba="0.2 0.4 0.8 1"/>
      <site name="tool" pos="0 0 0.03"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="x" joint="x"/>
  </actuator>
  <sensor>
    <jointpos name="x" joint="x"/>
  </sensor>
  <keyframe>
    <key name="home" qpos="0.3"/>
  </keyframe>
</mujoco>
