# Acknowledgement of a reconfiguration by the pulley controllers, published on
# rcdpr/reconfiguration_done after the exit-point changes of `step` were carried out (or failed).

uint8 WHOLE_STEP = 255                   # value of `cable` acknowledging the whole step

std_msgs/Header header                   # stamp = time the reconfiguration finished
string task_id                           # task of the plan being executed
uint32 step                              # step whose changes were performed (0-based)
uint8 cable                              # cable whose exit point was moved (0-based; WHOLE_STEP = the whole step, e.g. a step without changes)
bool success                             # true when every change was carried out
string message                           # reason when success is false
