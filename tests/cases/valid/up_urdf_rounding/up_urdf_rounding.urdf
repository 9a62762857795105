<?xml version="1.0"?>
<!-- openral-cfg test URDF: a two-joint arm whose numbers are printed with more digits than
     its robot.yaml prints them (limits to 0.1 mrad, an origin to 0.01 mm, rpy in full). -->
<robot name="up_urdf_rounding">
  <link name="base_link"/>
  <link name="link1"/>
  <link name="link2"/>
  <link name="hand"/>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0.333" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8798" upper="2.8798" velocity="3.14159" effort="87"/>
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
