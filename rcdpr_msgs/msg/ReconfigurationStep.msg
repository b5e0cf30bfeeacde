# One step of a reconfiguration plan: the platform follows path points first_point..last_point
# (0-based, inclusive) in `configuration`. `changes` are the exit-point displacements needed to
# enter this configuration from the previous step's (empty for the first step).

uint32 first_point               # first path point of the step (0-based, inclusive) [-]
uint32 last_point                # last path point of the step (0-based, inclusive) [-]
Configuration configuration      # configuration used on the step
ExitPointChange[] changes        # exit-point displacements performed before the step

# Statically safe sequence of the reconfiguration into this step (issue 13; rcdpr.execution.sequencing;
# empty / zero for the first step): `changes` are listed in the order the pulleys are moved, one at a
# time, each cable slack while its pulley moves.
float64[] sequence_margins       # capacity margin of each intermediate state, in `changes` order (eq. 19) [N]
float64 sequence_min_margin      # smallest of them (inf if nothing moves) [N]
string sequence_wrench           # wrench set held throughout: "task", "weight" (process paused) or "none"
bool platform_must_be_supported  # no order keeps the platform up: support it while the pulleys move
