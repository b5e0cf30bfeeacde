# An optimal reconfiguration strategy (paper §3.10): the ordered steps, the discretized path, the
# configuration assigned to every path point, and the plan's five costs (Table 2, eqs. 17-24).
# Invariants: path_poses and point_configuration have the same length n_P; the steps cover the
# path points 0..n_P-1 in order without gaps; n_reconfigurations = len(steps) - 1.

std_msgs/Header header                   # stamp = planning time; frame_id = base frame of path_poses
string task_id                           # caller-chosen identifier of the task
string map_id                            # content hash of the feasibility map the plan was made on
string robot_id                          # content hash of the robot + motor + layout (rcdpr.execution.plan_layout.robot_id); the executor refuses another robot's plan
string objective                         # objective used, e.g. "mu1", "lex:mu1,mu2", "weighted:mu1=1,mu4=0.01"
float64 objective_value                  # value of the scalarized objective minimized [unit of the objective]
string planner                           # "paper" (reduced graph, §3.7-3.10) or "exact"
uint32 h1                                # Step VII minimum cluster size used [-]
float64 h2                               # Step VII minimum feasible fraction used (eq. 13) [-]
int32 budget                             # budget used by the planner, -1 = none [-]
string budget_kind                       # what the budget counts: "changes" or "reconfigurations" (empty without a budget)
ReconfigurationStep[] steps              # ordered steps
geometry_msgs/Pose[] path_poses          # platform poses P_i of the discretized path, base frame [m]
uint32[] point_configuration             # configuration index assigned to each path point [-]
uint32 n_reconfigurations                # number of reconfigurations (steps - 1) [-]
float64 mu1                              # exit-point changes of the plan, eq. 17 [-]
float64 mu2                              # capacity-margin cost, eqs. 18-21 [N]
float64 mu3_mm                           # position-error cost, eq. 22, in MILLIMETRES [mm]
float64 mu4                              # tension-norm cost, eq. 23 [N]
float64 mu5                              # tension-norm variation: population standard deviation of ||tau|| over the whole path [N]
float64 mu5_paper                        # tension-norm variation of eq. 24 summed per step (the paper's definition) [N]

# Step VII selection (paper §3.7, §4.2.1; all 0 for the exact planner). The covering combinations
# are counted per configuration, as the paper's 784 / 57, and per class of identical maps.
uint32 n_filtered                        # configurations with p_j >= h2, n_C' [-]
uint32 n_dominant                        # dominant configurations n_d [-]
uint32 n_dominant_classes                # ... of which distinct maps [-]
uint32 n_m                               # minimum number of configurations covering the path [-]
uint32 n_covers                          # combinations of n_m configurations covering the path [-]
uint32 n_cover_configs                   # configurations appearing in them [-]
uint32 n_covers_per_class                # the same, one configuration per class of identical maps [-]
uint32 n_cover_classes                   # classes appearing in them [-]

# Verification between the path points (issue 13; rcdpr.planning.verify): the straight motion between
# consecutive points re-checked at verify_refine samples per segment with the map's kernels.
uint32 verify_refine                     # samples per segment (0 = not verified) [-]
float64 verify_worst_margin              # smallest capacity margin found (eq. 19) [N]
uint32 verify_worst_interval             # ... on the segment P_i -> P_i+1 with this i [-]
float64 verify_worst_fraction            # ... at this fraction of the segment [-]
string[] violations                      # one line per run of samples violating a constraint (location, worst value); empty if none
uint32 n_supported                       # reconfigurations where the platform must be supported [-]
