# Dense occupancy grid in header.frame_id (openral-cfg's own type: nav2's VoxelGrid is
# bit-packed and column-limited). Cell (i, j, k) spans origin + (i, j, k) * resolution
# to origin + (i+1, j+1, k+1) * resolution; occupancy is C order (k fastest), 1 = occupied.
std_msgs/Header header
geometry_msgs/Point origin
float64 resolution
uint32[3] size
uint8[] occupancy
# ok | over_capacity | empty; anything but ok carries no usable cells
string status
string detail
