<?xml version="1.0"?>
<!-- openral-cfg test URDF: the limits a vendored URDF states more conservatively than a
     datasheet (joint1: +-2 rad, 9 rad/s). -->
<robot name="up_urdf_judged">
  <link name="base_link"/>
  <link name="link1"/>
  <link name="link2"/>
  <link name="hand"/>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0.333" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" velocity="9" effort="87"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.0825 0 0.31605" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.7628" upper="1.7628" velocity="2.17500" effort="87"/>
  </joint>
  <joint name="slide" type="prismatic">
    <parent link="link2"/>
    <child link="hand"/>
    <origin xyz="0 0.107 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="0.19996" velocity="0.14996" effort="119.96"/>
  </joint>
</robot>
