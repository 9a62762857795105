# A 2-D detection the world state could not lift, and why.
string label
string sensor_id
builtin_interfaces/Time stamp
# stale_voxels | no_voxels | tf_missing | too_few_voxels | unknown_sensor_id
string reason
string detail
