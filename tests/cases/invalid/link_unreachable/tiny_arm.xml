<!-- tiny_arm: a two-joint arm on a fixed base, hand-written for the lint test cases. -->
<mujoco model="tiny_arm">
  <compiler angle="radian"/>
  <worldbody>
    <body name="base">
      <geom type="box" size="0.1 0.1 0.05"/>
      <camera name="front" pos="0.3 0 0.3" xyaxes="0 -1 0 0 0 1" fovy="45"/>
      <camera name="depth_cam" pos="0.3 0 0.4" xyaxes="0 -1 0 0 0 1" fovy="45"/>
      <body name="arm_link1" pos="0 0 0.1">
        <joint name="j1" type="hinge" axis="0 0 1" range="-2 2"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.3" size="0.03"/>
        <body name="arm_link2" pos="0 0 0.3" quat="0.7071067812 0.7071067812 0 0">
          <joint name="j2" type="hinge" axis="0 0 1" range="-1.5 1.5"/>
          <geom type="capsule" fromto="0 0 0 0 0.2 0" size="0.025"/>
          <body name="tool" pos="0 0.2 0">
            <camera name="wrist_cam" pos="0 0 0.05" fovy="60"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
