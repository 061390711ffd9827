<!-- A small tabletop for `make nightly` until the evaluation lands: a table,
     a box, a cylinder and a capsule under a Kinect-like camera. -->
<mujoco model="edgegrasp_demo">
  <visual>
    <global offwidth="640" offheight="480"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1=".55 .5 .45" rgb2=".5 .45 .4" width="64" height="64"/>
    <material name="wood" texture="grid" texrepeat="8 8"/>
  </asset>
  <worldbody>
    <light pos="0 0 2" dir="0 0 -1" diffuse=".8 .8 .8"/>
    <geom name="floor" type="plane" size="2 2 .1" rgba=".3 .3 .32 1"/>
    <body name="table" pos="0 0 .375">
      <geom name="table_top" type="box" size=".4 .3 .375" material="wood"/>
    </body>
    <body name="toothpaste_box" pos="0 -.08 .77">
      <freejoint/>
      <geom type="box" size=".1 .025 .02" rgba=".85 .15 .15 1" mass=".15"/>
    </body>
    <body name="jar" pos=".12 .1 .8">
      <freejoint/>
      <geom type="cylinder" size=".04 .05" rgba=".15 .35 .8 1" mass=".3"/>
    </body>
    <body name="battery" pos="-.15 .1 .765" euler="0 90 30">
      <freejoint/>
      <geom type="capsule" size=".012 .025" rgba=".2 .7 .3 1" mass=".05"/>
    </body>
    <!-- 0.7 m above the table, looking straight down: x right, y up in MuJoCo. -->
    <camera name="overhead" pos="0 0 1.45" fovy="49.1"/>
    <camera name="oblique" pos="0 -.55 1.25" xyaxes="1 0 0 0 .64 .77" fovy="49.1"/>
  </worldbody>
</mujoco>
