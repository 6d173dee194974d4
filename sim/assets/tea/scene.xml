<!--
  The tea scene: the YuMi-style robot (sim/assets/yumi/yumi.xml) standing on a table with an oven
  (hot plate), a pitcher of water, a cup, a sugar bowl with a spoon, a milk jug and a teabag; floor,
  lights, skybox and the cameras that film the demos. Loaded alone (python -m mujoco.viewer
  sim/assets/tea/scene.xml) it is the nominal layout; sim/tasks/tea/scene.py loads it, randomises
  the layout, the key light and the cameras from a seed, and names the robot's home key "home".

  World frame: z up, origin on the floor below the robot; the table top is at z = 0.75 and the
  robot stands on it at the site robot_mount, facing +x. The robot is attached there with the
  prefix "yumi/" (yumi/left_joint_1, yumi/left_tool, ...); the scene's own names have none. Its
  keyframe comes along as "yumi/home": the robot at its home pose, and (MuJoCo fills in what the
  robot file does not know) every free object where the layout put it.

  Every free object has its origin at the centre of its base, so it rests on the table with
  qpos z = 0.75. Prop geoms both render and collide (class prop, group 1); so do the table and
  the oven (class furniture, group 1). The robot's geoms keep its own classes: visual (group 2,
  no contact) and collision (group 3).

  Switches a task module drives:
  - oven_knob: hinge on the oven, 0 (off) to pi/2 (on); the handle bar is 14 mm wide to pinch.
  - oven_indicator: its rgba, and the material of oven_plate_ring, are set by
    sim.tasks.tea.scene.set_oven_indicator(model, on).
  - cup_liquid: a cylinder in the cup, sunk into its bottom when empty; a task raises the level by
    changing its half-height geom_size[1] and geom_pos[2] (set_cup_liquid_level) and colours it
    (set_cup_liquid_rgba).
  - cup_sugar, spoon_sugar: sugar in the cup and on the spoon's head, hidden (alpha 0) until the
    effects show them; pour_stream: the falling water or milk, drawn in the cup's frame.

  The grasp welds (grasp_<arm>_<body>, one per gripper and graspable body, all off) are added by
  sim.tasks.tea.scene after this file is loaded: MuJoCo merges an attached model's equalities after
  the file's own, and the welds must come after the robot's finger couplings: the equalities'
  order is part of the composed model, and the solver's results depend on it.

  Sizes chosen for the skills (sim/tasks/tea/skills): the cup is 80 mm inside so the teabag
  (58 x 46 mm) drops in and the spoon's head (52 mm) stirs; its handle faces +y, the left hand,
  which holds it while the right pours; the pitcher's handle faces -y (the right hand), its spout
  +y (the cup). Handles are gripped from above, the fingers closing across them.
-->
<mujoco model="tea_table">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.002" integrator="implicitfast">
    <flag multiccd="enable"/>
  </option>

  <visual>
    <global offwidth="1280" offheight="960"/>
    <quality shadowsize="4096"/>
    <headlight ambient="0.25 0.25 0.25" diffuse="0.3 0.3 0.3" specular="0 0 0"/>
  </visual>

  <default>
    <default class="prop">
      <geom group="1" condim="4" friction="1 0.01 0.001" solref="0.004 1"/>
      <default class="liquid">
        <geom contype="0" conaffinity="0" density="0" condim="1"/>
      </default>
    </default>
    <default class="furniture">
      <geom group="1" condim="3"/>
    </default>
  </default>

  <asset>
    <model name="yumi" file="../yumi/yumi.xml"/>
    <texture name="skybox" type="skybox" builtin="gradient" rgb1="0.55 0.65 0.75" rgb2="0.1 0.12 0.15"
      width="512" height="3072"/>
    <texture name="floor" type="2d" builtin="checker" rgb1="0.32 0.34 0.37" rgb2="0.24 0.26 0.29"
      width="300" height="300" mark="edge" markrgb="0.4 0.42 0.45"/>
    <material name="floor" texture="floor" texuniform="true" texrepeat="4 4" reflectance="0.1"/>
    <texture name="wood" type="2d" builtin="gradient" rgb1="0.8 0.66 0.48" rgb2="0.7 0.55 0.38"
      width="512" height="512" mark="random" markrgb="0.66 0.52 0.36" random="0.05"/>
    <material name="table_top" texture="wood" texrepeat="3 3" specular="0.2" shininess="0.3"/>
    <material name="table_leg" rgba="0.3 0.22 0.15 1"/>
    <material name="oven_steel" rgba="0.78 0.79 0.8 1" specular="0.6" shininess="0.7"/>
    <material name="black_glass" rgba="0.05 0.05 0.06 1" specular="0.8" shininess="0.9" reflectance="0.2"/>
    <material name="cast_iron" rgba="0.18 0.18 0.19 1" specular="0.3"/>
    <material name="plate_hot" rgba="0.95 0.2 0.05 1" emission="0.8"/>
    <material name="knob_black" rgba="0.1 0.1 0.1 1" specular="0.4"/>
    <material name="knob_mark" rgba="0.95 0.95 0.95 1"/>
    <material name="glass" rgba="0.8 0.9 0.95 0.35" specular="0.9" shininess="0.9"/>
    <material name="water" rgba="0.35 0.6 0.9 0.6" specular="0.6"/>
    <material name="porcelain" rgba="0.96 0.95 0.92 1" specular="0.5" shininess="0.6"/>
    <material name="blue_glaze" rgba="0.18 0.32 0.7 1" specular="0.6" shininess="0.7"/>
    <material name="sugar" rgba="0.98 0.98 0.97 1"/>
    <material name="silver" rgba="0.75 0.76 0.78 1" specular="1" shininess="1" reflectance="0.3"/>
    <material name="milk_jug" rgba="0.97 0.93 0.82 1" specular="0.5" shininess="0.6"/>
    <material name="milk_band" rgba="0.75 0.15 0.12 1"/>
    <material name="teabag_paper" rgba="0.86 0.76 0.55 1"/>
    <material name="teabag_tag" rgba="0.9 0.75 0.1 1"/>
    <material name="string" rgba="0.95 0.95 0.9 1"/>
  </asset>

  <worldbody>
    <light name="key_light" pos="0.9 -0.8 3" dir="-0.3 0.25 -1" type="directional" castshadow="true"
      diffuse="0.75 0.74 0.7" specular="0.3 0.3 0.3"/>
    <light name="fill_light" pos="1.5 1.2 2.2" dir="-0.5 -0.5 -0.6" castshadow="false"
      diffuse="0.3 0.3 0.33" specular="0 0 0"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="floor" class="furniture"/>

    <camera name="demo" pos="1.2 0 1.6" xyaxes="0 1 0 -0.5643 0 0.8256" fovy="45"/>
    <camera name="overhead" pos="0.35 0 2.1" xyaxes="0 1 0 -1 0 0" fovy="45"/>

    <site name="robot_mount" pos="0 0 0.75" size="0.01" group="5"/>

    <body name="table">
      <geom name="table_top" class="furniture" type="box" pos="0.25 0 0.725" size="0.5 0.55 0.025"
        material="table_top"/>
      <geom class="furniture" type="box" pos="-0.2 -0.5 0.35" size="0.025 0.025 0.35" material="table_leg"/>
      <geom class="furniture" type="box" pos="-0.2 0.5 0.35" size="0.025 0.025 0.35" material="table_leg"/>
      <geom class="furniture" type="box" pos="0.7 -0.5 0.35" size="0.025 0.025 0.35" material="table_leg"/>
      <geom class="furniture" type="box" pos="0.7 0.5 0.35" size="0.025 0.025 0.35" material="table_leg"/>
    </body>

    <body name="oven" pos="0.46 -0.22 0.75">
      <geom name="oven_housing" class="furniture" type="box" pos="0 0 0.025" size="0.1 0.13 0.025"
        material="oven_steel"/>
      <geom class="furniture" type="box" pos="0 0 0.051" size="0.098 0.128 0.001" material="black_glass"/>
      <geom name="oven_plate" class="furniture" type="cylinder" pos="0.02 -0.045 0.054" size="0.065 0.002"
        material="cast_iron"/>
      <geom name="oven_plate_ring" class="furniture" type="cylinder" pos="0.02 -0.045 0.0555" size="0.045 0.0006"
        material="black_glass" contype="0" conaffinity="0"/>
      <geom name="oven_indicator" class="furniture" type="cylinder" pos="-0.06 0.035 0.053" size="0.009 0.0015"
        rgba="0.3 0.06 0.05 1" contype="0" conaffinity="0"/>
      <body name="oven_knob" pos="-0.055 0.085 0.052">
        <joint name="oven_knob" type="hinge" axis="0 0 1" range="0 1.5708" damping="0.02" frictionloss="0.03"
          armature="0.0005"/>
        <geom name="oven_knob_base" class="furniture" type="cylinder" pos="0 0 0.007" size="0.022 0.007"
          material="knob_black" mass="0.02"/>
        <geom name="oven_knob_handle" class="furniture" type="box" pos="0 0 0.024" size="0.028 0.007 0.011"
          material="knob_black" mass="0.01" condim="4" friction="1.2 0.02 0.001"/>
        <geom class="furniture" type="box" pos="0.018 0 0.0352" size="0.008 0.002 0.0003" material="knob_mark"
          contype="0" conaffinity="0" mass="0"/>
      </body>
    </body>

    <body name="pitcher" pos="0.27 -0.21 0.75" quat="0.7071068 0 0 0.7071068">
      <freejoint name="pitcher"/>
      <geom name="pitcher_body" class="prop" type="cylinder" pos="0 0 0.075" size="0.042 0.075" material="glass"
        density="350"/>
      <geom name="pitcher_water" class="liquid" type="cylinder" pos="0 0 0.05" size="0.039 0.048" material="water"/>
      <geom class="prop" type="box" pos="0.045 0 0.145" size="0.012 0.012 0.006" euler="0 -0.4 0" material="glass"
        density="300"/>
      <geom name="pitcher_handle" class="prop" type="box" pos="-0.064 0 0.085" size="0.006 0.011 0.042"
        material="glass" density="300"/>
      <geom class="prop" type="box" pos="-0.052 0 0.124" size="0.011 0.011 0.004" material="glass" density="300"/>
      <geom class="prop" type="box" pos="-0.052 0 0.046" size="0.011 0.011 0.004" material="glass" density="300"/>
    </body>

    <body name="cup" pos="0.36 0 0.75" quat="0.7071068 0 0 -0.7071068">
      <freejoint name="cup"/>
      <geom name="cup_bottom" class="prop" type="cylinder" pos="0 0 0.002" size="0.045 0.002" material="porcelain"
        density="2000"/>
      <geom type="box" pos="0.0425 0.0000 0.0405" size="0.0025 0.0088 0.0365" euler="0 0 0.0000" material="porcelain" class="prop" density="1500"/>
      <geom type="box" pos="0.0393 0.0163 0.0405" size="0.0025 0.0088 0.0365" euler="0 0 0.3927" material="porcelain" class="prop" density="1500"/>
      <geom type="box" pos="0.0301 0.0301 0.0405" size="0.0025 0.0088 0.0365" euler="0 0 0.7854" material="porcelain" class="prop" density="1500"/>
      <geom type="box" pos="0.0163 0.0393 0.0405" size="0.0025 0.0088 0.0365" euler="0 0 1.1781" material="porcelain" class="prop" density="1500"/>
      <geom type="box" pos="0.0000 0.0425 0.0405" size="0.0025 0.0088 0.0365" euler="0 0 1.5708" material="porcelain" class="prop" density="1500"/>
      <geom type="box" pos="-0.0163 0.0393 0.0405" size="0.0025 0.0088 0.0365" euler="0 0 1.9635" material="porcelain" class="prop" density="1500"/>
      <geom type="box" pos="-0.0301 0.0301 0.0405" size="0.0025 0.0088 0.0365" euler="0 0 2.3562" material="porcelain" class="prop" density="1500"/>
      <geom type="box" pos="-0.0393 0.0163 0.0405" size="0.0025 0.0088 0.0365" euler="0 0 2.7489" material="porcelain" class="prop" density="1500"/>
      <geom type="box" pos="-0.0425 0.0000 0.0405" size="0.0025 0.0088 0.0365" euler="0 0 3.1416" material="porcelain" class="prop" density="1500"/>
      <geom type="box" pos="-0.0393 -0.0163 0.0405" size="0.0025 0.0088 0.0365" euler="0 0 3.5343" material="porcelain" class="prop" density="1500"/>
      <geom type="box" pos="-0.0301 -0.0301 0.0405" size="0.0025 0.0088 0.0365" euler="0 0 3.9270" material="porcelain" class="prop" density="1500"/>
      <geom type="box" pos="-0.0163 -0.0393 0.0405" size="0.0025 0.0088 0.0365" euler="0 0 4.3197" material="porcelain" class="prop" density="1500"/>
      <geom type="box" pos="-0.0000 -0.0425 0.0405" size="0.0025 0.0088 0.0365" euler="0 0 4.7124" material="porcelain" class="prop" density="1500"/>
      <geom type="box" pos="0.0163 -0.0393 0.0405" size="0.0025 0.0088 0.0365" euler="0 0 5.1051" material="porcelain" class="prop" density="1500"/>
      <geom type="box" pos="0.0301 -0.0301 0.0405" size="0.0025 0.0088 0.0365" euler="0 0 5.4978" material="porcelain" class="prop" density="1500"/>
      <geom type="box" pos="0.0393 -0.0163 0.0405" size="0.0025 0.0088 0.0365" euler="0 0 5.8905" material="porcelain" class="prop" density="1500"/>
      <geom name="cup_handle" class="prop" type="box" pos="-0.058 0 0.042" size="0.004 0.006 0.02"
        material="porcelain" density="1500"/>
      <geom class="prop" type="box" pos="-0.0495 0 0.062" size="0.0055 0.006 0.003" material="porcelain" density="1500"/>
      <geom class="prop" type="box" pos="-0.0495 0 0.022" size="0.0055 0.006 0.003" material="porcelain" density="1500"/>
      <geom name="cup_liquid" class="liquid" type="cylinder" pos="0 0 0.003" size="0.039 0.0005" material="water"/>
      <geom name="cup_sugar" class="liquid" type="cylinder" pos="0 0 0.0045" size="0.02 0.0008" material="sugar"
        rgba="0.98 0.98 0.97 0"/>
      <geom name="pour_stream" class="liquid" type="cylinder" pos="0 0 0.1" size="0.004 0.01" rgba="0.35 0.6 0.9 0"/>
    </body>

    <body name="sugar_bowl" pos="0.38 0.2 0.75">
      <freejoint name="sugar_bowl"/>
      <geom name="sugar_bowl_bottom" class="prop" type="cylinder" pos="0 0 0.002" size="0.047 0.002"
        material="blue_glaze" density="2000"/>
      <geom type="box" pos="0.0440 0.0000 0.026" size="0.003 0.0095 0.022" euler="0 0 0.0000" material="blue_glaze" class="prop" density="1500"/>
      <geom type="box" pos="0.0407 0.0168 0.026" size="0.003 0.0095 0.022" euler="0 0 0.3927" material="blue_glaze" class="prop" density="1500"/>
      <geom type="box" pos="0.0311 0.0311 0.026" size="0.003 0.0095 0.022" euler="0 0 0.7854" material="blue_glaze" class="prop" density="1500"/>
      <geom type="box" pos="0.0168 0.0407 0.026" size="0.003 0.0095 0.022" euler="0 0 1.1781" material="blue_glaze" class="prop" density="1500"/>
      <geom type="box" pos="0.0000 0.0440 0.026" size="0.003 0.0095 0.022" euler="0 0 1.5708" material="blue_glaze" class="prop" density="1500"/>
      <geom type="box" pos="-0.0168 0.0407 0.026" size="0.003 0.0095 0.022" euler="0 0 1.9635" material="blue_glaze" class="prop" density="1500"/>
      <geom type="box" pos="-0.0311 0.0311 0.026" size="0.003 0.0095 0.022" euler="0 0 2.3562" material="blue_glaze" class="prop" density="1500"/>
      <geom type="box" pos="-0.0407 0.0168 0.026" size="0.003 0.0095 0.022" euler="0 0 2.7489" material="blue_glaze" class="prop" density="1500"/>
      <geom type="box" pos="-0.0440 0.0000 0.026" size="0.003 0.0095 0.022" euler="0 0 3.1416" material="blue_glaze" class="prop" density="1500"/>
      <geom type="box" pos="-0.0407 -0.0168 0.026" size="0.003 0.0095 0.022" euler="0 0 3.5343" material="blue_glaze" class="prop" density="1500"/>
      <geom type="box" pos="-0.0311 -0.0311 0.026" size="0.003 0.0095 0.022" euler="0 0 3.9270" material="blue_glaze" class="prop" density="1500"/>
      <geom type="box" pos="-0.0168 -0.0407 0.026" size="0.003 0.0095 0.022" euler="0 0 4.3197" material="blue_glaze" class="prop" density="1500"/>
      <geom type="box" pos="-0.0000 -0.0440 0.026" size="0.003 0.0095 0.022" euler="0 0 4.7124" material="blue_glaze" class="prop" density="1500"/>
      <geom type="box" pos="0.0168 -0.0407 0.026" size="0.003 0.0095 0.022" euler="0 0 5.1051" material="blue_glaze" class="prop" density="1500"/>
      <geom type="box" pos="0.0311 -0.0311 0.026" size="0.003 0.0095 0.022" euler="0 0 5.4978" material="blue_glaze" class="prop" density="1500"/>
      <geom type="box" pos="0.0407 -0.0168 0.026" size="0.003 0.0095 0.022" euler="0 0 5.8905" material="blue_glaze" class="prop" density="1500"/>
      <geom name="sugar" class="liquid" type="cylinder" pos="0 0 0.016" size="0.041 0.012" material="sugar"/>
    </body>

    <body name="spoon" pos="0.54 0.23 0.75" quat="0.7071068 0 0 0.7071068">
      <freejoint name="spoon"/>
      <geom name="spoon_handle" class="prop" type="box" pos="-0.025 0 0.006" size="0.06 0.008 0.006"
        material="silver" density="2000"/>
      <geom name="spoon_head" class="prop" type="cylinder" pos="0.058 0 0.005" size="0.026 0.005" material="silver"
        density="2000"/>
      <geom name="spoon_sugar" class="liquid" type="ellipsoid" pos="0.058 0 0.011" size="0.018 0.018 0.005"
        material="sugar" rgba="0.98 0.98 0.97 0"/>
    </body>

    <body name="milk_jug" pos="0.24 0.13 0.75">
      <freejoint name="milk_jug"/>
      <geom name="milk_jug_body" class="prop" type="cylinder" pos="0 0 0.05" size="0.03 0.05" material="milk_jug"
        density="900"/>
      <geom class="prop" type="cylinder" pos="0 0 0.075" size="0.0305 0.006" material="milk_band" contype="0"
        conaffinity="0" density="0"/>
      <geom class="prop" type="box" pos="0.032 0 0.094" size="0.009 0.009 0.004" euler="0 -0.5 0"
        material="milk_jug" density="900"/>
      <geom name="milk_jug_handle" class="prop" type="box" pos="-0.046 0 0.055" size="0.005 0.009 0.028"
        material="milk_jug" density="900"/>
      <geom class="prop" type="box" pos="-0.037 0 0.08" size="0.008 0.009 0.003" material="milk_jug" density="900"/>
      <geom class="prop" type="box" pos="-0.037 0 0.03" size="0.008 0.009 0.003" material="milk_jug" density="900"/>
    </body>

    <body name="teabag" pos="0.52 0.06 0.75">
      <freejoint name="teabag"/>
      <geom name="teabag_bag" class="prop" type="box" pos="0 0 0.011" size="0.029 0.023 0.011"
        material="teabag_paper" density="400"/>
      <!-- String and tag only show: in the cup they hang over the rim instead of propping the bag up. -->
      <geom class="prop" type="box" pos="0.05 0 0.0008" size="0.021 0.0008 0.0008" material="string"
        contype="0" conaffinity="0" density="0"/>
      <geom name="teabag_tag" class="prop" type="box" pos="0.088 0 0.0015" size="0.017 0.014 0.0015"
        material="teabag_tag" contype="0" conaffinity="0" density="0"/>
    </body>

    <!-- The robot, last so that its bodies, joints and actuators follow the scene's. -->
    <frame pos="0 0 0.75">  <!-- at robot_mount -->
      <attach model="yumi" body="torso" prefix="yumi/"/>
    </frame>
  </worldbody>
</mujoco>
