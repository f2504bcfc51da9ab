# What a robot's Role Engine is doing (chapter 7.2.2-7.2.3). role_engine -> ai_core, on change.

uint8 RUNNING = 0
uint8 SUCCESS = 1
uint8 FAILURE = 2

# stamp: when the status changed; frame_id: field.
std_msgs/Header header
# Robot name, "r1".."r4".
string robot
# The role being run.
Role role
# RoleAssignment.sequence the role came from [-].
uint32 assignment_sequence
# Name of the running behaviour, as in the chapter: "CatchBall", "DribbleBall", "ShootToGoal", ...
string behaviour
# Result of the running or last behaviour [enum].
uint8 behaviour_result
