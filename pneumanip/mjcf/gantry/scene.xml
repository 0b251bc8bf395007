<!-- The gantry on a construction site: frame (two posts, a top beam, feet),
     a wall panel under inspection along the X travel, a trestle table and a
     0.5 kg brick to pick. Contacts only between jaws and brick and between
     brick and table/floor (see the contype/conaffinity note below). -->
<mujoco model="gantry scene">
  <include file="gantry.xml"/>

  <statistic center="0.6 0.2 0.8" extent="2.0"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="120" elevation="-20"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512" height="3072"/>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
      rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5" reflectance="0.2"/>
  </asset>

  <default>
    <!-- contype bits: 1 = supports the brick (floor, table), 2 = grasps it (jaws, in gantry.xml);
         the brick has contype 0 and conaffinity 3, so it touches both and they touch nothing else -->
    <default class="frame">
      <geom type="box" contype="0" conaffinity="0" rgba="0.35 0.35 0.4 1"/>
    </default>
    <default class="support">
      <geom contype="1" conaffinity="0" condim="3" friction="1 0.005 0.0001"/>
    </default>
  </default>

  <worldbody>
    <light pos="0.6 -1 3" dir="0 0.3 -1" directional="true"/>
    <geom name="floor" class="support" size="0 0 0.05" type="plane" material="groundplane"/>

    <!-- gantry frame: posts beyond both ends of the X cylinder, top beam carrying it, feet -->
    <geom name="post_0" class="frame" pos="-0.3 0 0.74" size="0.04 0.04 0.74"/>
    <geom name="post_1" class="frame" pos="1.5 0 0.74" size="0.04 0.04 0.74"/>
    <geom name="beam" class="frame" pos="0.6 0 1.45" size="0.94 0.04 0.03"/>
    <geom name="foot_0" class="frame" pos="-0.3 0 0.02" size="0.05 0.4 0.02"/>
    <geom name="foot_1" class="frame" pos="1.5 0 0.02" size="0.05 0.4 0.02"/>

    <!-- wall panel under inspection, along the X travel (precast panel, 40 mm shown) -->
    <geom name="wall" class="frame" pos="0.6 0.62 0.7" size="0.8 0.02 0.7" rgba="0.7 0.68 0.62 1"/>

    <!-- trestle table: top at 0.51 m, 5 mm below the jaw tips at the Z bottom stop; it spans
         x 0.2 .. 1.0 under the Y axis' far stop (y = 0.3), where the point-to-point Y axis can be -->
    <geom name="table" class="support" type="box" pos="0.6 0.3 0.255" size="0.4 0.1 0.255"
      rgba="0.5 0.45 0.35 1"/>

    <!-- brick 40 x 120 x 60 mm, 0.5 kg (1740 kg/m^3), resting on the table under x = 0.8, y = 0.3,
         its long side along y: the jaws (gap 24 mm closed, 44 mm open) take its 40 mm side with the
         rotary at either stop, rot = -pi/2 or +pi/2 -->
    <body name="brick" pos="0.8 0.3 0.54">
      <freejoint name="brick"/>
      <geom name="brick" type="box" size="0.02 0.06 0.03" mass="0.5" contype="0" conaffinity="3"
        condim="4" friction="1 0.005 0.0001" rgba="0.7 0.3 0.2 1"/>
    </body>
  </worldbody>
</mujoco>
