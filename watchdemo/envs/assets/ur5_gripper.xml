<!--
  A UR5-class arm with a two-finger gripper, included by the scenes that use it (shelf_place.xml,
  intervention.xml) with <include file="ur5_gripper.xml"/> at the top level, between the scene's
  worldbody sections, so the arm's bodies come where the scene wants them in the body order.

  Base at the world origin, turned half a turn about z so that its frame is the DH base frame.
  Arm link offsets and joint ranges are the UR5's public kinematic parameters (DH: d1 = 0.089159,
  a2 = -0.425, a3 = -0.39225, d4 = 0.10915, d5 = 0.09465, d6 = 0.0823), laid out as in the UR5's
  public URDF; masses are the URDF's.

  Names the scenes and envs rely on: bodies base ... gripper, finger_left, finger_right; joints
  shoulder_pan, shoulder_lift, elbow, wrist_1, wrist_2, wrist_3, finger_left, finger_right (the
  actuators in that order, position servos); the site "tool" (the point between the fingertips
  where a held cube's centre is). Arm geoms have contype 4 and conaffinity 0: they touch whatever
  the scene gives conaffinity bit 4, and never each other or a held cube.
-->
<mujoco>
  <default>
    <default class="arm">
      <geom contype="4" conaffinity="0" material="arm"/>
      <joint armature="0.1" damping="1"/>
    </default>
  </default>

  <asset>
    <material name="arm" rgba="0.62 0.7 0.78 1"/>
    <material name="joint" rgba="0.2 0.25 0.32 1"/>
    <material name="gripper" rgba="0.25 0.25 0.25 1"/>
  </asset>

  <worldbody>
    <body name="base" childclass="arm" quat="0 0 0 1">
      <geom name="base" type="cylinder" pos="0 0 0.04" size="0.075 0.04" material="joint" contype="0"/>
      <body name="shoulder_link" pos="0 0 0.089159" gravcomp="1">
        <joint name="shoulder_pan" axis="0 0 1" range="-6.2832 6.2832"/>
        <geom type="cylinder" size="0.06 0.06" mass="3.7" material="joint"/>
        <body name="upper_arm_link" pos="0 0.13585 0" quat="0.70710678 0 0.70710678 0" gravcomp="1">
          <joint name="shoulder_lift" axis="0 1 0" range="-6.2832 6.2832"/>
          <geom type="cylinder" fromto="0 -0.07 0 0 0.07 0" size="0.06" material="joint" mass="0.5"/>
          <geom type="capsule" fromto="0 0 0.06 0 0 0.38" size="0.05" mass="7.9"/>
          <body name="forearm_link" pos="0 -0.1197 0.425" gravcomp="1">
            <joint name="elbow" axis="0 1 0" range="-3.1416 3.1416"/>
            <geom type="cylinder" fromto="0 -0.06 0 0 0.07 0" size="0.05" material="joint" mass="0.3"/>
            <geom type="capsule" fromto="0 0 0.05 0 0 0.35" size="0.038" mass="1.975"/>
            <body name="wrist_1_link" pos="0 0 0.39225" quat="0.70710678 0 0.70710678 0" gravcomp="1">
              <joint name="wrist_1" axis="0 1 0" range="-6.2832 6.2832"/>
              <geom type="cylinder" fromto="0 -0.03 0 0 0.06 0" size="0.04" material="joint" mass="1.219"/>
              <body name="wrist_2_link" pos="0 0.093 0" gravcomp="1">
                <joint name="wrist_2" axis="0 0 1" range="-6.2832 6.2832"/>
                <geom type="cylinder" fromto="0 0 -0.04 0 0 0.05" size="0.04" material="joint" mass="1.219"/>
                <body name="wrist_3_link" pos="0 0 0.09465" gravcomp="1">
                  <joint name="wrist_3" axis="0 1 0" range="-6.2832 6.2832"/>
                  <geom type="cylinder" fromto="0 -0.03 0 0 0.07 0" size="0.0375" material="joint" mass="0.1879"/>
                  <!-- the gripper: its z axis is the tool axis; the tool point is the held cube's centre -->
                  <body name="gripper" pos="0 0.0823 0" quat="0.70710678 -0.70710678 0 0" gravcomp="1">
                    <geom name="neck" type="cylinder" fromto="0 0 -0.012 0 0 0.03" size="0.015"
                          material="gripper" mass="0.1"/>
                    <geom name="palm" type="box" pos="0 0 0.0525" size="0.015 0.035 0.0225"
                          material="gripper" mass="0.2"/>
                    <site name="tool" pos="0 0 0.1" size="0.005" rgba="1 0 0 1"/>
                    <body name="finger_left" pos="0 0.025 0.095" gravcomp="1">
                      <joint name="finger_left" type="slide" axis="0 1 0" range="0 0.015" armature="0.01"/>
                      <geom name="finger_left" type="box" size="0.012 0.005 0.02" material="gripper" mass="0.02"/>
                    </body>
                    <body name="finger_right" pos="0 -0.025 0.095" gravcomp="1">
                      <joint name="finger_right" type="slide" axis="0 -1 0" range="0 0.015" armature="0.01"/>
                      <geom name="finger_right" type="box" size="0.012 0.005 0.02" material="gripper" mass="0.02"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="shoulder_pan" joint="shoulder_pan" kp="12000" kv="400"/>
    <position name="shoulder_lift" joint="shoulder_lift" kp="12000" kv="400"/>
    <position name="elbow" joint="elbow" kp="6000" kv="200"/>
    <position name="wrist_1" joint="wrist_1" kp="1200" kv="40"/>
    <position name="wrist_2" joint="wrist_2" kp="1200" kv="40"/>
    <position name="wrist_3" joint="wrist_3" kp="1200" kv="40"/>
    <position name="finger_left" joint="finger_left" kp="50" kv="2"/>
    <position name="finger_right" joint="finger_right" kp="50" kv="2"/>
  </actuator>
</mujoco>
