# State of a robot's three-head kicker (chapter 6). sim_bridge/motor_board -> kicker -> role_engine.

uint8 NO_HEAD = 255

# stamp: sample time; frame_id: <team>/<robot>/base_link.
std_msgs/Header header
# The heads at 0, 120, 240 deg.
KickerHead[3] heads
# Index of the head holding the ball, or NO_HEAD [-].
uint8 ball_head
# Kicks fired since start [-].
uint32 kicks
# Last KickRequest served (by the kicker node; 0 from drivers) [-].
uint32 last_request_id
