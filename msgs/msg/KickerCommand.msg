# Fire or set one kicker head. kicker -> sim_bridge or motor_board.

uint8 NONE = 0
uint8 KICK = 1           # fire the coil of head
uint8 HANDLER_ON = 2     # ball handler of head holds the ball
uint8 HANDLER_OFF = 3    # release

# stamp: when commanded; frame_id: <team>/<robot>/base_link.
std_msgs/Header header
# Head index 0, 1, 2 at 0, 120, 240 deg in base_link [-].
uint8 head
# What to do [enum].
uint8 action
# Kick strength in [0, 1] [-].
float64 power
# Identifier of the KickRequest this serves (0 when none) [-].
uint32 request_id
