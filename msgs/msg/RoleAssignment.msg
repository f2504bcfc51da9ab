# Roles for the whole team. ai_core -> role engines, latched (transient local), on change.

# stamp: when decided; frame_id: field.
std_msgs/Header header
# Team: "cyan" or "magenta".
string team
# Increases with every new assignment [-].
uint32 sequence
# Game state the roles were chosen for [enum GameState.*].
uint8 game_state
# One entry per active robot.
RoleAssignmentEntry[] assignments
