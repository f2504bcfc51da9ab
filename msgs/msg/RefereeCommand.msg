# One command from the referee, with the meaning of the MSL referee box. referee -> all, on event.

uint8 STOP = 0
uint8 START = 1
uint8 KICKOFF = 2
uint8 FREEKICK = 3
uint8 GOALKICK = 4
uint8 THROWIN = 5
uint8 CORNER = 6
uint8 PENALTY = 7
uint8 GOAL = 8
uint8 DROPPED_BALL = 9
uint8 END_HALF = 10
uint8 HALT = 11
uint8 PARK = 12
uint8 END_GAME = 13

uint8 TEAM_NONE = 0
uint8 TEAM_CYAN = 1
uint8 TEAM_MAGENTA = 2

# stamp: when issued; frame_id: field.
std_msgs/Header header
# The command [enum].
uint8 command
# Team the command is for (the team that takes the set piece, or that scored) [enum TEAM_*].
uint8 team
# Increases with every command [-].
uint32 counter
# Where the ball is placed for a set piece, field frame [m].
geometry_msgs/Point ball_placement
