# A ball, robot or obstacle seen by the omni-camera.

uint8 BALL = 0
uint8 ROBOT_CYAN = 1
uint8 ROBOT_MAGENTA = 2
uint8 OBSTACLE = 3

# What was seen [enum].
uint8 kind
# Bearing of the object's nearest ground point, base_link, counter-clockwise from +x,
# in [-pi, pi) [rad].
float64 bearing
# Ground distance from the mirror model (eq. 32) [m]; 0 when has_distance is false.
float64 distance
# True when distance holds an estimate.
bool has_distance
# Apparent size (blob area) in the image [px].
float32 size
# Detection confidence in [0, 1] [-].
float32 confidence
