# An optimal reconfiguration strategy (paper §3.10): the ordered steps, the discretized path, the
# configuration assigned to every path point, and the plan's five costs (Table 2).
# Invariants: path_poses and point_configuration have the same length n_P; steps cover the path
# points 0..n_P-1 in order without gaps.

std_msgs/Header header                   # stamp = planning time; frame_id = base frame of path_poses
string task_id                           # caller-chosen identifier of the task
string map_id                            # content hash of the feasibility map the plan was made on
string objective                         # objective used, e.g. "mu1", "lex:mu1,mu2", "weighted:mu1=1,mu4=0.01"
string planner                           # "paper" (reduced graph, §3.7-3.10) or "exact"
ReconfigurationStep[] steps              # ordered steps
geometry_msgs/Pose[] path_poses          # platform poses P_i of the discretized path [m]
uint32[] point_configuration             # configuration index assigned to each path point
uint32 n_reconfigurations                # number of reconfigurations (steps - 1)
float64 mu1                              # exit-point changes of the plan, eq. 17 [-]
float64 mu2                              # mean capacity margin over the path, eqs. 18-21 [N]
float64 mu3                              # mean position error over the path, eq. 22 [m]
float64 mu4                              # mean tension norm over the path, eq. 23 [N]
float64 mu5                              # tension-norm variation, eq. 24 [N]
