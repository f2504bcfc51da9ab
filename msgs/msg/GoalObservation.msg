# One goal seen by the omni-camera (chapter 5.1.2: the posts give alpha/beta/gamma_Goal).

uint8 YELLOW = 0
uint8 BLUE = 1

# Which goal, YELLOW or BLUE [enum].
uint8 goal
# Bearing of the left post as seen from the robot (the post with the larger bearing),
# base_link, counter-clockwise from +x, in [-pi, pi) [rad].
float64 left_bearing
# Bearing of the right post, base_link, in [-pi, pi) [rad].
float64 right_bearing
# Bearing of the goal's centre, base_link, in [-pi, pi) [rad].
float64 centre_bearing
# Ground distance to the goal's centre from the mirror model (eq. 32) [m]; 0 when has_distance is false.
float64 distance
# True when distance holds an estimate.
bool has_distance
# True when a robot hides part of the goal: its posts must not be trusted (chapter 7.1).
bool occluded
# Detection confidence in [0, 1] [-].
float32 confidence
