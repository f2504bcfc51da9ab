# Parameters that come with a role from the AI Core (chapter 7.3: "i.e. shooting distance").

# Distance to the opponent goal from which to shoot [m].
float64 shooting_distance
# Home position of the role, field frame [m].
float64 home_x
float64 home_y
# Teammate to pass to, "" for none.
string pass_target
# Speed limit for this role [m/s]; 0 = robot default.
float64 max_speed
