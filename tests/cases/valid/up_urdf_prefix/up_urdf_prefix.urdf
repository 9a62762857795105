<?xml version="1.0"?>
<!-- openral-cfg test URDF for the upstream-format cases: two revolute joints and a hand, unprefixed. -->
<robot name="up_urdf_prefix">
  <link name="base_link"/>
  <link name="link1"/>
  <link name="link2"/>
  <link name="hand"/>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" velocity="2.0" effort="10"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0.3" rpy="1.5707963268 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.6" upper="1.6" velocity="2.0" effort="10"/>
  </joint>
  <joint name="hand_joint" type="fixed">
    <parent link="link2"/>
    <child link="hand"/>
    <origin xyz="0 0.25 0" rpy="0 0 0"/>
  </joint>
</robot>
