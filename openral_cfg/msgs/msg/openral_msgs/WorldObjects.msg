# The world state's tracked objects (standard Detection3DArray: class_id = label,
# id = track id, bbox = centre and extent in header.frame_id, header.stamp = last seen;
# bbox.center.orientation turns the box about z to the object's principal axis), how
# often each was observed and whether the task controller holds it (same order), and
# the detections it skipped.
std_msgs/Header header
vision_msgs/Detection3DArray objects
uint32[] observations
bool[] held
openral_msgs/SkippedDetection[] skipped
