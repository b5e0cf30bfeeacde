# One configuration C_j of the configuration set (paper §3.3): a placement of the m exit points.
# `index` follows the public order of the configuration set: the product of the design-parameter
# value sets in declared parameter order, last parameter varying fastest (0-based).
# Invariant: parameter_names and parameter_values have the same length; exit_points has m entries,
# ordered by cable 0..m-1 (cable indices are 0-based in every rcdpr message, as in plan files).

uint32 index                     # configuration index j (0-based) [-]
string[] parameter_names         # design parameter names u_v, declared order
float64[] parameter_values       # their values for this configuration [m]
ExitPoint[] exit_points          # a_{i,c}^b of the paper's cables i = 1..m (cable fields 0..m-1), base frame [m]
