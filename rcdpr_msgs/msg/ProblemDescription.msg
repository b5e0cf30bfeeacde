# The planning problem a client sends, in one of two forms:
#  1. by reference: `case_name` is a bundled case ("tubular-outer", "tubular-inner") or the path of
#     a problem YAML file; files are resolved only inside the node's configured data directories
#     (parameter data_dirs), anything else is refused (FILE_NOT_ALLOWED).
#  2. in ROS terms (`case_name` empty): the task path as via points and segments, the environment
#     as primitives / meshes with poses, the wrench bounds. The robot (anchors, cables, limits) and
#     its layout grid (design parameters, exit points) come from the node's `robot_description`
#     parameter (a robot YAML), as a robot description would.
# Invariants (ROS terms): segment_start and segment_end have the same length >= 1 and index
# via_points (0-based); segment_orientation is empty or has one entry per segment; via_point_names
# is empty or has one name per via point; all values are
# finite; wrench bounds are [fx fy fz mx my mz] with min <= max, the weight excluded (it follows
# from the mass and gravity).

string case_name                         # bundled case or problem YAML path; empty = ROS terms below
string name                              # problem name for logs (ROS terms; empty = "ros-request")
geometry_msgs/Point[] via_points         # via points N_k of the task path, base frame [m]
string[] via_point_names                 # optional names of the via points (empty = "N0", "N1", ..)
uint32[] segment_start                   # segment k covers via_points[segment_start[k]] ..
uint32[] segment_end                     #   .. via_points[segment_end[k]] (undirected)
int32 start_via_point -1                 # index of the first via point of the route, -1 = free choice
uint8 CLOSED_AUTO = 0
uint8 CLOSED_CYCLE = 1
uint8 CLOSED_OPEN = 2
uint8 closed                             # CLOSED_*: Eulerian cycle, open trail, or the shorter one
uint32 n_points                          # number of path points n_P (0 = use spacing)
float64 spacing                          # max distance between path points [m] (used when n_points = 0; 0 = 500 points)
geometry_msgs/Quaternion orientation     # constant platform orientation (all zero = identity) [-]
geometry_msgs/Quaternion[] segment_orientation # empty, or one per segment: platform orientation on segment k and its repeats (x = y = z = w = 0: `orientation`; a default Quaternion, w = 1, is the identity) [-]
float64[] position_error_max             # limits of the position error, eq. 8 [m]: empty = the robot description's, 1 value = every axis, 3 = x y z
float64[] orientation_error_max          # limits of the orientation error, eq. 9 [rad]: as position_error_max
EnvironmentObject[] environment          # obstacles
float64[6] process_wrench_min            # lower bounds of eqs. 1-2 [N, N, N, N m, N m, N m]
float64[6] process_wrench_max            # upper bounds of eqs. 1-2 [N, N, N, N m, N m, N m]
float64 mass                             # platform + tool mass [kg] (0 = the robot description's)
