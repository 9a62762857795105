<!-- tiny_mobile: a planar base with a lift and a pan head, hand-written for the lint test cases. -->
<mujoco model="tiny_mobile">
  <worldbody>
    <body name="chassis" pos="0 0 0.1">
      <joint name="base_x" type="slide" axis="1 0 0"/>
      <joint name="base_y" type="slide" axis="0 1 0"/>
      <joint name="base_yaw" type="hinge" axis="0 0 1"/>
      <geom type="box" size="0.3 0.2 0.1"/>
      <body name="lift_body" pos="0.1 0 0.2">
        <joint name="lift" type="slide" axis="0 0 1" range="0 0.5"/>
        <geom type="sphere" size="0.05"/>
        <body name="head_body" pos="0 0 0.3" quat="0.9238795325 0 0 0.3826834324">
          <joint name="pan" type="hinge" axis="0 0 1"/>
          <geom type="sphere" size="0.04"/>
          <camera name="head_cam" pos="0.05 0 0" xyaxes="0 -1 0 0 0 1" fovy="60"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
