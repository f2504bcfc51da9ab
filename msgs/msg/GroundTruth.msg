# The simulator's true world: for evaluation tools and the recorder only; no team node reads it.

# stamp: sim time of the physics tick; frame_id: field.
std_msgs/Header header
# Lockstep tick index [-].
uint64 tick
# Every robot.
GroundTruthRobot[] robots
# Ball position [m] and velocity [m/s], field frame (z up, 0 at the carpet).
geometry_msgs/Point ball_position
geometry_msgs/Vector3 ball_velocity
