# upstream-format (OpenRAL "0.2") test case, written for openral-cfg: a holonomic base
# (x, y, yaw) carrying a two-joint arm mounted through assets.urdf.root_frame.
name: "up_root_frame_unused"
embodiment_kind: "mobile_manipulator"
base_frame: "base_link"
footprint_radius: 0.3
footprint_polygon: [[0.2, 0.15], [-0.2, 0.15], [-0.2, -0.15], [0.2, -0.15]]
base_kinematics: "omni"
base_joints: ["base_x", "base_y", "base_yaw"]
assets:
  urdf:
    ref: "rd:up_arm_description"
    root_frame: "arm_base"
    base_to_root_xyz_rpy: [0.1, 0.0, 0.4, 0.0, 0.0, 1.5707963268]
joints:
  - name: "base_x"
    joint_type: "prismatic"
    parent_link: "world"
    child_link: "base_x_link"
    axis_xyz: [1, 0, 0]
    position_limits: [-10.0, 10.0]
    velocity_limit: 1.0
    role: "base"
    sim_joint_name: "mobilebase0_joint_mobile_forward"
  - name: "base_y"
    joint_type: "prismatic"
    parent_link: "base_x_link"
    child_link: "base_y_link"
    axis_xyz: [0, 1, 0]
    position_limits: [-10.0, 10.0]
    velocity_limit: 1.0
    role: "base"
    sim_joint_name: "mobilebase0_joint_mobile_side"
  - name: "base_yaw"
    joint_type: "continuous"
    parent_link: "base_y_link"
    child_link: "base_link"
    velocity_limit: 1.5
    role: "base"
  - name: "joint1"
    joint_type: "revolute"
    parent_link: "base_link"
    child_link: "link1"
    origin_xyz: [0, 0, 0.1]
    position_limits: [-2.5, 2.5]
    velocity_limit: 2.0
    role: "arm"
  - name: "joint2"
    joint_type: "revolute"
    parent_link: "link1"
    child_link: "link2"
    origin_xyz: [0, 0, 0.3]
    origin_rpy: [1.5707963268, 0, 0]
    position_limits: [-1.6, 1.6]
    velocity_limit: 2.0
    role: "arm"
  - name: "hand_joint"
    joint_type: "fixed"
    parent_link: "link2"
    child_link: "hand"
    origin_xyz: [0, 0.25, 0]
capabilities:
  locomotion: ["wheeled"]
  has_vision: true
  has_lidar: true
safety:
  max_base_linear_speed_m_s: 1.0
sensors:
  - name: "front_camera"
    modality: "rgb"
    frame_id: "front_camera_optical_frame"
    parent_frame: "base_link"
    rate_hz: 20.0
    intrinsics: {width: 256, height: 256, fx: 221.7025, fy: 221.7025, cx: 128.0, cy: 128.0}
    encoding: "rgb8"
    fov_v_deg: 60.0
    metadata: {mjcf_camera: "front"}
  - name: "hand_camera"
    modality: "rgb"
    frame_id: "hand"
    rate_hz: 20.0
    intrinsics: {width: 256, height: 256, fx: 221.7025, fy: 221.7025, cx: 128.0, cy: 128.0}
  - name: "base_scan"
    modality: "lidar_2d"
    frame_id: "base_link"
    rate_hz: 10.0
    n_channels: 360
    range_min_m: 0.2
    range_max_m: 10.0
  - name: "front_depth"
    modality: "depth"
    frame_id: "front_depth_optical_frame"
    parent_frame: "base_link"
    rate_hz: 5.0
    intrinsics: {width: 128, height: 128, fx: 110.851, fy: 110.851, cx: 64.0, cy: 64.0}
    encoding: "32FC1"
    range_min_m: 0.3
    range_max_m: 5.0
    metadata: {mjcf_camera: "front_depth"}
collision_geometry:
  - link_name: "link1"
    shape: {shape: "capsule", radius_m: 0.04, length_m: 0.3}
    origin_xyz_rpy: [0.0, 0.0, 0.15, 0.0, 0.0, 0.0]
  - link_name: "link2"
    shape: {shape: "capsule", radius_m: 0.035, length_m: 0.25}
    origin_xyz_rpy: [0.0, 0.125, 0.0, -1.5707963268, 0.0, 0.0]
allowed_collision_pairs:
  - [link1, link2]
schema_version: '0.2'
