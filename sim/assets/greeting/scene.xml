<!--
  The greeting scene: the NAO-like robot (sim/assets/nao/nao.xml, included) stands on a low table
  in a corner of a room and greets a child seated in front of it. Loaded alone (python -m
  mujoco.viewer sim/assets/greeting/scene.xml) it is the room and the robot in the nominal light;
  sim/tasks/greeting/scene.py loads it, draws the ceiling light and the child's place from a seed,
  and attaches the child (sim/assets/participant/participant.xml, recoloured and scaled in code)
  at the frame participant_seat with the prefix "participant_".

  World frame: z up, origin on the floor under the robot's table; the robot faces +x, towards the
  child. The table is 0.36 m high (sim.tasks.greeting.scene.TABLE_HEIGHT_M), which puts NAO's top
  camera level with a seated child's eyes; NAO's soles float 2 mm above its top. The back wall
  (behind the child, x = 2.1) is what the head camera sees; the side and front walls close the
  corner for the side camera and the light.

  Room geoms have MuJoCo's default class (group 0, they collide); the robot's keep its own classes,
  visual (group 2, no contact) and collision (group 3). The room's names: floor, back_wall,
  side_wall, front_wall, table_top, ceiling_light, fill_light, side and depth (cameras), participant_seat.
-->
<mujoco model="greeting">
  <include file="../nao/nao.xml"/>

  <compiler angle="radian" autolimits="true"/>

  <statistic center="0.5 0 0.7" extent="1.5"/>

  <visual>
    <global offwidth="1280" offheight="960"/>
    <headlight ambient="0.25 0.25 0.25" diffuse="0.35 0.35 0.35" specular="0 0 0"/>
    <quality shadowsize="8192"/>
  </visual>

  <asset>
    <texture name="floor_tiles" type="2d" builtin="checker" rgb1="0.55 0.47 0.38" rgb2="0.5 0.42 0.34"
      width="512" height="512" mark="edge" markrgb="0.42 0.35 0.28"/>
    <texture name="wall_paint" type="2d" builtin="flat" rgb1="0.82 0.85 0.8" rgb2="0.82 0.85 0.8"
      width="256" height="256" mark="random" markrgb="0.75 0.78 0.73" random="0.05"/>
    <material name="floor" texture="floor_tiles" texrepeat="8 8" reflectance="0.05"/>
    <material name="wall" texture="wall_paint" texrepeat="4 4"/>
    <material name="table" rgba="0.92 0.9 0.86 1" specular="0.3"/>
    <material name="table_leg" rgba="0.35 0.35 0.38 1"/>
  </asset>

  <worldbody>
    <!-- A room 6 m square with walls 2.6 m high. -->
    <geom name="floor" type="plane" size="3 3 0.05" material="floor"/>
    <geom name="back_wall" type="box" size="0.05 3 1.3" pos="2.15 0 1.3" material="wall"/>
    <geom name="side_wall" type="box" size="3 0.05 1.3" pos="0 -1.8 1.3" material="wall"/>
    <geom name="front_wall" type="box" size="0.05 3 1.3" pos="-1.6 0 1.3" material="wall"/>

    <!-- The robot's table: top surface at z = 0.36; legs 0.33 m long (half 0.165, written as the
         double that 0.33 / 2 computes to). -->
    <geom name="table_top" type="box" size="0.22 0.3 0.015" pos="0.02 0 0.345" material="table"/>
    <geom type="cylinder" size="0.02 0.16499999999999998" pos="-0.17 -0.27 0.16499999999999998"
      material="table_leg"/>
    <geom type="cylinder" size="0.02 0.16499999999999998" pos="-0.17 0.27 0.16499999999999998"
      material="table_leg"/>
    <geom type="cylinder" size="0.02 0.16499999999999998" pos="0.21 -0.27 0.16499999999999998"
      material="table_leg"/>
    <geom type="cylinder" size="0.02 0.16499999999999998" pos="0.21 0.27 0.16499999999999998"
      material="table_leg"/>

    <!-- Lights: the layout moves the ceiling light in x and y and draws its diffuse and ambient
         intensity (sim.tasks.greeting.scene.GreetingLayout); these are the nominal values. -->
    <light name="ceiling_light" type="spot" pos="0.5 0.6 2.5" dir="0 -0.25 -1" diffuse="0.7 0.7 0.7"
      ambient="0.15 0.15 0.15" specular="0.2 0.2 0.2" cutoff="55" exponent="1" castshadow="true"/>
    <light name="fill_light" type="directional" pos="-1 1 2" dir="0.6 -0.4 -0.7" diffuse="0.25 0.25 0.25"
      ambient="0 0 0" specular="0 0 0" castshadow="false"/>

    <!-- From (0.55, 1.6, 1.05), beside the pair, looking at (0.55, 0, 0.6) between them. -->
    <camera name="side" pos="0.55 1.6 1.05" xyaxes="-1 0 0 0 -0.45 1.6" fovy="50"/>

    <!-- The depth camera to the left of the robot, as in the DRQN study (+y is the robot's left):
         from (0.05, 0.45, 0.72) looking at (1, 0, 0.62), the seated child's head and chest. -->
    <camera name="depth" pos="0.05 0.45 0.72" xyaxes="-0.4281 -0.9037 0 0.0856 -0.0405 0.9955" fovy="50"/>

    <!-- Where the participant's chair stands: on the floor 1 m in front of the robot, facing it.
         The layout moves and turns it (distance, lateral offset, yaw). -->
    <frame name="participant_seat" pos="1 0 0" euler="0 0 -3.141592653589793"/>
  </worldbody>
</mujoco>
