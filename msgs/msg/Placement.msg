# Teleport the ball or a robot. Simulator only: scenario tests and tools -> sim_bridge, on event.
# Applied at the next tick boundary, before the physics step.

# stamp: when requested; frame_id: field.
std_msgs/Header header
# What to move: "ball" or "<team>/<robot>" (e.g. "cyan/r2").
string object
# Position on the carpet, field frame [m].
float64 x
float64 y
# Heading of a robot, field frame [rad]; ignored for the ball.
float64 theta
# Velocity of the ball after placement, field frame [m/s]; ignored for robots (placed at rest).
float64 vx
float64 vy
