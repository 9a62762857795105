# yaml-language-server: $schema=../schemas/scene.schema.json
# Kitchen scene (kitchen.xml). robot_start is the pose of the robot MJCF's root in the
# kitchen world frame. panda_mobile parks facing the +x counter with its base front 2 cm
# short of the counter edge (x=1.40): at home the wrist capsule (link7, r=0.075) is ~4 cm
# above the counter top, inside margin 0.02 + half a 5 cm voxel diagonal (0.0433), while
# no MuJoCo geom touches the counter (fingertips ~2 cm above it).
schema_version: 1
name: kitchen
mjcf: kitchen.xml
robot_start:
  xyz: [1.08, 0.0, 0.0]
  yaw_deg: 0.0
robot_start_overrides:
  franka_panda: {xyz: [1.15, 0.0, 0.0], yaw_deg: 0.0}
# Named starts (`openral run --start NAME`). clear: 28 cm further back than robot_start,
# so at home every arm capsule is outside the voxel check's margin of the counter (the
# default start stays the seed's repro: E-stop at step 1 with the check on).
start_poses:
  clear: {xyz: [0.80, 0.0, 0.0], yaw_deg: 0.0}
objects:
  - {label: mug, body: obj_mug}
  - {label: bowl, body: obj_bowl}
  - {label: apple, body: obj_apple}
  - {label: bottle, body: obj_bottle}
  - {label: can, body: obj_can}
  - {label: banana, body: obj_banana}
