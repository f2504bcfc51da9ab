# Kick or pass the ball in a direction. role_engine -> kicker, on event (chapter 6).

uint8 KICK = 0   # shot: full power profile
uint8 PASS = 1   # pass: power chosen for a receiver
uint8 CANCEL = 2 # end the open request: its sender no longer wants it (direction, power unused)

# stamp: when requested; frame_id: field (direction is a field-frame angle).
std_msgs/Header header
# Identifier echoed in KickerState.last_request_id [-].
uint32 request_id
# Wanted ball direction, field frame, counter-clockwise from +x [rad].
float64 direction
# Wanted strength in [0, 1] (mapped to ball speed by the kicker) [-].
float64 power
# KICK or PASS [enum].
uint8 mode
