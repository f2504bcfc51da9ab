# State of one kicker head.

# Mounting angle of the head in base_link: 0, 2pi/3 or 4pi/3 [rad].
float64 angle
# True when the capacitor is charged enough to kick.
bool charged
# Charge level in [0, 1] [-].
float32 charge
# True when the ball sits at this head (ball handler sensor).
bool ball_present
# True while the ball handler of this head is holding.
bool handler_on
