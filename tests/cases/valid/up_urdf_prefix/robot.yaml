# upstream-format (OpenRAL "0.2") test case, written for openral-cfg: the left arm of a
# pair, whose link names all carry the prefix "left_" that the vendored URDF (generated
# without the xacro prefix) lacks, like its SRDF. One cause, one finding: OR346 lists the
# pairs, and the chain and the allowed pair (OR341) are compared through the mapping.
name: "up_urdf_prefix"
embodiment_kind: "manipulator"
base_frame: "left_base_link"
assets:
  urdf:
    ref: "file:up_urdf_prefix.urdf"
  srdf: "file:up_urdf_prefix.srdf"
joints:
  - name: "joint1"
    joint_type: "revolute"
    parent_link: "left_base_link"
    child_link: "left_link1"
    origin_xyz: [0, 0, 0.1]
    position_limits: [-2.5, 2.5]
    velocity_limit: 2.0
    effort_limit: 10.0
    role: "arm"
  - name: "joint2"
    joint_type: "revolute"
    parent_link: "left_link1"
    child_link: "left_link2"
    origin_xyz: [0, 0, 0.3]
    origin_rpy: [1.5707963268, 0, 0]
    position_limits: [-1.6, 1.6]
    velocity_limit: 2.0
    effort_limit: 10.0
    role: "arm"
  - name: "hand_joint"
    joint_type: "fixed"
    parent_link: "left_link2"
    child_link: "left_hand"
    origin_xyz: [0, 0.25, 0]
  - name: "gripper"
    joint_type: "prismatic"
    parent_link: "left_hand"
    child_link: "left_fingers"
    position_limits: [0.0, 1.0]
    velocity_limit: 0.1
    effort_limit: 20.0
    role: "gripper"
end_effectors:
  - name: "gripper"
    kind: "parallel_gripper"
    max_grip_force_n: 20.0
capabilities:
  locomotion: ["none"]
  has_vision: true
  has_lidar: false
  bimanual: false
  supported_control_modes: ["joint_position", "gripper_position"]
safety:
  max_ee_speed_m_s: 0.5
sensors:
  - name: "scene_camera"
    modality: "rgb"
    frame_id: "scene_camera_optical_frame"
    parent_frame: "left_base_link"
    rate_hz: 30.0
    intrinsics: {width: 640, height: 480, fx: 415.692, fy: 415.692, cx: 320.0, cy: 240.0}
    encoding: "rgb8"
  - name: "scene_depth"
    modality: "depth"
    frame_id: "scene_depth_optical_frame"
    parent_frame: "left_base_link"
    rate_hz: 10.0
    intrinsics: {width: 320, height: 240, fx: 207.846, fy: 207.846, cx: 160.0, cy: 120.0}
    encoding: "32FC1"
    range_min_m: 0.1
    range_max_m: 4.0
collision_geometry:
  - link_name: "left_link1"
    shape: {shape: "capsule", radius_m: 0.04, length_m: 0.3}
    origin_xyz_rpy: [0.0, 0.0, 0.15, 0.0, 0.0, 0.0]
  - link_name: "left_hand"
    shape: {radius_m: 0.05}
allowed_collision_pairs:
  - [left_link1, left_hand]
schema_version: '0.2'
