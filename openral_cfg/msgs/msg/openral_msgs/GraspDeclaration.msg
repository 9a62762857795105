# The task controller declares that it is grasping one world_state track (the kernel's
# grasp exclusion, HZ-012); active = false withdraws the declaration. The kernel verifies
# track_id and label against its own copy of world_state's tracks and takes the object's
# box from there, never from this message. header.stamp: when it was declared.
std_msgs/Header header
int64 track_id
string label
bool active
