# upstream-format (OpenRAL "0.2") test case, written for openral-cfg: a two-joint arm
# with a vendored URDF and SRDF, a liftable RGB camera and a depth camera.
name: "up_urdf_fk"
embodiment_kind: "manipulator"
base_frame: "base_link"
assets:
  urdf:
    ref: "file:up_arm_finger.urdf"
  srdf: "file:up_arm.srdf"
joints:
  - name: "joint1"
    joint_type: "revolute"
    parent_link: "base_link"
    child_link: "link1"
    origin_xyz: [0, 0, 0.1]
    position_limits: [-2.5, 2.5]
    velocity_limit: 2.0
    effort_limit: 10.0
    actuator_kind: "servo"
    role: "arm"
    sim_joint_name: "1"
  - name: "joint2"
    joint_type: "revolute"
    parent_link: "link1"
    child_link: "link2"
    origin_xyz: [0, 0, 0.3]
    origin_rpy: [1.5707963268, 0, 0]
    axis_xyz: [0, 0, 1]
    position_limits: [-1.6, 1.6]
    velocity_limit: 2.0
    effort_limit: 10.0
    actuator_kind: "servo"
    role: "arm"
    sim_joint_name: "arm/2"
  - name: "hand_joint"
    joint_type: "fixed"
    parent_link: "link2"
    child_link: "hand"
    origin_xyz: [0, 0.25, 0]
  - name: "gripper"
    joint_type: "prismatic"
    parent_link: "hand"
    child_link: "finger_link"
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
  can_lift_kg: 0.5
  has_vision: true
  has_lidar: false
  bimanual: false
  supported_control_modes: ["joint_position", "gripper_position"]
safety:
  max_ee_speed_m_s: 0.5
  max_joint_speed_factor: 0.5
sensors:
  - name: "scene_camera"
    modality: "rgb"
    frame_id: "scene_camera_optical_frame"
    parent_frame: "base_link"
    rate_hz: 30.0
    intrinsics: {width: 640, height: 480, fx: 415.692, fy: 415.692, cx: 320.0, cy: 240.0}
    encoding: "rgb8"
    sim_camera_name: "scene/cam"
    sim_placement: {pos: [1.0, 0.0, 1.0], target: [0.0, 0.0, 0.0], fovy_deg: 60.0}
  - name: "scene_depth"
    modality: "depth"
    frame_id: "scene_depth_optical_frame"
    parent_frame: "base_link"
    rate_hz: 10.0
    intrinsics: {width: 320, height: 240, fx: 207.846, fy: 207.846, cx: 160.0, cy: 120.0}
    encoding: "32FC1"
    range_min_m: 0.1
    range_max_m: 4.0
    fov_v_deg: 60.0
    metadata: {mjcf_camera: "depth_cam"}
  - name: "hand_imu"
    modality: "imu"
    frame_id: "hand"
    rate_hz: 200.0
sim:
  grippers:
    - joint: "gripper"
      ctrl_range: [0.0, 255.0]
      qpos_addrs: [2, 3]
      qpos_scale: 0.08
collision_geometry:
  - link_name: "link1"
    shape: {shape: "capsule", radius_m: 0.04, length_m: 0.3}
    origin_xyz_rpy: [0.0, 0.0, 0.15, 0.0, 0.0, 0.0]
  - link_name: "link2"
    shape: {shape: "capsule", radius_m: 0.035, length_m: 0.25}
    origin_xyz_rpy: [0.0, 0.125, 0.0, -1.5707963268, 0.0, 0.0]
  - link_name: "hand"
    shape: {radius_m: 0.05}  # upstream: no "shape" key and no length_m is a sphere
allowed_collision_pairs:
  - [link1, link2]
  - [link2, hand]
onboard_compute: {controller: "arm_controller", ports: [1, 2]}
sdk_kind: "open"
hal:
  sim: "up_arm_hal.sim:ArmHAL"
  parameters: {defaults: {rate_hz: 100}}
schema_version: '0.2'
