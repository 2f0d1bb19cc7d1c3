<!--
  Intervention: the seed paper's intervention task (section V-A). The UR5-class arm clears white
  cubes from a table into a tray; a person can stop it, guide a held cube over the black square on
  the robot's left (+y) and have it dropped there.

  World frame: robot base at the origin, z up, x away from the robot, +y the robot's left, table
  top at z = 0, metres. The arm and gripper are ur5_gripper.xml's. The scene's geometry facts
  (table top, tray box, square, cube size) are read from this model by
  watchdemo/envs/intervention.py, so they live here only.

  Collision groups (contype / conaffinity bits): tray 1, table 2, arm 4, cubes 8. The table and
  the tray collide with the arm and the cubes, the cubes with each other; the arm never touches a
  cube (the grasp is a weld), so every arm contact is one with the table or the tray.
-->
<mujoco model="intervention">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="implicitfast" cone="pyramidal"/>
  <size memory="4M"/>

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
    <material name="tray" rgba="0.3 0.45 0.7 1"/>
    <material name="cube" rgba="0.96 0.96 0.96 1"/>
    <material name="square" rgba="0.02 0.02 0.02 1"/>
  </asset>

  <default>
    <default class="tray">
      <geom type="box" material="tray" contype="1" conaffinity="12" friction="1 0.005 0.0001"/>
    </default>
    <default class="cube">
      <geom type="box" size="0.02 0.02 0.02" mass="0.05" material="cube" contype="8" conaffinity="8"
            friction="1 0.005 0.0001"/>
    </default>
  </default>

  <worldbody>
    <light name="sun" pos="0.3 -0.6 2.0" dir="0 0.3 -1" directional="true" diffuse="0.6 0.6 0.6"/>
    <geom name="table" type="box" pos="0.3 0 -0.02" size="0.7 0.7 0.02" material="table"
          contype="2" conaffinity="12"/>
    <body name="lookat" pos="0.45 0 0.05"/>
    <camera name="scene" pos="-0.45 -0.95 0.95" mode="targetbody" target="lookat" fovy="45"/>
    <camera name="top" pos="0.45 0 1.4" xyaxes="0 -1 0 1 0 0" fovy="45"/>

    <!-- the target square on the robot's left: visual only, a thin box on the table top -->
    <geom name="square" type="box" pos="0.45 0.35 0.0005" size="0.05 0.05 0.0005" material="square"
          contype="0" conaffinity="0"/>

    <!-- the tray, in front and to the right: a floor and four low walls, 0.2 m square outside -->
    <body name="tray" pos="0.45 -0.30 0">
      <geom class="tray" name="tray_floor" pos="0 0 0.005" size="0.1 0.1 0.005"/>
      <geom class="tray" name="tray_wall_front" pos="0.095 0 0.025" size="0.005 0.1 0.025"/>
      <geom class="tray" name="tray_wall_back" pos="-0.095 0 0.025" size="0.005 0.1 0.025"/>
      <geom class="tray" name="tray_wall_left" pos="0 0.095 0.025" size="0.09 0.005 0.025"/>
      <geom class="tray" name="tray_wall_right" pos="0 -0.095 0.025" size="0.09 0.005 0.025"/>
    </body>
  </worldbody>

  <include file="ur5_gripper.xml"/>

  <!-- the cubes: reset places them in the work area -->
  <worldbody>
    <body name="cube0" pos="0.40 -0.05 0.02"><freejoint name="cube0"/><geom class="cube" name="cube0"/></body>
    <body name="cube1" pos="0.40 0.10 0.02"><freejoint name="cube1"/><geom class="cube" name="cube1"/></body>
    <body name="cube2" pos="0.52 -0.05 0.02"><freejoint name="cube2"/><geom class="cube" name="cube2"/></body>
    <body name="cube3" pos="0.52 0.10 0.02"><freejoint name="cube3"/><geom class="cube" name="cube3"/></body>
  </worldbody>

  <equality>
    <!-- each holds its cube centred on the tool point while the gripper has it; off until a grasp -->
    <weld name="grasp0" body1="gripper" body2="cube0" relpose="0 0 0.1 1 0 0 0" solref="0.01 1" active="false"/>
    <weld name="grasp1" body1="gripper" body2="cube1" relpose="0 0 0.1 1 0 0 0" solref="0.01 1" active="false"/>
    <weld name="grasp2" body1="gripper" body2="cube2" relpose="0 0 0.1 1 0 0 0" solref="0.01 1" active="false"/>
    <weld name="grasp3" body1="gripper" body2="cube3" relpose="0 0 0.1 1 0 0 0" solref="0.01 1" active="false"/>
  </equality>
</mujoco>
