# The world state's tracked objects (standard Detection3DArray: class_id = label,
# id = track id, bbox = centre and extent in header.frame_id, header.stamp = last seen),
# how often each was observed (same order), and the detections it skipped.
# geometry (same order, where has_geometry): the object's own box measured from the depth
# cloud, centre and yaw (about z) in header.frame_id, size = (along its axis, across it,
# height); the bbox above stays the voxel box. geometry_yaw: the same heading in radians,
# exactly (a quaternion's yaw does not round-trip to the last bit). held: the grab task
# says it holds this track (same order).
std_msgs/Header header
vision_msgs/Detection3DArray objects
uint32[] observations
openral_msgs/SkippedDetection[] skipped
bool[] has_geometry
vision_msgs/BoundingBox3D[] geometry
float64[] geometry_yaw
bool[] held
