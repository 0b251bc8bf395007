<mujoco model="arm">
  <!-- A two-joint arm in a horizontal plane (both hinges vertical, as the Tsiclon's: gravity gives
       no torque about them), each joint turned by a pneumatic drive through a rack on a pinion of
       pitch radius l: a lever of constant arm l, so actuator_length = l q (the rack's travel, m),
       ctrl = the piston force (N) and the joint torque l F. Every number and its source: README.md. -->
  <compiler angle="radian"/>
  <option timestep="0.001"/>
  <default>
    <!-- end stops: rubber bumpers, 4 ms (the Tsiclon's); hard stiction as the Tsiclon's hinge -->
    <joint type="hinge" axis="0 0 1" solreflimit="0.004 1" solimpfriction="0.99 0.999 0.001"/>
    <geom contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.01" rgba="0.8 0.8 0.8 1"/>
    <geom name="column" type="cylinder" pos="0 0 0.3" size="0.06 0.3" rgba="0.35 0.35 0.4 1"/>
    <body name="upper" pos="0 0 0.65">
      <!-- shoulder: range +-90 deg, the rack's full stroke l pi; armature: the two pistons, rods and rack,
           0.6 kg at l = 0.03 m (the Tsiclon's, assumed): 0.6 x 0.03^2 = 5.4e-4 kg m^2 -->
      <joint name="shoulder" range="-1.5708 1.5708" armature="5.4e-4"/>
      <geom name="shoulder_hub" type="cylinder" size="0.05 0.04" mass="0.7" rgba="0.35 0.35 0.4 1"/>
      <!-- upper link: aluminium tube 50 x 4 mm, 0.4 m: 2700 kg/m^3 x 5.78e-4 m^2 x 0.4 m = 0.62 kg -->
      <geom name="upper_link" type="cylinder" fromto="0.05 0 0 0.4 0 0" size="0.025" mass="0.62"
            rgba="0.75 0.76 0.78 1"/>
      <body name="fore" pos="0.45 0 0">
        <!-- elbow: range +-90 deg; armature: one 25 mm drive's piston, rod and rack, 0.3 kg at l = 0.02 m
             (assumed): 0.3 x 0.02^2 = 1.2e-4 kg m^2 -->
        <joint name="elbow" range="-1.5708 1.5708" armature="1.2e-4"/>
        <!-- elbow hub with its drive: 1.2 kg (assumed) -->
        <geom name="elbow_hub" type="cylinder" size="0.045 0.035" mass="1.2" rgba="0.35 0.35 0.4 1"/>
        <!-- forearm: aluminium tube 40 x 3 mm, 0.3 m: 2700 x 3.49e-4 x 0.3 = 0.28 kg -->
        <geom name="forearm" type="cylinder" fromto="0.045 0 0 0.3 0 0" size="0.02" mass="0.28"
              rgba="0.75 0.76 0.78 1"/>
        <body name="hand" pos="0.35 0 0">
          <!-- gripper 0.5 kg and a 1.0 kg payload (assumed), centred on the hand -->
          <geom name="gripper" type="box" size="0.035 0.03 0.025" mass="0.5" rgba="0.75 0.76 0.78 1"/>
          <geom name="payload" type="box" pos="0 0 -0.05" size="0.03 0.025 0.025" mass="1.0"
                rgba="0.85 0.55 0.2 1"/>
          <site name="gripper" size="0.008" rgba="1 0.2 0.2 1"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="shoulder" joint="shoulder" gear="0.03"/>
    <motor name="elbow" joint="elbow" gear="0.02"/>
  </actuator>
  <keyframe><key name="home" qpos="0 0"/></keyframe>
</mujoco>
