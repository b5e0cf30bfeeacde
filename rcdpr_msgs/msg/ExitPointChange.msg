# One exit-point displacement of a reconfiguration: cable `cable` is detached from the pulley
# location `from_position` and attached at `to_position` (paper §3.9; cost mu1, eq. 17, counts
# these). Positions in the base frame F_b.

uint8 cable                          # cable index, 0-based (0..m-1; the paper's cable i is i-1) [-]
geometry_msgs/Point from_position    # exit point before the reconfiguration [m]
geometry_msgs/Point to_position      # exit point after the reconfiguration [m]
