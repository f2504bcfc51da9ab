# One teammate in the team world model.

# Robot name within its team, "r1".."r4".
string name
# Pose in the field frame: position [m] and heading yaw [rad].
float64 x
float64 y
float64 theta
# Velocity in the field frame [m/s, m/s, rad/s].
float64 vx
float64 vy
float64 omega
# Confidence in the pose, in [0, 1] [-].
float32 confidence
# False once the robot has stopped reporting for longer than the age-out time.
bool active
# True when the robot holds the ball in a kicker head.
bool has_ball
# Time of the robot's newest report.
builtin_interfaces/Time last_report
