# upstream-format (OpenRAL "0.2") test case, written for openral-cfg: every number here is
# the URDF's printed with fewer digits (2.88 for 2.8798, 3.142 for 3.14159, 0.3161 for
# 0.31605, 1.5708 for pi/2, 0.2 m for 0.19996 m, 120 N for 119.96 N): no finding.
name: "up_urdf_rounding"
embodiment_kind: "manipulator"
base_frame: "base_link"
assets:
  urdf:
    ref: "file:up_urdf_rounding.urdf"
joints:
  - name: "joint1"
    joint_type: "revolute"
    parent_link: "base_link"
    child_link: "link1"
    origin_xyz: [0, 0, 0.333]
    position_limits: [-2.88, 2.88]
    velocity_limit: 3.142
    effort_limit: 87.0
    role: "arm"
  - name: "joint2"
    joint_type: "revolute"
    parent_link: "link1"
    child_link: "link2"
    origin_xyz: [0.0825, 0, 0.3161]
    origin_rpy: [-1.5708, 0, 0]
    position_limits: [-1.763, 1.763]
    velocity_limit: 2.175
    effort_limit: 87.0
    role: "arm"
  - name: "slide"
    joint_type: "prismatic"
    parent_link: "link2"
    child_link: "hand"
    origin_xyz: [0, 0.107, 0]
    origin_rpy: [1.5708, 0, 0]
    position_limits: [0.0, 0.2]
    velocity_limit: 0.15
    effort_limit: 120.0
    role: "arm"
capabilities:
  locomotion: ["none"]
  has_vision: true
  has_lidar: false
  bimanual: false
  supported_control_modes: ["joint_position"]
safety:
  max_ee_speed_m_s: 0.5
sensors:
  - name: "scene_camera"
    modality: "rgb"
    frame_id: "scene_camera_optical_frame"
    parent_frame: "base_link"
    rate_hz: 30.0
    intrinsics: {width: 640, height: 480, fx: 415.692, fy: 415.692, cx: 320.0, cy: 240.0}
    encoding: "rgb8"
  - name: "scene_depth"
    modality: "depth"
    frame_id: "scene_depth_optical_frame"
    parent_frame: "base_link"
    rate_hz: 10.0
    intrinsics: {width: 320, height: 240, fx: 207.846, fy: 207.846, cx: 160.0, cy: 120.0}
    encoding: "32FC1"
    range_min_m: 0.1
    range_max_m: 4.0
collision_geometry:
  - link_name: "link1"
    shape: {shape: "capsule", radius_m: 0.06, length_m: 0.3}
  - link_name: "hand"
    shape: {radius_m: 0.05}
allowed_collision_pairs:
  - [link1, hand]
schema_version: '0.2'
