# The world state's tracked objects (standard Detection3DArray: class_id = label,
# id = track id, bbox = centre and extent in header.frame_id, header.stamp = last seen;
# bbox.center.orientation turns the box about z to the object's principal axis), how
# often each was observed, that axis's yaw in radians (exact, as the world state has
# it; the orientation carries the same) and whether the task controller holds it (same
# order), and the detections it skipped.
std_msgs/Header header
vision_msgs/Detection3DArray objects
uint32[] observations
float64[] yaw
bool[] held
openral_msgs/SkippedDetection[] skipped
