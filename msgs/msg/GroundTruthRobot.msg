# The true state of one robot (simulator only).

# Team "cyan" or "magenta" and robot name "r1".."r4".
string team
string robot
# Pose in the field frame [m, m, rad] and velocity [m/s, m/s, rad/s].
float64 x
float64 y
float64 theta
float64 vx
float64 vy
float64 omega
