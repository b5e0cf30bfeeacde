# One step of a reconfiguration plan: the platform follows path points first_point..last_point
# (0-based, inclusive) in `configuration`. `changes` are the exit-point displacements needed to
# enter this configuration from the previous step's (empty for the first step).

uint32 first_point               # first path point of the step (0-based, inclusive) [-]
uint32 last_point                # last path point of the step (0-based, inclusive) [-]
Configuration configuration      # configuration used on the step
ExitPointChange[] changes        # exit-point displacements performed before the step
