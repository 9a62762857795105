# yaml-language-server: $schema=../../schemas/robot.schema.json
# franka_panda: fixed-base Franka Panda on a 0.45 m stand (MuJoCo model: franka_panda.xml).
# base_link = panda_link0 (the MJCF body panda_link0); every link frame equals the MJCF
# body of the same name.
schema_version: 1
name: franka_panda
embodiment_kind: fixed_manipulator
base_frame: base_link
odom_frame: odom
map_frame: map
joints:
  - name: panda_base_joint
    joint_type: fixed
    parent_link: base_link
    child_link: panda_link0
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
    sim_joint_name: panda_joint1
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
    sim_joint_name: panda_joint2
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
    sim_joint_name: panda_joint3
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
    sim_joint_name: panda_joint4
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
    sim_joint_name: panda_joint5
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
    sim_joint_name: panda_joint6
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
    sim_joint_name: panda_joint7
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
    position_limits: [0.0, 0.04]
    velocity_limit: 0.2
    effort_limit: 70.0
    role: gripper
    sim_joint_name: panda_finger_joint1
  - name: panda_finger_joint2
    joint_type: prismatic
    parent_link: panda_hand
    child_link: panda_rightfinger
    origin_xyz: [0.0, 0.0, 0.0584]
    axis_xyz: [0.0, -1.0, 0.0]
    position_limits: [0.0, 0.04]
    velocity_limit: 0.2
    effort_limit: 70.0
    role: gripper
    sim_joint_name: panda_finger_joint2
sensors:
  - name: top
    modality: rgb
    frame_id: top_optical_frame
    parent_frame: base_link
    rate_hz: 10.0
    intrinsics: {width: 320, height: 240, fx: 188.3623, fy: 188.3623, cx: 160.0, cy: 120.0}
    encoding: rgb8
    metadata: {mjcf_camera: top_camera}
  - name: wrist
    modality: rgb
    frame_id: panda_hand
    rate_hz: 10.0
    intrinsics: {width: 320, height: 240, fx: 156.3870, fy: 156.3870, cx: 160.0, cy: 120.0}
    encoding: rgb8
    metadata: {mjcf_camera: wrist_camera}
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
  mjcf: franka_panda.xml
  base_body: panda_link0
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
