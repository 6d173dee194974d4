<!--
  A NAO-like greeter robot built from primitive geoms (no meshes).

  Kinematics follow Aldebaran's published NAO V5/V6 link lengths (metres) and joint limits
  (radians): neck 0.1265 above the torso origin, shoulders at y +-0.098 z 0.100, upper arm 0.105
  (+0.015 elbow offset), forearm 0.05595, hip offset y +-0.050 z -0.085, thigh 0.100, tibia 0.1029,
  foot height 0.04519. Standing height is about 0.58 m. The top camera sits at x 0.0587 z 0.0636 in
  the head frame with a 60.9 deg horizontal field of view, i.e. fovy 47.64 deg at 4:3.

  The torso is welded to the world (no free joint): the robot stands but never balances. It stands
  where the greeting scene (sim/assets/greeting/scene.xml, which includes this file) has it: on a
  table 0.36 m high, its soles 2 mm above the table top (z = 0.362 at home) so that they never
  touch it. (An included body cannot be moved by the file that includes it, so this file places the
  robot; without the scene it stands on nothing, which a welded robot does not mind.) Every body is
  gravity compensated, so the position servos hold any pose exactly. As on the real robot, the
  two HipYawPitch joints share one motor: RHipYawPitch follows LHipYawPitch by an equality, which
  leaves 25 actuated degrees of freedom.

  Frames: x forward, y left, z up (NAO's convention).
-->
<mujoco model="nao">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.002" integrator="implicitfast"/>

  <default>
    <default class="nao">
      <joint armature="0.002" damping="0.1"/>
      <position kp="15" dampratio="1" forcerange="-4 4" inheritrange="1"/>
      <default class="visual">
        <!-- Curved shells shadow themselves into stripes: only the flat feet cast shadows. -->
        <geom type="capsule" contype="0" conaffinity="0" group="2" density="0" material="nao_white"
          castshadow="false"/>
        <default class="grey_visual">
          <geom material="nao_grey"/>
        </default>
        <default class="dark_visual">
          <geom material="nao_dark"/>
        </default>
      </default>
      <default class="collision">
        <geom type="capsule" group="3" density="600"/>
      </default>
      <default class="nao_leg">
        <position kp="40" forcerange="-15 15"/>
      </default>
      <default class="nao_hand">
        <joint armature="0.0005" damping="0.02"/>
        <position kp="2" forcerange="-0.5 0.5"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="nao_white" rgba="0.93 0.93 0.92 1" specular="0.6" shininess="0.6"/>
    <material name="nao_grey" rgba="0.42 0.44 0.47 1" specular="0.4" shininess="0.4"/>
    <material name="nao_dark" rgba="0.1 0.1 0.12 1" specular="0.3" shininess="0.5"/>
    <material name="nao_eye_led" rgba="0.45 0.8 1 1" emission="0.9"/>
    <material name="nao_chest_led" rgba="0.4 0.8 1 1" emission="0.6"/>
  </asset>

  <worldbody>
    <body name="torso" childclass="nao" pos="0 0 0.694" gravcomp="1">
      <geom class="visual" type="ellipsoid" size="0.055 0.072 0.07" pos="0 0 0.055"/>
      <geom class="grey_visual" type="cylinder" size="0.047 0.02" pos="0 0 -0.01"/>
      <geom class="visual" type="ellipsoid" size="0.05 0.075 0.035" pos="0 0 -0.055"/>
      <geom class="grey_visual" type="cylinder" size="0.02 0.015" pos="0 0 0.117"/>
      <geom class="grey_visual" type="box" size="0.012 0.045 0.04" pos="-0.055 0 0.05"/>
      <geom class="visual" type="cylinder" size="0.02 0.004" pos="0.054 0 0.07" zaxis="1 0 -0.3"
        material="nao_chest_led"/>
      <geom class="collision" type="box" size="0.05 0.07 0.085" pos="0 0 0.025"/>

      <body name="Neck" pos="0 0 0.1265" gravcomp="1">
        <inertial pos="0 0 -0.025" mass="0.06" diaginertia="8e-5 8e-5 6e-6"/>
        <joint name="HeadYaw" axis="0 0 1" range="-2.0857 2.0857"/>
        <body name="Head" gravcomp="1">
          <joint name="HeadPitch" axis="0 1 0" range="-0.672 0.5149"/>
          <geom class="visual" type="ellipsoid" size="0.058 0.062 0.058" pos="0 0 0.058"/>
          <geom class="grey_visual" type="ellipsoid" size="0.045 0.05 0.03" pos="0.02 0 0.04"/>
          <geom name="left_eye" class="visual" type="cylinder" size="0.016 0.003" pos="0.053 0.03 0.045"
            zaxis="1 0.55 0" material="nao_eye_led"/>
          <geom class="dark_visual" type="cylinder" size="0.009 0.003" pos="0.055 0.031 0.045"
            zaxis="1 0.55 0"/>
          <geom name="right_eye" class="visual" type="cylinder" size="0.016 0.003" pos="0.053 -0.03 0.045"
            zaxis="1 -0.55 0" material="nao_eye_led"/>
          <geom class="dark_visual" type="cylinder" size="0.009 0.003" pos="0.055 -0.031 0.045"
            zaxis="1 -0.55 0"/>
          <geom class="dark_visual" type="capsule" size="0.004 0.01" pos="0.058 0 0.018" zaxis="0 1 0"/>
          <geom class="grey_visual" type="cylinder" size="0.028 0.008" pos="0 0.06 0.052" zaxis="0 1 0"/>
          <geom class="grey_visual" type="cylinder" size="0.028 0.008" pos="0 -0.06 0.052" zaxis="0 1 0"/>
          <geom class="grey_visual" type="ellipsoid" size="0.035 0.04 0.01" pos="-0.005 0 0.112"/>
          <geom class="collision" type="sphere" size="0.058" pos="0 0 0.058"/>
          <camera name="head_camera" pos="0.0587 0 0.0636" xyaxes="0 -1 0 0 0 1" fovy="47.64"/>
        </body>
      </body>

      <!-- Left arm: at zero the arm points forward; ShoulderPitch > 0 lowers it. -->
      <body name="LShoulder" pos="0 0.098 0.1" gravcomp="1">
        <inertial pos="0 0 0" mass="0.07" diaginertia="2e-5 2e-5 2e-5"/>
        <joint name="LShoulderPitch" axis="0 1 0" range="-2.0857 2.0857"/>
        <geom class="visual" type="sphere" size="0.03" pos="0 0.008 0"/>
        <body name="LBicep" gravcomp="1">
          <joint name="LShoulderRoll" axis="0 0 1" range="-0.3142 1.3265"/>
          <geom class="visual" fromto="0.02 0.01 0 0.085 0.013 0" size="0.027"/>
          <geom class="collision" fromto="0.025 0.01 0 0.085 0.013 0" size="0.026"/>
          <body name="LElbow" pos="0.105 0.015 0" gravcomp="1">
            <inertial pos="0 0 0" mass="0.07" diaginertia="1e-5 1e-5 1e-5"/>
            <joint name="LElbowYaw" axis="1 0 0" range="-2.0857 2.0857"/>
            <geom class="grey_visual" type="sphere" size="0.022"/>
            <body name="LForeArm" gravcomp="1">
              <joint name="LElbowRoll" axis="0 0 1" range="-1.5446 -0.0349"/>
              <geom class="visual" fromto="0.012 0 0 0.05 0 0" size="0.024"/>
              <geom class="collision" fromto="0.02 0 0 0.05 0 0" size="0.023"/>
              <body name="l_wrist" pos="0.05595 0 0" gravcomp="1">
                <joint name="LWristYaw" axis="1 0 0" range="-1.8238 1.8238"/>
                <geom class="dark_visual" type="ellipsoid" size="0.028 0.012 0.02" pos="0.03 0 0.004"/>
                <geom class="collision" type="box" size="0.026 0.011 0.018" pos="0.03 0 0.004"/>
                <body name="l_gripper" pos="0.055 0 0.004" axisangle="0 0 1 -1" gravcomp="1">
                  <joint name="LHand" class="nao_hand" axis="0 0 1" range="0 1"/>
                  <geom class="dark_visual" fromto="0 0 0.011 0.028 0 0.011" size="0.006"/>
                  <geom class="dark_visual" fromto="0 0 0 0.03 0 0" size="0.006"/>
                  <geom class="dark_visual" fromto="0 0 -0.011 0.026 0 -0.011" size="0.006"/>
                  <geom class="collision" type="box" size="0.015 0.006 0.017" pos="0.014 0 0"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- Right arm: the mirror image of the left (roll limits mirrored as on NAO). -->
      <body name="RShoulder" pos="0 -0.098 0.1" gravcomp="1">
        <inertial pos="0 0 0" mass="0.07" diaginertia="2e-5 2e-5 2e-5"/>
        <joint name="RShoulderPitch" axis="0 1 0" range="-2.0857 2.0857"/>
        <geom class="visual" type="sphere" size="0.03" pos="0 -0.008 0"/>
        <body name="RBicep" gravcomp="1">
          <joint name="RShoulderRoll" axis="0 0 1" range="-1.3265 0.3142"/>
          <geom class="visual" fromto="0.02 -0.01 0 0.085 -0.013 0" size="0.027"/>
          <geom class="collision" fromto="0.025 -0.01 0 0.085 -0.013 0" size="0.026"/>
          <body name="RElbow" pos="0.105 -0.015 0" gravcomp="1">
            <inertial pos="0 0 0" mass="0.07" diaginertia="1e-5 1e-5 1e-5"/>
            <joint name="RElbowYaw" axis="1 0 0" range="-2.0857 2.0857"/>
            <geom class="grey_visual" type="sphere" size="0.022"/>
            <body name="RForeArm" gravcomp="1">
              <joint name="RElbowRoll" axis="0 0 1" range="0.0349 1.5446"/>
              <geom class="visual" fromto="0.012 0 0 0.05 0 0" size="0.024"/>
              <geom class="collision" fromto="0.02 0 0 0.05 0 0" size="0.023"/>
              <body name="r_wrist" pos="0.05595 0 0" gravcomp="1">
                <joint name="RWristYaw" axis="1 0 0" range="-1.8238 1.8238"/>
                <geom class="dark_visual" type="ellipsoid" size="0.028 0.012 0.02" pos="0.03 0 0.004"/>
                <geom class="collision" type="box" size="0.026 0.011 0.018" pos="0.03 0 0.004"/>
                <body name="r_gripper" pos="0.055 0 0.004" axisangle="0 0 1 1" gravcomp="1">
                  <joint name="RHand" class="nao_hand" axis="0 0 -1" range="0 1"/>
                  <geom class="dark_visual" fromto="0 0 0.011 0.028 0 0.011" size="0.006"/>
                  <geom class="dark_visual" fromto="0 0 0 0.03 0 0" size="0.006"/>
                  <geom class="dark_visual" fromto="0 0 -0.011 0.026 0 -0.011" size="0.006"/>
                  <geom class="collision" type="box" size="0.015 0.006 0.017" pos="0.014 0 0"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- Legs: jointed and held by their servos; the welded torso carries the robot. -->
      <body name="LPelvis" pos="0 0.05 -0.085" gravcomp="1">
        <inertial pos="0 0 0" mass="0.07" diaginertia="2e-5 2e-5 2e-5"/>
        <joint name="LHipYawPitch" axis="0 0.7071 -0.7071" range="-1.145303 0.74081"/>
        <body name="LHip" gravcomp="1">
          <inertial pos="0 0 0" mass="0.14" diaginertia="3e-5 3e-5 3e-5"/>
          <joint name="LHipRoll" axis="1 0 0" range="-0.379472 0.790477"/>
          <geom class="grey_visual" type="sphere" size="0.028"/>
          <body name="LThigh" gravcomp="1">
            <joint name="LHipPitch" axis="0 1 0" range="-1.535889 0.48409"/>
            <geom class="visual" fromto="0 0 -0.02 0 0 -0.082" size="0.034"/>
            <geom class="collision" fromto="0 0 -0.03 0 0 -0.075" size="0.033"/>
            <body name="LTibia" pos="0 0 -0.1" gravcomp="1">
              <joint name="LKneePitch" axis="0 1 0" range="-0.092346 2.112528"/>
              <geom class="grey_visual" type="sphere" size="0.027"/>
              <geom class="visual" fromto="0 0 -0.02 0 0 -0.085" size="0.031"/>
              <geom class="collision" fromto="0 0 -0.03 0 0 -0.075" size="0.03"/>
              <body name="LAnklePitch" pos="0 0 -0.1029" gravcomp="1">
                <inertial pos="0 0 0" mass="0.13" diaginertia="3e-5 3e-5 3e-5"/>
                <joint name="LAnklePitch" axis="0 1 0" range="-1.189516 0.922747"/>
                <geom class="grey_visual" type="sphere" size="0.022"/>
                <body name="l_ankle" gravcomp="1">
                  <joint name="LAnkleRoll" axis="1 0 0" range="-0.39788 0.769001"/>
                  <geom class="visual" type="box" size="0.075 0.043 0.011" pos="0.02 0.004 -0.026" castshadow="true"/>
                  <geom class="grey_visual" type="box" size="0.078 0.045 0.004" pos="0.02 0.004 -0.04"/>
                  <geom class="collision" type="box" size="0.078 0.045 0.009" pos="0.02 0.004 -0.035"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <body name="RPelvis" pos="0 -0.05 -0.085" gravcomp="1">
        <inertial pos="0 0 0" mass="0.07" diaginertia="2e-5 2e-5 2e-5"/>
        <joint name="RHipYawPitch" axis="0 0.7071 0.7071" range="-1.145303 0.74081"/>
        <body name="RHip" gravcomp="1">
          <inertial pos="0 0 0" mass="0.14" diaginertia="3e-5 3e-5 3e-5"/>
          <joint name="RHipRoll" axis="1 0 0" range="-0.790477 0.379472"/>
          <geom class="grey_visual" type="sphere" size="0.028"/>
          <body name="RThigh" gravcomp="1">
            <joint name="RHipPitch" axis="0 1 0" range="-1.535889 0.48409"/>
            <geom class="visual" fromto="0 0 -0.02 0 0 -0.082" size="0.034"/>
            <geom class="collision" fromto="0 0 -0.03 0 0 -0.075" size="0.033"/>
            <body name="RTibia" pos="0 0 -0.1" gravcomp="1">
              <joint name="RKneePitch" axis="0 1 0" range="-0.092346 2.112528"/>
              <geom class="grey_visual" type="sphere" size="0.027"/>
              <geom class="visual" fromto="0 0 -0.02 0 0 -0.085" size="0.031"/>
              <geom class="collision" fromto="0 0 -0.03 0 0 -0.075" size="0.03"/>
              <body name="RAnklePitch" pos="0 0 -0.1029" gravcomp="1">
                <inertial pos="0 0 0" mass="0.13" diaginertia="3e-5 3e-5 3e-5"/>
                <joint name="RAnklePitch" axis="0 1 0" range="-1.189516 0.922747"/>
                <geom class="grey_visual" type="sphere" size="0.022"/>
                <body name="r_ankle" gravcomp="1">
                  <joint name="RAnkleRoll" axis="1 0 0" range="-0.769001 0.39788"/>
                  <geom class="visual" type="box" size="0.075 0.043 0.011" pos="0.02 -0.004 -0.026" castshadow="true"/>
                  <geom class="grey_visual" type="box" size="0.078 0.045 0.004" pos="0.02 -0.004 -0.04"/>
                  <geom class="collision" type="box" size="0.078 0.045 0.009" pos="0.02 -0.004 -0.035"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- The two HipYawPitch joints are driven by one motor on NAO. -->
  <equality>
    <joint name="hip_yaw_pitch_coupling" joint1="RHipYawPitch" joint2="LHipYawPitch"/>
  </equality>

  <!-- Contacts between neighbours that touch by construction. -->
  <contact>
    <exclude body1="torso" body2="LThigh"/>
    <exclude body1="torso" body2="RThigh"/>
    <exclude body1="LThigh" body2="RThigh"/>
    <exclude body1="LBicep" body2="LForeArm"/>
    <exclude body1="RBicep" body2="RForeArm"/>
    <exclude body1="l_wrist" body2="LBicep"/>
    <exclude body1="r_wrist" body2="RBicep"/>
  </contact>

  <actuator>
    <position name="HeadYaw" class="nao" joint="HeadYaw"/>
    <position name="HeadPitch" class="nao" joint="HeadPitch"/>
    <position name="LShoulderPitch" class="nao" joint="LShoulderPitch"/>
    <position name="LShoulderRoll" class="nao" joint="LShoulderRoll"/>
    <position name="LElbowYaw" class="nao" joint="LElbowYaw"/>
    <position name="LElbowRoll" class="nao" joint="LElbowRoll"/>
    <position name="LWristYaw" class="nao" joint="LWristYaw"/>
    <position name="LHand" class="nao_hand" joint="LHand"/>
    <position name="RShoulderPitch" class="nao" joint="RShoulderPitch"/>
    <position name="RShoulderRoll" class="nao" joint="RShoulderRoll"/>
    <position name="RElbowYaw" class="nao" joint="RElbowYaw"/>
    <position name="RElbowRoll" class="nao" joint="RElbowRoll"/>
    <position name="RWristYaw" class="nao" joint="RWristYaw"/>
    <position name="RHand" class="nao_hand" joint="RHand"/>
    <position name="LHipYawPitch" class="nao_leg" joint="LHipYawPitch"/>
    <position name="LHipRoll" class="nao_leg" joint="LHipRoll"/>
    <position name="LHipPitch" class="nao_leg" joint="LHipPitch"/>
    <position name="LKneePitch" class="nao_leg" joint="LKneePitch"/>
    <position name="LAnklePitch" class="nao_leg" joint="LAnklePitch"/>
    <position name="LAnkleRoll" class="nao_leg" joint="LAnkleRoll"/>
    <position name="RHipRoll" class="nao_leg" joint="RHipRoll"/>
    <position name="RHipPitch" class="nao_leg" joint="RHipPitch"/>
    <position name="RKneePitch" class="nao_leg" joint="RKneePitch"/>
    <position name="RAnklePitch" class="nao_leg" joint="RAnklePitch"/>
    <position name="RAnkleRoll" class="nao_leg" joint="RAnkleRoll"/>
  </actuator>

  <!--
    home: NAO's "Stand" posture with straight legs, arms down beside the body, hands half open and
    the head pitched 0.12 rad down so the top camera sees a seated child's face and lap.
    qpos order: HeadYaw HeadPitch, L arm (6), R arm (6), L leg (6), R leg (6).
    ctrl order: the actuators above (RHipYawPitch has none).
  -->
  <keyframe>
    <key name="home"
      qpos="0 0.12
            1.45 0.15 -1.2 -0.5 0 0.3
            1.45 -0.15 1.2 0.5 0 0.3
            0 0 0 0 0 0
            0 0 0 0 0 0"
      ctrl="0 0.12
            1.45 0.15 -1.2 -0.5 0 0.3
            1.45 -0.15 1.2 0.5 0 0.3
            0 0 0 0 0 0
            0 0 0 0 0"/>
  </keyframe>
</mujoco>
