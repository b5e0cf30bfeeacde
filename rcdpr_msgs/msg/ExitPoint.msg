# One cable exit point A_i of a configuration (paper §2.1): the point of the base frame where
# cable `cable` leaves its last pulley towards the platform. Expressed in the base frame F_b
# (REP-103: z up), whose frame id is carried by the enclosing message's header when it has one.

uint8 cable                      # cable index, 0-based (0..m-1; the paper's cable i is i-1) [-]
geometry_msgs/Point position     # a_i^b [m]
