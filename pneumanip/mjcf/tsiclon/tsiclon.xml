<!-- Tsiclon-style angle manipulator (seed, section 2): an arm of length L
     turning about a VERTICAL axis (gravity gives no torque), a gripper holding
     an object at its end, turned by two double-acting pneumatic cylinders
     through a gear with lever l.

     Model choice: the two cylinders drive one rack on a pinion of pitch radius
     l = 0.03 m. They are one motor on the hinge with gear = l, so
       actuator_length = l * phi   (rack = piston displacement from mid-stroke, m)
       ctrl            = F         (summed piston force of both cylinders, N)
       hinge torque    = l * F.
     The cylinders and the rack are static, visual-only geoms; the moving mass
     of the two pistons, rods and the rack (m_rack = 0.6 kg, assumed) enters as
     the hinge's armature m_rack l^2 = 5.4e-4 kg m^2, exact for a rigid rack
     (kinetic energy 1/2 m_rack (l phi')^2) and counted nowhere else.
     Stroke l pi = 94.2 mm gives phi in [-pi/2, pi/2]: the hinge range.
     Every number and its source: README.md in this folder. -->
<mujoco model="tsiclon">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001"/>

  <default>
    <default class="tsiclon">
      <!-- end stops: rubber bumpers, assumed 4 ms time constant (2 x the step is the stiffest stable), where no drive
           acts (the pneumatic layer makes a driven joint's range a rigid, inelastic stop);
           frictionloss 0: the pneumatic layer writes it every step -->
      <!-- solimpfriction near 1: hard stiction (a drive held just below breakaway creeps
           microns, like real seals pre-sliding; the default 0.9 creeps ten times as far) -->
      <joint solreflimit="0.004 1" solimpfriction="0.99 0.999 0.001" damping="0" frictionloss="0"/>
      <geom contype="0" conaffinity="0"/>
      <default class="structure">
        <geom rgba="0.35 0.35 0.4 1"/>
      </default>
      <default class="aluminium">
        <geom rgba="0.75 0.76 0.78 1"/>
      </default>
      <default class="cylinder">
        <geom type="cylinder" rgba="0.55 0.6 0.7 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <!-- base and column: fixed, visual only (their mass does not move) -->
    <geom name="base" class="structure" type="box" pos="0 0 0.02" size="0.2 0.2 0.02"/>
    <geom name="column" class="structure" type="cylinder" pos="0 0 0.41" size="0.06 0.37"/>
    <!-- rack-and-pinion drive head on top of the column: the rack runs along y,
         tangent to the pinion on its -x side; one 32 mm cylinder at each end -->
    <geom name="drive_housing" class="structure" type="box" pos="-0.03 0 0.8" size="0.05 0.16 0.03"/>
    <geom name="rack" class="aluminium" type="box" pos="-0.03 0 0.85" size="0.006 0.1 0.008"/>
    <geom name="cylinder_a" class="cylinder" fromto="-0.03 0.1 0.85 -0.03 0.3 0.85" size="0.022"/>
    <geom name="cylinder_b" class="cylinder" fromto="-0.03 -0.1 0.85 -0.03 -0.3 0.85" size="0.022"/>

    <body name="arm" pos="0 0 0.85" childclass="tsiclon">
      <!-- phi > 0 turns the arm counter-clockwise seen from above (right-hand rule about +z) -->
      <joint name="arm" type="hinge" axis="0 0 1" range="-1.5708 1.5708" armature="5.4e-4"/>
      <!-- hub: pinion, shaft and tube clamp, steel, 0.7 kg (assumed) -->
      <geom name="hub" class="structure" type="cylinder" size="0.05 0.04" mass="0.7"/>
      <!-- link: aluminium tube 50 x 4 mm, 0.5 m: 2700 kg/m^3 x 5.78e-4 m^2 x 0.5 m = 0.78 kg, taken 0.8 kg
           (MuJoCo gives it the inertia of a solid cylinder: the hollow-tube error is < 0.1 % of the total) -->
      <geom name="link" class="aluminium" type="cylinder" fromto="0.05 0 0 0.55 0 0" size="0.025" mass="0.8"/>
      <body name="gripper" pos="0.6 0 0">
        <!-- gripper: housing 0.9 kg + two jaws 0.05 kg = 1.0 kg (assumed, a 1-kg-class parallel gripper),
             every part centred on x = L so that the gripper's mass sits at L -->
        <geom name="gripper" class="aluminium" type="box" pos="0 0 0.055" size="0.04 0.035 0.025" mass="0.9"/>
        <geom name="jaw_left" class="structure" type="box" pos="0 0.031 0.005" size="0.02 0.006 0.025" mass="0.05"/>
        <geom name="jaw_right" class="structure" type="box" pos="0 -0.031 0.005" size="0.02 0.006 0.025" mass="0.05"/>
        <site name="gripper" pos="0 0 0" size="0.008" rgba="1 0.2 0.2 1"/>
        <!-- the object held: its own body so that the payload can be changed
             (model.body_mass / body_inertia of "payload", or MjSpec); 2.0 kg steel block
             80 x 50 x 64 mm (7850 kg/m^3 x 2.56e-4 m^3 = 2.0 kg) -->
        <body name="payload">
          <geom name="payload" type="box" size="0.04 0.025 0.032" mass="2.0" rgba="0.85 0.55 0.2 1"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- the two cylinders: ctrl = summed piston force F (N), torque l F, actuator_length = l phi -->
    <motor name="arm" joint="arm" gear="0.03"/>
  </actuator>

  <sensor>
    <jointpos name="arm" joint="arm"/>
    <jointvel name="arm_vel" joint="arm"/>
  </sensor>

  <keyframe>
    <key name="home" qpos="0" ctrl="0"/>
  </keyframe>
</mujoco>
