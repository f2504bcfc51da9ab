# The state of the match as the referee sees it. referee -> all, latched, on change and at 1 Hz.

uint8 STAGE_PRE_GAME = 0
uint8 STAGE_FIRST_HALF = 1
uint8 STAGE_HALF_TIME = 2
uint8 STAGE_SECOND_HALF = 3
uint8 STAGE_ENDED = 4

# stamp: sim time; frame_id: field.
std_msgs/Header header
# Match stage [enum].
uint8 stage
# The command in force (RefereeCommand.STOP, START, ...), its team, counter and placement.
RefereeCommand command
# Goals scored [-].
uint32 score_cyan
uint32 score_magenta
# Playing time of the current half [s] and time left in it [s].
float64 half_time_elapsed
float64 half_time_left
# Side the cyan team defends: true when cyan defends the goal at -x.
bool cyan_defends_negative_x
