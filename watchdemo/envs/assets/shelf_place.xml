<!--
  ShelfPlace: a UR5-class arm with a two-finger gripper holding a cube, a table and a bookcase.

  World frame: robot base at the origin, z up, x towards the shelf, table top at z = 0, metres.
  The arm and gripper are ur5_gripper.xml's, included between the two worldbody sections so the
  bodies keep their order (shelf, arm, cube). Shelf dimensions must match
  watchdemo/envs/goals.py (a test checks that they do).

  Collision groups (contype / conaffinity bits): shelf 1, table 2, arm 4, cube 8. The shelf
  collides with the arm and the cube, the table with the cube; nothing else collides, so the arm
  never fights the cube it holds or itself, and every arm contact is an arm-shelf contact.
-->
<mujoco model="shelf_place">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="implicitfast" cone="pyramidal"/>
  <size memory="2M"/>

  <visual>
    <global offwidth="960" offheight="720"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5"/>
    <quality shadowsize="2048"/>
  </visual>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.68 0.85" rgb2="0.95 0.95 0.97"
             width="256" height="256"/>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256"
             rgb1="0.82 0.82 0.8" rgb2="0.74 0.74 0.72"/>
    <material name="table" texture="grid" texrepeat="6 6"/>
    <material name="wood" rgba="0.72 0.55 0.36 1"/>
  </asset>

  <default>
    <default class="shelf">
      <geom type="box" material="wood" contype="1" conaffinity="12" friction="1 0.005 0.0001"/>
    </default>
  </default>

  <worldbody>
    <light name="sun" pos="0.3 -0.6 2.0" dir="0 0.3 -1" directional="true" diffuse="0.6 0.6 0.6"/>
    <geom name="table" type="box" pos="0.3 0 -0.02" size="0.7 0.7 0.02" material="table"
          contype="2" conaffinity="8"/>
    <body name="lookat" pos="0.33 0 0.22"/>
    <camera name="scene" pos="-0.55 -1.05 0.95" mode="targetbody" target="lookat" fovy="45"/>
    <camera name="left" pos="0.05 1.25 0.85" mode="targetbody" target="lookat" fovy="45"/>

    <!-- the start area: a marked square on the table below where the held cube begins -->
    <geom name="start_area" type="box" pos="0.25 0.25 0.0005" size="0.04 0.04 0.0005"
          rgba="0.95 0.75 0.2 1" contype="0" conaffinity="0"/>
    <!-- moved to each episode's goal; visual only -->
    <site name="goal" pos="0.47 0 0.17" type="box" size="0.021 0.021 0.021" rgba="0.1 0.85 0.2 0.35"/>

    <!-- the bookcase: front face x = 0.40, back x = 0.62, y in [-0.25, 0.25] -->
    <body name="shelf">
      <geom class="shelf" name="plinth" pos="0.51 0 0.065" size="0.11 0.23 0.065"/>
      <geom class="shelf" name="board_lower" pos="0.51 0 0.14" size="0.11 0.23 0.01"/>
      <geom class="shelf" name="board_upper" pos="0.51 0 0.39" size="0.11 0.23 0.01"/>
      <geom class="shelf" name="top" pos="0.51 0 0.63" size="0.11 0.25 0.01"/>
      <geom class="shelf" name="wall_right" pos="0.51 -0.24 0.31" size="0.11 0.01 0.31"/>
      <geom class="shelf" name="wall_left" pos="0.51 0.24 0.31" size="0.11 0.01 0.31"/>
      <geom class="shelf" name="back" pos="0.61 0 0.385" size="0.01 0.23 0.235"/>
      <geom class="shelf" name="divider_lower_right" pos="0.565 -0.075 0.265" size="0.035 0.008 0.115"/>
      <geom class="shelf" name="divider_lower_left" pos="0.565 0.075 0.265" size="0.035 0.008 0.115"/>
      <geom class="shelf" name="divider_upper_right" pos="0.565 -0.075 0.51" size="0.035 0.008 0.11"/>
      <geom class="shelf" name="divider_upper_left" pos="0.565 0.075 0.51" size="0.035 0.008 0.11"/>
    </body>
  </worldbody>

  <include file="ur5_gripper.xml"/>

  <!-- after the arm's, so the compiled model is the one the arm was written out in, to the last id -->
  <asset>
    <material name="cube" rgba="0.15 0.35 0.85 1"/>
  </asset>

  <worldbody>
    <body name="cube" pos="0.25 0.25 0.08">
      <freejoint name="cube"/>
      <geom name="cube" type="box" size="0.02 0.02 0.02" mass="0.05" material="cube"
            contype="8" conaffinity="0" friction="1 0.005 0.0001"/>
    </body>
  </worldbody>

  <equality>
    <!-- holds the cube centred on the tool point until released -->
    <weld name="grasp" body1="gripper" body2="cube" relpose="0 0 0.1 1 0 0 0" solref="0.01 1"/>
  </equality>
</mujoco>
