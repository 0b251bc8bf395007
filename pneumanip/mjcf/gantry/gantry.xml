<!-- Five-DOF pneumatic gantry for building inspection (seed, section 3).
     X: Origa P210 rodless cylinder, 1200 mm stroke, 25 mm bore; everything
     it carries (X carriage, Y axis, Z axis, rotary, gripper, the inspection
     equipment) sums to the seed's moving mass of 46 kg. Y (300 mm), Z
     (200 mm, vertical), a rack-and-pinion rotary (+-90 deg) and a parallel
     gripper (10 mm per jaw) ride on it.

     Each axis is a <motor> named like its joint, gear chosen so that
     actuator_length is the piston (rack) displacement in m and ctrl the piston
     force in N; the pneumatic layer writes ctrl and the joint's frictionloss.
     Signs: +x along the beam, +y from the beam towards the wall, +z DOWN
     (z = 0 retracted at the top), +rot counter-clockwise seen from above,
     +grip opens (each jaw moves grip metres outwards).
     Every number and its source: README.md in this folder. -->
<mujoco model="gantry">
  <compiler angle="radian" autolimits="true"/>
  <!-- elliptic cone and impratio 10: stiff friction so that a held brick does not creep (Menagerie practice for grasping) -->
  <option timestep="0.001" cone="elliptic" impratio="10"/>

  <default>
    <default class="gantry">
      <!-- end stops: rubber bumpers, assumed 4 ms time constant (2 x the step is the stiffest stable), on the joints
           no drive acts on (the pneumatic layer makes the driven joints' ranges rigid, inelastic stops);
           frictionloss 0: the pneumatic layer writes it every step -->
      <!-- solimpfriction near 1: hard stiction (a drive held just below breakaway creeps
           microns, like real seals pre-sliding; the default 0.9 creeps ten times as far) -->
      <joint solreflimit="0.004 1" solimpfriction="0.99 0.999 0.001" damping="0" frictionloss="0"/>
      <geom contype="0" conaffinity="0" rgba="0.75 0.76 0.78 1"/>
      <default class="barrel">
        <geom rgba="0.55 0.6 0.7 1"/>
      </default>
      <default class="carriage">
        <geom rgba="0.2 0.4 0.8 1"/>
      </default>
      <!-- jaws: the only robot geoms that collide, and only with the work piece
           (contype bit 1; the brick's conaffinity has it, the table's and the floor's do not) -->
      <default class="finger">
        <geom type="box" contype="2" conaffinity="0" condim="4" friction="1 0.005 0.0001"
          rgba="0.15 0.15 0.15 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <!-- X cylinder, fixed: barrel along x at 1.30 m and its two end caps
         (the caps bolt to the frame beam that scene.xml adds) -->
    <geom name="x_barrel" class="barrel" type="box" pos="0.6 0 1.3" size="0.8 0.02 0.02"/>
    <geom name="x_cap_0" class="barrel" type="box" pos="-0.2 0 1.35" size="0.03 0.03 0.07"/>
    <geom name="x_cap_1" class="barrel" type="box" pos="1.4 0 1.35" size="0.03 0.03 0.07"/>

    <body name="x_carriage" pos="0 0 1.3" childclass="gantry">
      <joint name="x" type="slide" axis="1 0 0" range="0 1.2"/>
      <site name="x_carriage" size="0.01" rgba="1 0.2 0.2 1"/>
      <!-- Origa carriage with piston and yoke, 1.5 kg (assumed) -->
      <geom name="x_carriage" class="carriage" type="box" size="0.1 0.045 0.035" mass="1.5"/>
      <!-- mounting plate, aluminium 240 x 480 x 10 mm: 2700 kg/m^3 x 1.15e-3 m^3 = 3.1 kg -->
      <geom name="x_plate" type="box" pos="0 0.14 -0.045" size="0.12 0.24 0.005" mass="3.1"/>
      <!-- Y cylinder, 300 mm stroke, with its guide: 3.0 kg (assumed) -->
      <geom name="y_barrel" class="barrel" type="box" pos="0 0.14 -0.07" size="0.025 0.23 0.02" mass="3.0"/>
      <!-- inspection equipment (the seed's "necessary technological equipment"):
           the remainder 46 - 14.8 = 31.2 kg of the seed's moving mass -->
      <geom name="equipment" type="box" pos="0 0.28 0.08" size="0.12 0.09 0.12" mass="31.2"
        rgba="0.9 0.7 0.1 1"/>

      <body name="y_carriage" pos="0 0 -0.115">
        <joint name="y" type="slide" axis="0 1 0" range="0 0.3"/>
        <!-- Y carriage and adapter plate, 1.0 kg (assumed) -->
        <geom name="y_carriage" class="carriage" type="box" size="0.05 0.05 0.025" mass="1.0"/>
        <!-- Z guided cylinder, 25 mm bore, 200 mm stroke: housing 2.5 kg (assumed) -->
        <geom name="z_barrel" class="barrel" type="box" pos="0 0 -0.15" size="0.035 0.03 0.125" mass="2.5"/>

        <body name="z_slide" pos="0 0 -0.3">
          <!-- axis points DOWN: z = 0 is the top (retracted) end stop, z = 0.2 the bottom;
               gravity pulls towards +z, so the cylinder holds the Z load with ctrl = -m_Z g -->
          <joint name="z" type="slide" axis="0 0 -1" range="0 0.2"/>
          <!-- piston rod and two guide rods (0.7 kg) and the yoke (0.5 kg), assumed -->
          <geom name="z_rod_0" type="cylinder" fromto="0.018 0 0 0.018 0 0.24" size="0.006" mass="0.35"/>
          <geom name="z_rod_1" type="cylinder" fromto="-0.018 0 0 -0.018 0 0.24" size="0.006" mass="0.35"/>
          <geom name="z_yoke" class="carriage" type="box" pos="0 0 -0.01" size="0.04 0.035 0.01" mass="0.5"/>
          <!-- rack-and-pinion rotary actuator housing, 1.3 kg (assumed, DRRD-class) -->
          <geom name="rot_housing" class="barrel" type="box" pos="0 0 -0.04" size="0.04 0.035 0.02" mass="1.3"/>

          <body name="rot" pos="0 0 -0.065">
            <joint name="rot" type="hinge" axis="0 0 1" range="-1.5708 1.5708"/>
            <!-- output flange, 0.3 kg, and parallel gripper housing, 0.8 kg (assumed) -->
            <geom name="rot_flange" type="cylinder" size="0.03 0.005" mass="0.3"/>
            <geom name="gripper" class="carriage" type="box" pos="0 0 -0.025" size="0.03 0.045 0.02" mass="0.8"/>
            <!-- gripper centre: between the jaws, at the middle of their height -->
            <site name="tool" pos="0 0 -0.075" size="0.006" rgba="1 0.2 0.2 1"/>
            <!-- jaws: inner faces at +-(0.012 + grip); grip in [0, 0.01] m,
                 so the gap is 24 mm closed and 44 mm open -->
            <body name="finger_left" pos="0 0 -0.045">
              <!-- armature: the gripper piston and wedge, 0.2 kg reflected to the jaw (assumed) -->
              <joint name="grip" type="slide" axis="0 1 0" range="0 0.01" armature="0.2"/>
              <geom name="finger_left" class="finger" pos="0 0.016 -0.03" size="0.012 0.004 0.03" mass="0.05"/>
            </body>
            <body name="finger_right" pos="0 0 -0.045">
              <joint name="grip_mirror" type="slide" axis="0 -1 0" range="0 0.01"/>
              <geom name="finger_right" class="finger" pos="0 -0.016 -0.03" size="0.012 0.004 0.03" mass="0.05"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <equality>
    <!-- the gripper's wedge drives both jaws: grip_mirror = grip -->
    <joint name="grip_mirror" joint1="grip_mirror" joint2="grip" polycoef="0 1 0 0 0" solref="0.004 1"/>
  </equality>

  <actuator>
    <!-- gear 1 on the slides: actuator_length = piston position, ctrl = piston force (N) -->
    <motor name="x" joint="x"/>
    <motor name="y" joint="y"/>
    <motor name="z" joint="z"/>
    <!-- gear = pinion pitch radius 0.01 m: actuator_length = rack displacement 0.01 rot -->
    <motor name="rot" joint="rot" gear="0.01"/>
    <!-- 1:1 wedge: piston travel = travel of each jaw -->
    <motor name="grip" joint="grip"/>
  </actuator>

  <sensor>
    <jointpos name="x" joint="x"/>
    <jointpos name="y" joint="y"/>
    <jointpos name="z" joint="z"/>
    <jointpos name="rot" joint="rot"/>
    <jointpos name="grip" joint="grip"/>
  </sensor>

  <keyframe>
    <!-- x, y, z, rot, grip, grip_mirror: x at 0.1 m, Y and Z retracted, rotary centred, gripper open.
         In scene.xml MuJoCo pads this key with the brick's initial pose (its 7 freejoint values). -->
    <key name="home" qpos="0.1 0 0 0 0.01 0.01" ctrl="0 0 0 0 0"/>
  </keyframe>
</mujoco>
