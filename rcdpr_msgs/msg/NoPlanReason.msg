# Why no plan exists when Step VII leaves path points uncovered (rcdpr.planning.coverage):
# the NO_PLAN answer's error_msg as fields. Point ranges are inclusive and 0-based, flattened
# [first_0, last_0, first_1, last_1, ...]; every array is empty when the cause does not apply.

uint32[] unreachable_points              # ranges where no configuration of the layout is feasible
uint32[] isolated_points                 # ranges feasible only at isolated single points (removed by Step VII(a) for any h1)
uint32[] threshold_points                # ranges whose configurations the thresholds h1 / h2 remove
string[] failing_constraints             # constraints failing at the unreachable points, most frequent first (rcdpr.constraints.evaluate names)
float64[] failing_shares                 # ... share of the (configuration, point) pairs there failing each [-]
string[] culprit_objects                 # environment objects the cables hit at the unreachable points: name, else "<type> <index>"; most poses first
uint32[] culprit_object_indices          # ... their index in the problem's environment objects [-]
uint32[] culprit_poses                   # ... (configuration, point) pairs there with a cable hitting each [-]
uint32[] culprit_cables                  # cables hitting any of them (0-based)
uint32 suggested_h1                      # h1 that keeps every threshold point covered (0 = h1 need not change)
float64 suggested_h2                     # h2 likewise (NaN = h2 need not change)
string more                              # the commands that show more (rcdpr map --diagnose, rcdpr evaluate)
