# Sim-only ground truth for the detector: per-pixel label ids (32SC1, 0 = background)
# and the id -> label table.
std_msgs/Header header
sensor_msgs/Image ids
vision_msgs/LabelInfo labels
