# The planning problem a client sends. Either by reference — a bundled case name or a problem YAML
# path (resolved only inside the node's configured data directories) — or in ROS terms: via points
# and segments of the task path, environment objects and wrench bounds; the robot and its layout
# grid then come from the node's robot description parameter.
# Invariants (ROS terms): segment_start and segment_end have the same length and index via_points;
# wrench bounds are [fx fy fz mx my mz] with min <= max, weight excluded.

string case_name                         # bundled case (e.g. "tubular-outer") or YAML path; empty = ROS terms
geometry_msgs/Point[] via_points         # via points of the task path [m]
uint32[] segment_start                   # segment k covers via_points[segment_start[k]] ..
uint32[] segment_end                     #   .. via_points[segment_end[k]]
int32 start_via_point                    # index of the first via point, -1 = free choice
bool closed                              # true: Eulerian cycle required
uint32 n_points                          # number of path points n_P (0 = node default)
geometry_msgs/Quaternion orientation     # constant platform orientation (all zero = identity)
EnvironmentObject[] environment          # obstacles
float64[6] process_wrench_min            # lower bounds of eqs. 1-2 [N, N, N, N m, N m, N m]
float64[6] process_wrench_max            # upper bounds of eqs. 1-2 [N, N, N, N m, N m, N m]
float64 mass                             # platform + tool mass [kg] (0 = robot description's)
