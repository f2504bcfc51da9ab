# The team's GameState (chapter 7.2.1, Table 1). ai_core -> team, latched, on change.

uint8 HIGH_DEFENCE = 0
uint8 MED_DEFENCE = 1
uint8 LOW_DEFENCE = 2
uint8 LOW_ATTACK = 3
uint8 MED_ATTACK = 4
uint8 HIGH_ATTACK = 5
uint8 SET_PIECE = 6   # a referee command overrides Table 1
uint8 STOPPED = 7     # referee STOP / HALT / before the match

# stamp: when decided; frame_id: field.
std_msgs/Header header
# Team: "cyan" or "magenta".
string team
# The state after the memory filter [enum].
uint8 state
# The state Table 1 gives for this instant, before the memory filter [enum].
uint8 instant_state
# Ball region 1..4 of Table 1, counted from the own goal (0 = ball unknown) [-].
uint8 ball_region
# Possession [enum TeamWorldModel.POSSESSION_*].
uint8 possession
# Share of the memory window held by state, in [0, 1] [-].
float32 dominance
# The referee command in force [enum RefereeState.*].
uint8 referee_command
