<!--
  The person a greeter robot greets: a child of 1.25 m seated on a child's chair, built from
  primitive geoms.

  Frames: x forward (the way the child faces), y to the child's left, z up; the origin is on the
  floor under the seat. Names are local; sim.tasks.greeting.scene attaches this file at the frame
  participant_seat of sim/assets/greeting/scene.xml with the prefix "participant_" (so "head"
  becomes "participant_head").

  Appearance is set in code (sim.tasks.greeting.scene.apply_appearance): the materials "skin",
  "hair" and "shirt" are recoloured, and every length is scaled by height / 1.25 m, the chair
  included.

  Only the neck and the arms move. Each moving body is gravity compensated, so the position servos
  hold a pose exactly; the pelvis, legs and torso are welded to the chair.

  Joint signs (all hinges):
    neck_yaw > 0 turns the head to the child's left; neck_pitch > 0 tilts it down.
    *_shoulder_pitch > 0 raises the arm forward; *_shoulder_roll > 0 raises it sideways
    (abduction); *_shoulder_yaw > 0 turns the upper arm inward (internal rotation);
    *_elbow > 0 bends the elbow.
-->
<mujoco model="participant">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.002" integrator="implicitfast"/>

  <default>
    <default class="participant">
      <joint armature="0.01" damping="0.5"/>
      <position kp="60" dampratio="1" forcerange="-25 25" inheritrange="1"/>
      <default class="visual">
        <!-- Curved, overlapping skin and cloth shadow themselves into speckles: they cast none. -->
        <geom contype="0" conaffinity="0" group="2" density="0" material="skin" castshadow="false"/>
      </default>
      <default class="collision">
        <geom group="3" density="1000"/>
      </default>
      <default class="neck">
        <position kp="30" forcerange="-10 10"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="skin" rgba="0.87 0.68 0.55 1" specular="0.15" shininess="0.3"/>
    <material name="hair" rgba="0.3 0.18 0.09 1" specular="0.1" shininess="0.1"/>
    <material name="shirt" rgba="0.85 0.25 0.22 1" specular="0.05" shininess="0.1"/>
    <material name="trousers" rgba="0.2 0.27 0.45 1" specular="0.05" shininess="0.1"/>
    <material name="shoes" rgba="0.15 0.15 0.17 1" specular="0.3" shininess="0.3"/>
    <material name="lips" rgba="0.72 0.36 0.36 1" specular="0.2" shininess="0.3"/>
    <material name="eye_white" rgba="0.97 0.97 0.96 1" specular="0.5" shininess="0.8"/>
    <material name="iris" rgba="0.16 0.1 0.06 1" specular="0.8" shininess="0.9"/>
    <material name="chair" rgba="0.62 0.45 0.28 1" specular="0.1" shininess="0.2"/>
  </asset>

  <worldbody>
    <geom name="chair_seat" class="visual" type="box" size="0.17 0.19 0.015" pos="-0.03 0 0.315"
      material="chair" castshadow="true"/>
    <geom name="chair_back" class="visual" type="box" size="0.015 0.19 0.13" pos="-0.2 0 0.6"
      material="chair" castshadow="true"/>
    <geom class="visual" type="cylinder" size="0.014 0.15" pos="0.12 0.17 0.15" material="chair" castshadow="true"/>
    <geom class="visual" type="cylinder" size="0.014 0.15" pos="0.12 -0.17 0.15" material="chair" castshadow="true"/>
    <geom class="visual" type="cylinder" size="0.014 0.3" pos="-0.19 0.17 0.3" material="chair" castshadow="true"/>
    <geom class="visual" type="cylinder" size="0.014 0.3" pos="-0.19 -0.17 0.3" material="chair" castshadow="true"/>

    <body name="pelvis" childclass="participant" pos="0 0 0.4">
      <geom class="visual" type="ellipsoid" size="0.09 0.13 0.07" pos="-0.01 0 0" material="trousers"/>
      <geom class="visual" type="capsule" fromto="0 0.07 0 0.33 0.07 0" size="0.058" material="trousers"/>
      <geom class="visual" type="capsule" fromto="0 -0.07 0 0.33 -0.07 0" size="0.058" material="trousers"/>
      <geom class="visual" type="capsule" fromto="0.34 0.075 -0.02 0.36 0.075 -0.3" size="0.043"
        material="trousers"/>
      <geom class="visual" type="capsule" fromto="0.34 -0.075 -0.02 0.36 -0.075 -0.3" size="0.043"
        material="trousers"/>
      <geom class="visual" type="ellipsoid" size="0.09 0.045 0.035" pos="0.4 0.075 -0.355" material="shoes"/>
      <geom class="visual" type="ellipsoid" size="0.09 0.045 0.035" pos="0.4 -0.075 -0.355" material="shoes"/>
      <geom name="torso" class="visual" type="ellipsoid" size="0.08 0.125 0.14" pos="-0.01 0 0.22"
        material="shirt"/>
      <geom name="belly" class="visual" type="ellipsoid" size="0.078 0.115 0.12" pos="-0.005 0 0.1"
        material="shirt"/>
      <geom class="visual" type="capsule" fromto="-0.01 -0.14 0.33 -0.01 0.14 0.33" size="0.045"
        material="shirt"/>
      <geom class="visual" type="cylinder" size="0.034 0.04" pos="0 0 0.39"/>
      <geom class="collision" type="box" size="0.08 0.13 0.19" pos="-0.01 0 0.19"/>

      <body name="neck" pos="0 0 0.38" gravcomp="1">
        <inertial pos="0 0 0.02" mass="0.3" diaginertia="4e-4 4e-4 3e-4"/>
        <joint name="neck_yaw" axis="0 0 1" range="-1.3 1.3"/>
        <body name="head" pos="0 0 0.04" gravcomp="1">
          <joint name="neck_pitch" axis="0 1 0" range="-0.6 0.7"/>
          <geom name="skull" class="visual" type="ellipsoid" size="0.08 0.078 0.1" pos="-0.01 0 0.095"/>
          <geom name="face" class="visual" type="ellipsoid" size="0.065 0.07 0.088" pos="0.025 0 0.08"/>
          <geom name="hair" class="visual" type="ellipsoid" size="0.094 0.084 0.075" pos="-0.012 0 0.125"
            material="hair"/>
          <geom name="hair_back" class="visual" type="ellipsoid" size="0.07 0.08 0.07" pos="-0.04 0 0.08"
            material="hair"/>
          <geom name="left_eye" class="visual" type="sphere" size="0.016" pos="0.071 0.031 0.095"
            material="eye_white"/>
          <geom name="right_eye" class="visual" type="sphere" size="0.016" pos="0.071 -0.031 0.095"
            material="eye_white"/>
          <geom name="left_iris" class="visual" type="sphere" size="0.009" pos="0.08 0.031 0.095"
            material="iris"/>
          <geom name="right_iris" class="visual" type="sphere" size="0.009" pos="0.08 -0.031 0.095"
            material="iris"/>
          <geom name="left_eyebrow" class="visual" type="capsule" fromto="0.077 0.018 0.121 0.071 0.046 0.119"
            size="0.004" material="hair"/>
          <geom name="right_eyebrow" class="visual" type="capsule" fromto="0.077 -0.018 0.121 0.071 -0.046 0.119"
            size="0.004" material="hair"/>
          <geom name="nose" class="visual" type="ellipsoid" size="0.012 0.01 0.014" pos="0.087 0 0.07"/>
          <geom name="mouth" class="visual" type="ellipsoid" size="0.006 0.022 0.006" pos="0.083 0 0.04"
            material="lips"/>
          <geom name="left_ear" class="visual" type="ellipsoid" size="0.015 0.01 0.025" pos="0 0.078 0.085"/>
          <geom name="right_ear" class="visual" type="ellipsoid" size="0.015 0.01 0.025" pos="0 -0.078 0.085"/>
          <geom class="collision" type="sphere" size="0.095" pos="0.005 0 0.09"/>
        </body>
      </body>

      <body name="left_upper_arm" pos="0 0.17 0.335" gravcomp="1">
        <joint name="left_shoulder_pitch" axis="0 -1 0" range="-1 3"/>
        <joint name="left_shoulder_roll" axis="1 0 0" range="-0.3 2.6"/>
        <joint name="left_shoulder_yaw" axis="0 0 -1" range="-1.6 1.6"/>
        <geom class="visual" type="capsule" fromto="0 0 0 0 0 -0.09" size="0.04" material="shirt"/>
        <geom class="visual" type="capsule" fromto="0 0 -0.08 0 0 -0.2" size="0.029"/>
        <geom class="collision" type="capsule" fromto="0 0 -0.05 0 0 -0.19" size="0.035"/>
        <body name="left_forearm" pos="0 0 -0.21" gravcomp="1">
          <joint name="left_elbow" axis="0 -1 0" range="0 2.4"/>
          <geom class="visual" type="capsule" fromto="0 0 0 0 0 -0.16" size="0.026"/>
          <geom class="collision" type="capsule" fromto="0 0 -0.02 0 0 -0.15" size="0.028"/>
          <body name="left_hand" pos="0 0 -0.175" gravcomp="1">
            <joint name="left_wrist" axis="0 -1 0" range="-1 1"/>
            <geom name="left_palm" class="visual" type="ellipsoid" size="0.035 0.014 0.045" pos="0 0 -0.04"/>
            <geom name="left_fingers" class="visual" type="ellipsoid" size="0.03 0.011 0.035" pos="0 0 -0.085"/>
            <geom name="left_thumb" class="visual" type="capsule" fromto="0.025 -0.004 -0.02 0.04 -0.008 -0.06"
              size="0.009"/>
            <geom class="collision" type="box" size="0.035 0.014 0.06" pos="0 0 -0.06"/>
          </body>
        </body>
      </body>

      <body name="right_upper_arm" pos="0 -0.17 0.335" gravcomp="1">
        <joint name="right_shoulder_pitch" axis="0 -1 0" range="-1 3"/>
        <joint name="right_shoulder_roll" axis="-1 0 0" range="-0.3 2.6"/>
        <joint name="right_shoulder_yaw" axis="0 0 1" range="-1.6 1.6"/>
        <geom class="visual" type="capsule" fromto="0 0 0 0 0 -0.09" size="0.04" material="shirt"/>
        <geom class="visual" type="capsule" fromto="0 0 -0.08 0 0 -0.2" size="0.029"/>
        <geom class="collision" type="capsule" fromto="0 0 -0.05 0 0 -0.19" size="0.035"/>
        <body name="right_forearm" pos="0 0 -0.21" gravcomp="1">
          <joint name="right_elbow" axis="0 -1 0" range="0 2.4"/>
          <geom class="visual" type="capsule" fromto="0 0 0 0 0 -0.16" size="0.026"/>
          <geom class="collision" type="capsule" fromto="0 0 -0.02 0 0 -0.15" size="0.028"/>
          <body name="right_hand" pos="0 0 -0.175" gravcomp="1">
            <joint name="right_wrist" axis="0 -1 0" range="-1 1"/>
            <geom name="right_palm" class="visual" type="ellipsoid" size="0.035 0.014 0.045" pos="0 0 -0.04"/>
            <geom name="right_fingers" class="visual" type="ellipsoid" size="0.03 0.011 0.035" pos="0 0 -0.085"/>
            <geom name="right_thumb" class="visual" type="capsule" fromto="0.025 0.004 -0.02 0.04 0.008 -0.06"
              size="0.009"/>
            <geom class="collision" type="box" size="0.035 0.014 0.06" pos="0 0 -0.06"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- The forearms and hands rest close to the lap; the lap only matters to the robot. -->
  <contact>
    <exclude body1="pelvis" body2="left_forearm"/>
    <exclude body1="pelvis" body2="right_forearm"/>
    <exclude body1="pelvis" body2="left_hand"/>
    <exclude body1="pelvis" body2="right_hand"/>
  </contact>

  <actuator>
    <position name="neck_yaw" class="neck" joint="neck_yaw"/>
    <position name="neck_pitch" class="neck" joint="neck_pitch"/>
    <position name="left_shoulder_pitch" class="participant" joint="left_shoulder_pitch"/>
    <position name="left_shoulder_roll" class="participant" joint="left_shoulder_roll"/>
    <position name="left_shoulder_yaw" class="participant" joint="left_shoulder_yaw"/>
    <position name="left_elbow" class="participant" joint="left_elbow"/>
    <position name="left_wrist" class="participant" joint="left_wrist"/>
    <position name="right_shoulder_pitch" class="participant" joint="right_shoulder_pitch"/>
    <position name="right_shoulder_roll" class="participant" joint="right_shoulder_roll"/>
    <position name="right_shoulder_yaw" class="participant" joint="right_shoulder_yaw"/>
    <position name="right_elbow" class="participant" joint="right_elbow"/>
    <position name="right_wrist" class="participant" joint="right_wrist"/>
  </actuator>

  <!--
    home: head level and straight ahead, forearms forward with the hands over the lap.
    qpos/ctrl order: neck_yaw neck_pitch, left arm (pitch roll yaw elbow wrist), right arm (same).
  -->
  <keyframe>
    <key name="home"
      qpos="0 0  0.25 0 0.5 1.4 0  0.25 0 0.5 1.4 0"
      ctrl="0 0  0.25 0 0.5 1.4 0  0.25 0 0.5 1.4 0"/>
  </keyframe>
</mujoco>
