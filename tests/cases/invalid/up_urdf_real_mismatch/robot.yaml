# upstream-format (OpenRAL "0.2") test case, written for openral-cfg: up_urdf_fold (the
# folded base_link_inertia joint, an info) with three real differences that stay errors,
# one finding each: shoulder_pan_joint 4 rad/s where the URDF says pi (27 % looser),
# shoulder_lift_joint turning about y instead of z, elbow_joint 10 mm short of the URDF's
# origin (the fixed flange below it is not reported again).
name: "up_urdf_real_mismatch"
embodiment_kind: "manipulator"
base_frame: "base_link"
assets:
  urdf:
    ref: "file:up_urdf_real_mismatch.urdf"
joints:
  - name: "shoulder_pan_joint"
    joint_type: "revolute"
    parent_link: "base_link"
    child_link: "shoulder_link"
    origin_xyz: [0, 0, 0.1625]
    origin_rpy: [0, 0, 3.1415927]
    position_limits: [-6.2832, 6.2832]
    velocity_limit: 4.0
    effort_limit: 150.0
    role: "arm"
  - name: "shoulder_lift_joint"
    joint_type: "revolute"
    parent_link: "shoulder_link"
    child_link: "upper_arm_link"
    origin_rpy: [1.5708, 0, 0]
    axis_xyz: [0, 1, 0]
    position_limits: [-6.2832, 6.2832]
    velocity_limit: 3.1416
    effort_limit: 150.0
    role: "arm"
  - name: "elbow_joint"
    joint_type: "revolute"
    parent_link: "upper_arm_link"
    child_link: "forearm_link"
    origin_xyz: [-0.415, 0, 0]
    position_limits: [-3.1416, 3.1416]
    velocity_limit: 3.1416
    effort_limit: 150.0
    role: "arm"
  - name: "flange_joint"
    joint_type: "fixed"
    parent_link: "forearm_link"
    child_link: "flange"
    origin_xyz: [-0.3922, 0, 0]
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
  - link_name: "upper_arm_link"
    shape: {shape: "capsule", radius_m: 0.06, length_m: 0.425}
    origin_xyz_rpy: [-0.2125, 0.0, 0.0, 0.0, 1.5707963268, 0.0]
  - link_name: "forearm_link"
    shape: {shape: "capsule", radius_m: 0.05, length_m: 0.39}
    origin_xyz_rpy: [-0.196, 0.0, 0.0, 0.0, 1.5707963268, 0.0]
allowed_collision_pairs:
  - [upper_arm_link, forearm_link]
schema_version: '0.2'
