# The arrays of a feasibility map (paper §3.6), flattened in C order (configuration-major:
# element [j * n_points + i] is configuration j at path point i). Sent only on request
# (ComputeFeasibilityMap goal `return_map`), so that a planner on another machine without a
# shared cache directory gets the map. Invariant: every array is empty or has n_configs *
# n_points elements; all five are empty when the map is not included.

string map_id                            # content hash of the map
uint32 n_configs                         # n_C [-]
uint32 n_points                          # n_P [-]
uint8[] feasible                         # F[j, i] in {0, 1} (eq. 10) [-]
float64[] capacity_margin                # capacity margin (eq. 19) [N]
float64[] tension_norm                   # ||tau||_2 of the min-norm tensions [N]; NaN = not evaluated
float64[] position_error                 # position error (eq. 8) [m]; NaN = not evaluated
uint8[] failed                           # bitmask of violated constraints (rcdpr.fmap.CONSTRAINT_BITS) [-]
