# The world state's tracked objects (standard Detection3DArray: class_id = label,
# id = track id, bbox = centre and extent in header.frame_id, header.stamp = last seen),
# how often each was observed (same order), and the detections it skipped.
std_msgs/Header header
vision_msgs/Detection3DArray objects
uint32[] observations
openral_msgs/SkippedDetection[] skipped
