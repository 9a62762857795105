# test case invalid/link_unreachable: findings in expected.txt
# tiny_arm: the reference valid description the invalid cases are edited from.
schema_version: 1
name: tiny_arm
embodiment_kind: fixed_manipulator
base_frame: base_link
joints:
  - name: joint1
    joint_type: revolute
    parent_link: link2
    child_link: link1
    origin_xyz: [0.0, 0.0, 0.1]
    axis_xyz: [0.0, 0.0, 1.0]
    position_limits: [-2.0, 2.0]
    velocity_limit: 1.0
    role: arm
    sim_joint_name: j1
  - name: joint2
    joint_type: revolute
    parent_link: link1
    child_link: link2
    origin_xyz: [0.0, 0.0, 0.3]
    origin_rpy: [1.5707963268, 0.0, 0.0]
    axis_xyz: [0.0, 0.0, 1.0]
    position_limits: [-1.5, 1.5]
    velocity_limit: 1.0
    role: arm
    sim_joint_name: j2
  - name: tool_joint
    joint_type: fixed
    parent_link: link2
    child_link: tool
    origin_xyz: [0.0, 0.2, 0.0]
sensors:
  - name: front_camera
    modality: rgb
    frame_id: front_camera_optical_frame
    parent_frame: base_link
    rate_hz: 30.0
    intrinsics:
      width: 640
      height: 480
      fx: 579.4113
      fy: 579.4113
      cx: 320.0
      cy: 240.0
    encoding: rgb8
    metadata:
      mjcf_camera: front
  - name: front_depth
    modality: depth
    frame_id: front_depth_optical_frame
    parent_frame: base_link
    rate_hz: 10.0
    intrinsics: {width: 320, height: 240, fx: 289.7056, fy: 289.7056, cx: 160.0, cy: 120.0}
    encoding: 32FC1
    range_min_m: 0.1
    range_max_m: 5.0
    metadata: {mjcf_camera: depth_cam}
collision_geometry:
  - link_name: link1
    shape: {shape: capsule, radius_m: 0.03, length_m: 0.3}
  - link_name: link2
    shape: {shape: sphere, radius_m: 0.05}
allowed_collision_pairs:
  - [link1, link2]
sim:
  mjcf: tiny_arm.xml
  base_body: base
  home_joint_positions: {joint1: 0.0, joint2: 0.5}
