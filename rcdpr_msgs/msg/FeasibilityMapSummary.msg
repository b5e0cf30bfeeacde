# Summary of a feasibility map (paper §3.6): how many (configuration, path point) poses satisfy
# every constraint, and how often each constraint fails. Counts are over n_configs * n_points.

string map_id                            # content hash of everything the map depends on
uint32 n_configs                         # n_C
uint32 n_points                          # n_P
float64 feasible_fraction                # fraction of feasible poses [0, 1]
uint64 n_wrench_infeasible               # poses failing wrench feasibility (eq. 6)
uint64 n_cable_interference              # poses failing cable-cable interference (eq. 7)
uint64 n_environment_collision           # poses failing cable-environment collision (§3.5.3)
uint64 n_pose_error                      # poses failing the pose-error limits (eqs. 8-9)
uint32 n_configs_covering_all            # configurations feasible at every path point
bool from_cache                          # true when the map was loaded, not computed
builtin_interfaces/Duration compute_time # wall time spent computing (zero on a cache hit)
