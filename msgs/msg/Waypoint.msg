# A point of a motion goal, field frame.

# Position [m].
float64 x
float64 y
# Heading at this point, used by HEADING_FIXED goals and trajectories [rad].
float64 theta
# For trajectory goals: time from the goal's start at which to be here [s]; else 0.
float64 t
