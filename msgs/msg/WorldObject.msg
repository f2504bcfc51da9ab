# A ball or robot in the field frame, as one robot or the team world model believes it to be.

uint8 BALL = 0
uint8 TEAMMATE = 1
uint8 OPPONENT = 2
uint8 UNKNOWN = 3

# What the object is [enum].
uint8 kind
# Identifier that stays with the object while it is tracked (0 when untracked) [-].
uint32 id
# Position on the ground, field frame [m]; z is the height of the centre (ball) or 0.
geometry_msgs/Point position
# Velocity, field frame [m/s].
geometry_msgs/Vector3 velocity
# Position covariance in the field frame, row-major [xx, xy, yx, yy] [m^2].
float64[4] covariance
# Belief that the object is where it is said to be, in [0, 1] (chapter 7.1 "confidence") [-].
float32 confidence
# Time the object was last seen by any sensor (sim or wall time as the node's clock).
builtin_interfaces/Time last_seen
