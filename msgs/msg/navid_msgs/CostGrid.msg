# A 2-D cost grid for navid's planner: the exact, smooth, non-negative costs (nav_msgs/OccupancyGrid
# carries them only as 0-100 bytes, for viewers).
#
# Cell (i, j) covers x in [origin.x + i * resolution, origin.x + (i + 1) * resolution) and likewise
# y with j; its cost is data[j * width + i]; its centre is origin + (i + 0.5, j + 0.5) * resolution.
# The grid is axis-aligned in header.frame_id (origin.orientation is the identity).

std_msgs/Header header
# Edge length of a cell [m].
float32 resolution
# Number of cells along x.
uint32 width
# Number of cells along y.
uint32 height
# The outer corner of cell (0, 0) in header.frame_id.
geometry_msgs/Pose origin
# The cost of space outside the grid (unobserved).
float32 outside_cost
# Costs, row-major (rows along y).
float32[] data
