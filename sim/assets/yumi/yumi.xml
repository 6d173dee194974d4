<!--
  YuMi-style dual-arm robot, after ABB's IRB 14000, built from primitive geoms only.

  Kinematics follow the public yumi_description URDF (OrebroUniversity/yumi): shoulder mounts,
  link offsets and joint limits. Joints are numbered in chain order, from the torso out:
  left_joint_3 is ABB's axis 7 (the redundant upper-arm roll), left_joint_4..7 are ABB's axes 3..6.

  The base frame is the bottom of the torso, x forward, z up; set it on a table top (the tea
  scene, sim/assets/tea/scene.xml, attaches it at its site robot_mount with the prefix "yumi/").
  Each gripper is a parallel two-finger gripper: two slide joints coupled by an equality, one
  position actuator whose ctrl is the opening of one finger in metres (0 closed, 0.035 open,
  so the gap between the pads is twice the ctrl). The sites left_tool and right_tool sit at the
  centre between the fingertips with z pointing out of the gripper (the approach direction)
  and y along the closing direction.
-->
<mujoco model="yumi">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.002" integrator="implicitfast"/>

  <default>
    <default class="yumi">
      <joint armature="0.1" damping="1" frictionloss="0.1"/>
      <position inheritrange="1" dampratio="1"/>
      <default class="visual">
        <geom group="2" contype="0" conaffinity="0" density="0"/>
      </default>
      <default class="collision">
        <geom group="3" density="1000"/>
        <default class="finger_pad">
          <geom condim="4" friction="1.5 0.02 0.002" solimp="0.95 0.99 0.001" solref="0.004 1"
            priority="1"/>
        </default>
      </default>
      <default class="shoulder">
        <position kp="300" forcerange="-60 60"/>
      </default>
      <default class="elbow">
        <position kp="200" forcerange="-40 40"/>
      </default>
      <default class="wrist">
        <joint armature="0.05"/>
        <position kp="100" forcerange="-20 20"/>
      </default>
      <default class="finger">
        <joint type="slide" axis="0 1 0" range="0 0.035" armature="0.01" damping="5"
          frictionloss="0"/>
      </default>
      <default class="gripper_actuator">
        <position kp="1000" forcerange="-20 20"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="yumi_white" rgba="0.87 0.88 0.89 1" specular="0.4" shininess="0.5"/>
    <material name="yumi_grey" rgba="0.62 0.64 0.66 1" specular="0.3" shininess="0.4"/>
    <material name="yumi_dark" rgba="0.36 0.37 0.39 1" specular="0.2" shininess="0.3"/>
    <material name="yumi_black" rgba="0.06 0.06 0.07 1" specular="0.1"/>
    <material name="abb_red" rgba="0.86 0.08 0.1 1" emission="0.2"/>
    <material name="status_blue" rgba="0.15 0.55 1 1" emission="0.8"/>
    <material name="pad_rubber" rgba="0.95 0.55 0.1 1"/>
  </asset>

  <worldbody>
    <body name="torso" childclass="yumi">
      <inertial pos="-0.05 0 0.2" mass="15" diaginertia="0.5 0.6 0.3"/>
      <!-- Torso: a wide foot, a body, a narrower chest and a rounded top; the shoulder flanges
           sit on the upper corners, tilted out along each arm's first joint axis. -->
      <geom class="visual" type="box" pos="-0.04 0 0.015" size="0.15 0.19 0.015" material="yumi_dark"/>
      <geom class="visual" type="box" pos="-0.05 0 0.17" size="0.11 0.125 0.14" material="yumi_white"/>
      <geom class="visual" type="box" pos="-0.055 0 0.36" size="0.085 0.085 0.06" material="yumi_white"/>
      <geom class="visual" type="cylinder" pos="-0.06 0 0.43" size="0.075 0.084" zaxis="0 1 0"
        material="yumi_white"/>
      <geom class="visual" type="box" pos="0.061 0 0.045" size="0.002 0.1 0.01" material="yumi_grey"/>
      <geom class="visual" type="box" pos="0.061 0 0.24" size="0.002 0.04 0.013" material="abb_red"/>
      <geom class="visual" type="cylinder" pos="0.061 0 0.2" size="0.007 0.002" zaxis="1 0 0"
        material="status_blue"/>
      <geom class="visual" type="cylinder" pos="0.025 0.09 0.385" size="0.06 0.045"
        zaxis="0.8138 0.3420 0.4698" material="yumi_grey"/>
      <geom class="visual" type="cylinder" pos="0.025 -0.09 0.385" size="0.06 0.045"
        zaxis="0.8138 -0.3421 0.4698" material="yumi_grey"/>
      <geom class="collision" type="box" pos="-0.04 0 0.015" size="0.15 0.19 0.015"/>
      <geom class="collision" type="box" pos="-0.05 0 0.17" size="0.11 0.125 0.14"/>
      <geom class="collision" type="box" pos="-0.055 0 0.36" size="0.085 0.085 0.06"/>
      <geom class="collision" type="cylinder" pos="-0.06 0 0.43" size="0.075 0.084" zaxis="0 1 0"/>

      <!-- ============================== left arm ============================== -->
      <body name="left_link_1" pos="0.05355 0.0725 0.41492" quat="0.217632 0.40848 0.313437 0.829179"
        gravcomp="1">
        <joint name="left_joint_1" range="-2.9409 2.9409"/>
        <geom class="visual" type="cylinder" fromto="0 0 0 0 0 0.05" size="0.05" material="yumi_grey"/>
        <geom class="visual" type="capsule" fromto="0 0 0.05 0.03 0 0.1" size="0.045" material="yumi_white"/>
        <geom class="collision" type="capsule" fromto="0 0 0.04 0.03 0 0.1" size="0.045"/>
        <body name="left_link_2" pos="0.03 0 0.1" quat="0.707107 0.707107 0 0" gravcomp="1">
          <joint name="left_joint_2" range="-2.5045 0.7592"/>
          <geom class="visual" type="cylinder" fromto="0 0 -0.045 0 0 0.045" size="0.046" material="yumi_grey"/>
          <geom class="visual" type="capsule" fromto="0 0.03 0 -0.03 0.15 0" size="0.042" material="yumi_white"/>
          <geom class="collision" type="capsule" fromto="0 0.04 0 -0.03 0.15 0" size="0.042"/>
          <body name="left_link_3" pos="-0.03 0.17283 0" quat="0.707107 -0.707107 0 0" gravcomp="1">
            <joint name="left_joint_3" range="-2.9409 2.9409"/>
            <geom class="visual" type="cylinder" fromto="0 0 -0.02 0 0 0.03" size="0.043" material="yumi_grey"/>
            <geom class="visual" type="capsule" fromto="0 0 0.03 -0.04188 0 0.07873" size="0.04" material="yumi_white"/>
            <geom class="collision" type="capsule" fromto="0 0 0.02 -0.04188 0 0.07873" size="0.04"/>
            <body name="left_link_4" pos="-0.04188 0 0.07873" quat="0.5 0.5 -0.5 0.5" gravcomp="1">
              <joint class="elbow" name="left_joint_4" range="-2.1555 1.3963"/>
              <geom class="visual" type="cylinder" fromto="0 0 -0.04 0 0 0.04" size="0.04" material="yumi_grey"/>
              <geom class="visual" type="capsule" fromto="0.01 0.03 0 0.0405 0.14 0" size="0.036" material="yumi_white"/>
              <geom class="collision" type="capsule" fromto="0.01 0.04 0 0.0405 0.14 0" size="0.036"/>
              <body name="left_link_5" pos="0.0405 0.16461 0" quat="0.707107 -0.707107 0 0" gravcomp="1">
                <joint class="elbow" name="left_joint_5" range="-5.0615 5.0615"/>
                <geom class="visual" type="cylinder" fromto="0 0 -0.02 0 0 0.03" size="0.037" material="yumi_grey"/>
                <geom class="visual" type="capsule" fromto="0 0 0.03 -0.027 0 0.10039" size="0.032" material="yumi_white"/>
                <geom class="collision" type="capsule" fromto="0 0 0.02 -0.027 0 0.10039" size="0.032"/>
                <body name="left_link_6" pos="-0.027 0 0.10039" quat="0.707107 0.707107 0 0" gravcomp="1">
                  <joint class="wrist" name="left_joint_6" range="-1.5359 2.4086"/>
                  <geom class="visual" type="cylinder" fromto="0 0 -0.035 0 0 0.035" size="0.033" material="yumi_dark"/>
                  <geom class="visual" type="capsule" fromto="0.01 0.01 0 0.027 0.029 0" size="0.028" material="yumi_white"/>
                  <geom class="collision" type="sphere" size="0.034"/>
                  <body name="left_link_7" pos="0.027 0.029 0" quat="0.707107 -0.707107 0 0" gravcomp="1">
                    <joint class="wrist" name="left_joint_7" range="-3.9968 3.9968"/>
                    <inertial pos="0 0 0" mass="0.05" diaginertia="2e-5 2e-5 2e-5"/>
                    <geom class="visual" type="cylinder" fromto="0 0 -0.005 0 0 0.007" size="0.03" material="yumi_grey"/>
                    <body name="left_gripper" pos="0 0 0.007" gravcomp="1">
                      <geom class="visual" type="cylinder" fromto="0 0 0 0 0 0.012" size="0.028" material="yumi_dark"/>
                      <geom class="visual" type="box" pos="0 0 0.045" size="0.024 0.045 0.033" material="yumi_white"/>
                      <geom class="visual" type="box" pos="0.0245 0 0.05" size="0.001 0.02 0.008" material="abb_red"/>
                      <geom class="visual" type="box" pos="0 0 0.08" size="0.018 0.042 0.003" material="yumi_black"/>
                      <geom class="collision" type="box" pos="0 0 0.045" size="0.024 0.045 0.034"/>
                      <body name="left_finger_1" pos="0 0 0.083" gravcomp="1">
                        <joint class="finger" name="left_finger_1"/>
                        <geom class="visual" type="box" pos="0 0.0068 0.024" size="0.009 0.0052 0.024" material="yumi_black"/>
                        <geom class="visual" type="box" pos="0 0.0008 0.034" size="0.0085 0.0008 0.013" material="pad_rubber"/>
                        <geom class="collision" type="box" pos="0 0.006 0.018" size="0.009 0.006 0.018"/>
                        <geom class="finger_pad" type="box" pos="0 0.006 0.036" size="0.009 0.006 0.012"/>
                      </body>
                      <body name="left_finger_2" pos="0 0 0.083" quat="0 0 0 1" gravcomp="1">
                        <joint class="finger" name="left_finger_2"/>
                        <geom class="visual" type="box" pos="0 0.0068 0.024" size="0.009 0.0052 0.024" material="yumi_black"/>
                        <geom class="visual" type="box" pos="0 0.0008 0.034" size="0.0085 0.0008 0.013" material="pad_rubber"/>
                        <geom class="collision" type="box" pos="0 0.006 0.018" size="0.009 0.006 0.018"/>
                        <geom class="finger_pad" type="box" pos="0 0.006 0.036" size="0.009 0.006 0.012"/>
                      </body>
                      <site name="left_tool" pos="0 0 0.117" size="0.006" rgba="1 0.3 0.1 0.5" group="4"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- ============================== right arm ============================= -->
      <body name="right_link_1" pos="0.05355 -0.0725 0.41492" quat="0.219255 -0.407796 0.31429 -0.828765"
        gravcomp="1">
        <joint name="right_joint_1" range="-2.9409 2.9409"/>
        <geom class="visual" type="cylinder" fromto="0 0 0 0 0 0.05" size="0.05" material="yumi_grey"/>
        <geom class="visual" type="capsule" fromto="0 0 0.05 0.03 0 0.1" size="0.045" material="yumi_white"/>
        <geom class="collision" type="capsule" fromto="0 0 0.04 0.03 0 0.1" size="0.045"/>
        <body name="right_link_2" pos="0.03 0 0.1" quat="0.707107 0.707107 0 0" gravcomp="1">
          <joint name="right_joint_2" range="-2.5045 0.7592"/>
          <geom class="visual" type="cylinder" fromto="0 0 -0.045 0 0 0.045" size="0.046" material="yumi_grey"/>
          <geom class="visual" type="capsule" fromto="0 0.03 0 -0.03 0.15 0" size="0.042" material="yumi_white"/>
          <geom class="collision" type="capsule" fromto="0 0.04 0 -0.03 0.15 0" size="0.042"/>
          <body name="right_link_3" pos="-0.03 0.17283 0" quat="0.707107 -0.707107 0 0" gravcomp="1">
            <joint name="right_joint_3" range="-2.9409 2.9409"/>
            <geom class="visual" type="cylinder" fromto="0 0 -0.02 0 0 0.03" size="0.043" material="yumi_grey"/>
            <geom class="visual" type="capsule" fromto="0 0 0.03 -0.04188 0 0.07873" size="0.04" material="yumi_white"/>
            <geom class="collision" type="capsule" fromto="0 0 0.02 -0.04188 0 0.07873" size="0.04"/>
            <body name="right_link_4" pos="-0.04188 0 0.07873" quat="0.5 0.5 -0.5 0.5" gravcomp="1">
              <joint class="elbow" name="right_joint_4" range="-2.1555 1.3963"/>
              <geom class="visual" type="cylinder" fromto="0 0 -0.04 0 0 0.04" size="0.04" material="yumi_grey"/>
              <geom class="visual" type="capsule" fromto="0.01 0.03 0 0.0405 0.14 0" size="0.036" material="yumi_white"/>
              <geom class="collision" type="capsule" fromto="0.01 0.04 0 0.0405 0.14 0" size="0.036"/>
              <body name="right_link_5" pos="0.0405 0.16461 0" quat="0.707107 -0.707107 0 0" gravcomp="1">
                <joint class="elbow" name="right_joint_5" range="-5.0615 5.0615"/>
                <geom class="visual" type="cylinder" fromto="0 0 -0.02 0 0 0.03" size="0.037" material="yumi_grey"/>
                <geom class="visual" type="capsule" fromto="0 0 0.03 -0.027 0 0.10039" size="0.032" material="yumi_white"/>
                <geom class="collision" type="capsule" fromto="0 0 0.02 -0.027 0 0.10039" size="0.032"/>
                <body name="right_link_6" pos="-0.027 0 0.10039" quat="0.707107 0.707107 0 0" gravcomp="1">
                  <joint class="wrist" name="right_joint_6" range="-1.5359 2.4086"/>
                  <geom class="visual" type="cylinder" fromto="0 0 -0.035 0 0 0.035" size="0.033" material="yumi_dark"/>
                  <geom class="visual" type="capsule" fromto="0.01 0.01 0 0.027 0.029 0" size="0.028" material="yumi_white"/>
                  <geom class="collision" type="sphere" size="0.034"/>
                  <body name="right_link_7" pos="0.027 0.029 0" quat="0.707107 -0.707107 0 0" gravcomp="1">
                    <joint class="wrist" name="right_joint_7" range="-3.9968 3.9968"/>
                    <inertial pos="0 0 0" mass="0.05" diaginertia="2e-5 2e-5 2e-5"/>
                    <geom class="visual" type="cylinder" fromto="0 0 -0.005 0 0 0.007" size="0.03" material="yumi_grey"/>
                    <body name="right_gripper" pos="0 0 0.007" gravcomp="1">
                      <geom class="visual" type="cylinder" fromto="0 0 0 0 0 0.012" size="0.028" material="yumi_dark"/>
                      <geom class="visual" type="box" pos="0 0 0.045" size="0.024 0.045 0.033" material="yumi_white"/>
                      <geom class="visual" type="box" pos="0.0245 0 0.05" size="0.001 0.02 0.008" material="abb_red"/>
                      <geom class="visual" type="box" pos="0 0 0.08" size="0.018 0.042 0.003" material="yumi_black"/>
                      <geom class="collision" type="box" pos="0 0 0.045" size="0.024 0.045 0.034"/>
                      <body name="right_finger_1" pos="0 0 0.083" gravcomp="1">
                        <joint class="finger" name="right_finger_1"/>
                        <geom class="visual" type="box" pos="0 0.0068 0.024" size="0.009 0.0052 0.024" material="yumi_black"/>
                        <geom class="visual" type="box" pos="0 0.0008 0.034" size="0.0085 0.0008 0.013" material="pad_rubber"/>
                        <geom class="collision" type="box" pos="0 0.006 0.018" size="0.009 0.006 0.018"/>
                        <geom class="finger_pad" type="box" pos="0 0.006 0.036" size="0.009 0.006 0.012"/>
                      </body>
                      <body name="right_finger_2" pos="0 0 0.083" quat="0 0 0 1" gravcomp="1">
                        <joint class="finger" name="right_finger_2"/>
                        <geom class="visual" type="box" pos="0 0.0068 0.024" size="0.009 0.0052 0.024" material="yumi_black"/>
                        <geom class="visual" type="box" pos="0 0.0008 0.034" size="0.0085 0.0008 0.013" material="pad_rubber"/>
                        <geom class="collision" type="box" pos="0 0.006 0.018" size="0.009 0.006 0.018"/>
                        <geom class="finger_pad" type="box" pos="0 0.006 0.036" size="0.009 0.006 0.012"/>
                      </body>
                      <site name="right_tool" pos="0 0 0.117" size="0.006" rgba="1 0.3 0.1 0.5" group="4"/>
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

  <contact>
    <exclude body1="torso" body2="left_link_1"/>
    <exclude body1="torso" body2="right_link_1"/>
    <exclude body1="torso" body2="left_link_2"/>
    <exclude body1="torso" body2="right_link_2"/>
    <exclude body1="left_link_5" body2="left_link_7"/>
    <exclude body1="right_link_5" body2="right_link_7"/>
    <exclude body1="left_gripper" body2="left_link_6"/>
    <exclude body1="right_gripper" body2="right_link_6"/>
    <exclude body1="left_finger_1" body2="left_finger_2"/>
    <exclude body1="right_finger_1" body2="right_finger_2"/>
  </contact>

  <equality>
    <joint joint1="left_finger_2" joint2="left_finger_1" polycoef="0 1 0 0 0" solref="0.005 1"/>
    <joint joint1="right_finger_2" joint2="right_finger_1" polycoef="0 1 0 0 0" solref="0.005 1"/>
  </equality>

  <actuator>
    <position class="shoulder" name="left_joint_1" joint="left_joint_1"/>
    <position class="shoulder" name="left_joint_2" joint="left_joint_2"/>
    <position class="shoulder" name="left_joint_3" joint="left_joint_3"/>
    <position class="elbow" name="left_joint_4" joint="left_joint_4"/>
    <position class="elbow" name="left_joint_5" joint="left_joint_5"/>
    <position class="wrist" name="left_joint_6" joint="left_joint_6"/>
    <position class="wrist" name="left_joint_7" joint="left_joint_7"/>
    <position class="gripper_actuator" name="left_gripper" joint="left_finger_1"/>
    <position class="shoulder" name="right_joint_1" joint="right_joint_1"/>
    <position class="shoulder" name="right_joint_2" joint="right_joint_2"/>
    <position class="shoulder" name="right_joint_3" joint="right_joint_3"/>
    <position class="elbow" name="right_joint_4" joint="right_joint_4"/>
    <position class="elbow" name="right_joint_5" joint="right_joint_5"/>
    <position class="wrist" name="right_joint_6" joint="right_joint_6"/>
    <position class="wrist" name="right_joint_7" joint="right_joint_7"/>
    <position class="gripper_actuator" name="right_gripper" joint="right_finger_1"/>
  </actuator>

  <keyframe>
    <!-- Grippers 25 cm above the table, 32 cm in front of the robot and 22 cm to each side,
         pointing down and open; elbows out to the sides. -->
    <key name="home"
      qpos="-0.9964 -1.8996 0.5834 1.2227 1.8989 1.9234 -0.6543 0.035 0.035
            0.9936 -1.9003 -0.5829 1.2229 -1.8993 1.9248 0.6539 0.035 0.035"
      ctrl="-0.9964 -1.8996 0.5834 1.2227 1.8989 1.9234 -0.6543 0.035
            0.9936 -1.9003 -0.5829 1.2229 -1.8993 1.9248 0.6539 0.035"/>
  </keyframe>
</mujoco>
