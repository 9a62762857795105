# yaml-language-server: $schema=../../schemas/robot.schema.json
# panda_mobile: holonomic mobile base with a mast and a Franka Panda arm (MuJoCo model:
# panda_mobile.xml). Link frames equal the MJCF body frames: base_link = mobilebase0_base,
# panda_linkN = robot0_linkN, panda_link8 = robot0_link8, panda_hand = robot0_hand,
# panda_leftfinger/rightfinger = gripper0_leftfinger/rightfinger.
# The three role-base joints move base_link relative to mobilebase0_origin, the MJCF
# root that the scene places at its start pose; odom is the MuJoCo world (DESIGN §4), so
# odom -> base_link is the start pose composed with these joints. They are not part of
# the base_link-rooted tree.
# The gripper strokes 50 mm per finger (10 cm between the pads; the Franka hand opens
# 8 cm, which no 8 cm mug or apple fits between): a wider-stroke two-finger gripper.
schema_version: 1
name: panda_mobile
embodiment_kind: mobile_manipulator
base_frame: base_link
odom_frame: odom
map_frame: map
joints:
  - name: mobilebase0_joint_mobile_forward
    joint_type: prismatic
    parent_link: mobilebase0_origin
    child_link: mobilebase0_x
    axis_xyz: [1.0, 0.0, 0.0]
    position_limits: [-10.0, 10.0]
    velocity_limit: 1.0
    effort_limit: 3000.0
    role: base
    sim_joint_name: mobilebase0_joint_mobile_forward
  - name: mobilebase0_joint_mobile_side
    joint_type: prismatic
    parent_link: mobilebase0_x
    child_link: mobilebase0_y
    axis_xyz: [0.0, 1.0, 0.0]
    position_limits: [-10.0, 10.0]
    velocity_limit: 1.0
    effort_limit: 3000.0
    role: base
    sim_joint_name: mobilebase0_joint_mobile_side
  - name: mobilebase0_joint_mobile_yaw
    joint_type: continuous
    parent_link: mobilebase0_y
    child_link: base_link
    axis_xyz: [0.0, 0.0, 1.0]
    velocity_limit: 1.5
    effort_limit: 1500.0
    role: base
    sim_joint_name: mobilebase0_joint_mobile_yaw
  - name: mobilebase0_support_joint
    joint_type: fixed
    parent_link: base_link
    child_link: mobilebase0_support
    origin_xyz: [0.0, 0.0, 0.3]
  - name: mobilebase0_column_joint
    joint_type: fixed
    parent_link: mobilebase0_support
    child_link: mobilebase0_column
    origin_xyz: [0.1, 0.0, 0.0]
  - name: panda_link0_joint
    joint_type: fixed
    parent_link: mobilebase0_column
    child_link: panda_link0
    origin_xyz: [0.0, 0.0, 0.143]
  - name: panda_joint1
    joint_type: revolute
    parent_link: panda_link0
    child_link: panda_link1
    origin_xyz: [0.0, 0.0, 0.333]
    axis_xyz: [0.0, 0.0, 1.0]
    position_limits: [-2.8973, 2.8973]
    velocity_limit: 2.175
    effort_limit: 87.0
    role: arm
    sim_joint_name: robot0_joint1
  - name: panda_joint2
    joint_type: revolute
    parent_link: panda_link1
    child_link: panda_link2
    origin_rpy: [-1.5707963268, 0.0, 0.0]
    axis_xyz: [0.0, 0.0, 1.0]
    position_limits: [-1.7628, 1.7628]
    velocity_limit: 2.175
    effort_limit: 87.0
    role: arm
    sim_joint_name: robot0_joint2
  - name: panda_joint3
    joint_type: revolute
    parent_link: panda_link2
    child_link: panda_link3
    origin_xyz: [0.0, -0.316, 0.0]
    origin_rpy: [1.5707963268, 0.0, 0.0]
    axis_xyz: [0.0, 0.0, 1.0]
    position_limits: [-2.8973, 2.8973]
    velocity_limit: 2.175
    effort_limit: 87.0
    role: arm
    sim_joint_name: robot0_joint3
  - name: panda_joint4
    joint_type: revolute
    parent_link: panda_link3
    child_link: panda_link4
    origin_xyz: [0.0825, 0.0, 0.0]
    origin_rpy: [1.5707963268, 0.0, 0.0]
    axis_xyz: [0.0, 0.0, 1.0]
    position_limits: [-3.0718, -0.0698]
    velocity_limit: 2.175
    effort_limit: 87.0
    role: arm
    sim_joint_name: robot0_joint4
  - name: panda_joint5
    joint_type: revolute
    parent_link: panda_link4
    child_link: panda_link5
    origin_xyz: [-0.0825, 0.384, 0.0]
    origin_rpy: [-1.5707963268, 0.0, 0.0]
    axis_xyz: [0.0, 0.0, 1.0]
    position_limits: [-2.8973, 2.8973]
    velocity_limit: 2.61
    effort_limit: 12.0
    role: arm
    sim_joint_name: robot0_joint5
  - name: panda_joint6
    joint_type: revolute
    parent_link: panda_link5
    child_link: panda_link6
    origin_rpy: [1.5707963268, 0.0, 0.0]
    axis_xyz: [0.0, 0.0, 1.0]
    position_limits: [-0.0175, 3.7525]
    velocity_limit: 2.61
    effort_limit: 12.0
    role: arm
    sim_joint_name: robot0_joint6
  - name: panda_joint7
    joint_type: revolute
    parent_link: panda_link6
    child_link: panda_link7
    origin_xyz: [0.088, 0.0, 0.0]
    origin_rpy: [1.5707963268, 0.0, 0.0]
    axis_xyz: [0.0, 0.0, 1.0]
    position_limits: [-2.8973, 2.8973]
    velocity_limit: 2.61
    effort_limit: 12.0
    role: arm
    sim_joint_name: robot0_joint7
  - name: panda_joint8
    joint_type: fixed
    parent_link: panda_link7
    child_link: panda_link8
    origin_xyz: [0.0, 0.0, 0.107]
  - name: panda_hand_joint
    joint_type: fixed
    parent_link: panda_link8
    child_link: panda_hand
    origin_rpy: [0.0, 0.0, -0.7853981634]
  - name: panda_finger_joint1
    joint_type: prismatic
    parent_link: panda_hand
    child_link: panda_leftfinger
    origin_xyz: [0.0, 0.0, 0.0584]
    axis_xyz: [0.0, 1.0, 0.0]
    position_limits: [0.0, 0.05]
    velocity_limit: 0.2
    effort_limit: 70.0
    role: gripper
    sim_joint_name: gripper0_right_finger_joint1
  - name: panda_finger_joint2
    joint_type: prismatic
    parent_link: panda_hand
    child_link: panda_rightfinger
    origin_xyz: [0.0, 0.0, 0.0584]
    axis_xyz: [0.0, -1.0, 0.0]
    position_limits: [0.0, 0.05]
    velocity_limit: 0.2
    effort_limit: 70.0
    role: gripper
    sim_joint_name: gripper0_right_finger_joint2
sensors:
  - name: agentview_left
    modality: rgb
    frame_id: agentview_left_optical_frame
    parent_frame: base_link
    rate_hz: 10.0
    intrinsics: {width: 320, height: 240, fx: 207.8461, fy: 207.8461, cx: 160.0, cy: 120.0}
    encoding: rgb8
    metadata: {mjcf_camera: robot0_agentview_left}
  - name: agentview_right
    modality: rgb
    frame_id: agentview_right_optical_frame
    parent_frame: base_link
    rate_hz: 10.0
    intrinsics: {width: 320, height: 240, fx: 207.8461, fy: 207.8461, cx: 160.0, cy: 120.0}
    encoding: rgb8
    metadata: {mjcf_camera: robot0_agentview_right}
  - name: wrist
    modality: rgb
    frame_id: panda_hand
    rate_hz: 10.0
    intrinsics: {width: 320, height: 240, fx: 156.3870, fy: 156.3870, cx: 160.0, cy: 120.0}
    encoding: rgb8
    metadata: {mjcf_camera: robot0_eye_in_hand}
  - name: front_depth
    modality: depth
    frame_id: front_depth_optical_frame
    parent_frame: base_link
    rate_hz: 5.0
    intrinsics: {width: 160, height: 120, fx: 108.2429, fy: 108.2429, cx: 80.0, cy: 60.0}
    encoding: 32FC1
    range_min_m: 0.3
    range_max_m: 5.0
    metadata: {mjcf_camera: robot0_front_depth}
collision_geometry:
  - link_name: panda_link1
    shape: {shape: capsule, radius_m: 0.075, length_m: 0.19}
    origin_xyz_rpy: [0.0, 0.0, -0.2, 0.0, 0.0, 0.0]
  - link_name: panda_link2
    shape: {shape: capsule, radius_m: 0.075, length_m: 0.19}
    origin_xyz_rpy: [0.0, 0.0, 0.0, 0.0, 1.5707963268, -1.5707963268]
  - link_name: panda_link3
    shape: {shape: capsule, radius_m: 0.075, length_m: 0.17}
    origin_xyz_rpy: [0.0, 0.0, -0.17, 0.0, 0.0, 0.0]
  - link_name: panda_link3  # the elbow between joint 3 and joint 4
    shape: {shape: capsule, radius_m: 0.065, length_m: 0.0825}
    origin_xyz_rpy: [0.0, 0.0, 0.0, 0.0, 1.5707963268, 0.0]
  - link_name: panda_link4
    shape: {shape: capsule, radius_m: 0.075, length_m: 0.1456236588}
    origin_xyz_rpy: [0.0, 0.0, 0.0, 0.0, 1.5707963268, 2.1730836729]
  - link_name: panda_link5
    shape: {shape: capsule, radius_m: 0.07, length_m: 0.25}
    origin_xyz_rpy: [0.0, 0.02, -0.27, 0.0, 0.0, 0.0]
  - link_name: panda_link5  # the forearm's lower housing, offset 7 cm from its axis
    shape: {shape: capsule, radius_m: 0.05, length_m: 0.13}
    origin_xyz_rpy: [0.0, 0.07, -0.23, 0.0, 0.0, 0.0]
  - link_name: panda_link6
    shape: {shape: capsule, radius_m: 0.07, length_m: 0.088}
    origin_xyz_rpy: [0.0, 0.0, -0.02, 0.0, 1.5707963268, 0.0]
  - link_name: panda_link7
    shape: {shape: capsule, radius_m: 0.08, length_m: 0.17}
    origin_xyz_rpy: [0.0, 0.0, -0.04, 0.0, 0.0, 0.0]
  - link_name: panda_hand  # the hand's box (5 x 19 x 6 cm), along the fingers' travel
    shape: {shape: capsule, radius_m: 0.0445, length_m: 0.15}
    origin_xyz_rpy: [0.0, -0.075, 0.03, -1.5707963268, 0.0, 0.0]
  - link_name: panda_leftfinger  # the finger's box; it slides with the finger joint
    shape: {shape: capsule, radius_m: 0.016, length_m: 0.044}
    origin_xyz_rpy: [0.0, 0.01, 0.005, 0.0, 0.0, 0.0]
  - link_name: panda_rightfinger
    shape: {shape: capsule, radius_m: 0.016, length_m: 0.044}
    origin_xyz_rpy: [0.0, -0.01, 0.005, 0.0, 0.0, 0.0]
allowed_collision_pairs:
  - [panda_link1, panda_link2]
  - [panda_link2, panda_link3]
  - [panda_link3, panda_link4]
  - [panda_link4, panda_link5]
  - [panda_link5, panda_link6]
  - [panda_link6, panda_link7]
  - [panda_link1, panda_link3]
  - [panda_link2, panda_link4]
  - [panda_link3, panda_link5]
  - [panda_link5, panda_link7]
  # The hand is one rigid body with link7 (fixed joints through link8): its capsule and
  # link7's always overlap. Each finger slides along the hand's y axis only, so its pose
  # against that rigid body is set by its own joint (bounded by the envelope) and its
  # capsule overlaps the hand's and link7's at every stroke. The two fingers travel
  # toward each other on that one axis: closing on nothing brings their pads together
  # by design. Every other pair with the hand or a finger stays checked (link1-link6).
  - [panda_link7, panda_hand]
  - [panda_hand, panda_leftfinger]
  - [panda_hand, panda_rightfinger]
  - [panda_link7, panda_leftfinger]
  - [panda_link7, panda_rightfinger]
  - [panda_leftfinger, panda_rightfinger]
safety:
  max_joint_speed_factor: 0.5
  world_voxel_margin_m: 0.02
  world_voxel_max_cells: 262144
  world_voxel_deadline_s: 1.0
sim:
  mjcf: panda_mobile.xml
  base_body: mobilebase0_base
  home_joint_positions:
    panda_joint1: 0.0
    panda_joint2: -0.785
    panda_joint3: 0.0
    panda_joint4: -2.356
    panda_joint5: 0.0
    panda_joint6: 1.571
    panda_joint7: 0.785
    panda_finger_joint1: 0.04
    panda_finger_joint2: 0.04
