# Summary of a feasibility map F (paper §3.6, Definition 1, eq. 10): how many (configuration,
# path point) poses satisfy every constraint, and how often each constraint fails. Counts are over
# the n_configs * n_points poses; one pose may fail several constraints.

string map_id                            # content hash (64 hex digits) of everything the map depends on
string case_name                         # problem name the map was computed for
uint32 n_configs                         # n_C, number of configurations [-]
uint32 n_points                          # n_P, number of path points [-]
float64 feasible_fraction                # fraction of feasible poses, in [0, 1] [-]
uint64 n_wrench_infeasible               # poses failing wrench feasibility (eq. 6) [-]
uint64 n_cable_interference              # poses failing cable-cable interference (eq. 7) [-]
uint64 n_environment_collision           # poses failing cable-environment collision (§3.5.3) [-]
uint64 n_pose_error                      # poses failing the pose-error limits (eqs. 8-9) [-]
uint32 n_configs_covering_all            # configurations feasible at every path point [-]
uint32 n_points_uncovered                # path points where no configuration is feasible [-]
bool from_cache                          # true when the map was loaded from the cache, not computed
builtin_interfaces/Duration compute_time # wall time spent computing or loading [s]
