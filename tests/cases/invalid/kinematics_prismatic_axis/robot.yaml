# test case invalid/kinematics_prismatic_axis: findings in expected.txt
# tiny_mobile: planar base (role base joints: the base pose in odom), a lift and a pan head.
schema_version: 1
name: tiny_mobile
embodiment_kind: mobile_base
joints:
  - name: base_x
    joint_type: prismatic
    parent_link: odom_origin
    child_link: base_x_link
    axis_xyz: [1.0, 0.0, 0.0]
    position_limits: [-5.0, 5.0]
    velocity_limit: 1.0
    role: base
    sim_joint_name: base_x
  - name: base_y
    joint_type: prismatic
    parent_link: base_x_link
    child_link: base_y_link
    axis_xyz: [0.0, 1.0, 0.0]
    position_limits: [-5.0, 5.0]
    velocity_limit: 1.0
    role: base
    sim_joint_name: base_y
  - name: base_yaw
    joint_type: continuous
    parent_link: base_y_link
    child_link: base_link
    velocity_limit: 1.0
    role: base
    sim_joint_name: base_yaw
  - name: lift_joint
    joint_type: prismatic
    parent_link: base_link
    child_link: lift_link
    origin_xyz: [0.1, 0.0, 0.2]
    axis_xyz: [0.0, 0.0, -1.0]
    position_limits: [0.0, 0.5]
    velocity_limit: 0.2
    role: torso
    sim_joint_name: lift
  - name: pan_joint
    joint_type: continuous
    parent_link: lift_link
    child_link: head_link
    origin_xyz: [0.0, 0.0, 0.3]
    origin_rpy: [0.0, 0.0, 0.7853981634]
    velocity_limit: 1.0
    role: head
    sim_joint_name: pan
sensors:
  - name: head_camera
    modality: rgb
    frame_id: head_camera_optical_frame
    parent_frame: head_link
    rate_hz: 15.0
    intrinsics: {width: 640, height: 480, fx: 415.6922, fy: 415.6922, cx: 320.0, cy: 240.0}
    metadata: {mjcf_camera: head_cam}
  - name: base_scan
    modality: lidar_2d
    frame_id: base_link
    rate_hz: 10.0
    range_min_m: 0.05
    range_max_m: 10.0
sim:
  mjcf: tiny_mobile.xml
  base_body: chassis
