# One pulley move of a reconfiguration, published on rcdpr/exit_point_changes (reliable,
# transient-local, depth 1) for a pulley controller; acknowledged by a ReconfigurationAck with the
# same task_id, step and cable on rcdpr/reconfiguration_done. The move is (docs/executor.md,
# "A pulley move"): (a) the winch of `cable` pays out from length_before to length_payout (streamed
# before this message), (b) the pulley travels from from_position to to_position (this request;
# expected_duration at the executor's pulley_speed), (c) after the ack the winch takes up to
# length_after. The platform rests at the hand-over pose; the other cables hold their lengths.

uint32 NO_CHANGE = 4294967295          # value of `position` for a request without a move (step 0, a step without changes): confirm `configuration`

std_msgs/Header header                 # stamp = time of the request; frame_id = base frame of the positions
string task_id                         # task of the plan being executed
uint32 step                            # plan step the reconfiguration enters (0-based)
uint32 position                        # 0-based position of this move in the statically safe order (NO_CHANGE: none)
uint32 n_moves                         # number of moves of this reconfiguration [-]
uint8 cable                            # cable whose pulley moves (0-based; ReconfigurationAck.WHOLE_STEP = 255 with NO_CHANGE)
geometry_msgs/Point from_position      # exit point before the move, base frame [m]
geometry_msgs/Point to_position        # exit point after the move, base frame [m]
float64 length_before                  # winch length at the start of the move (taut at from_position) [m]
float64 length_payout                  # winch length while the pulley travels (cable slack) [m]
float64 length_after                   # winch length after the take-up (taut at to_position) [m]
builtin_interfaces/Duration expected_duration   # expected pulley travel time, phase (b) [s]
bool platform_supported                # the platform rests on a declared support during this reconfiguration
Configuration configuration            # the configuration entered (exit points in use after this move; index = the step's target)
