# What the robot should do with its body. role_engine -> control, on change.

uint8 STOP = 0        # hold still (zero velocity reference)
uint8 POINT = 1       # go to waypoints[0]
uint8 LINE = 2        # follow the straight line from the current pose to waypoints[0]
uint8 PATH = 3        # follow the waypoints in order
uint8 TRAJECTORY = 4  # follow the waypoints at their times t (time-parameterised)
uint8 VELOCITY = 5    # move with velocity

uint8 HEADING_FIXED = 0          # turn to heading
uint8 HEADING_FACE_POINT = 1     # face face_x, face_y
uint8 HEADING_ALONG_PATH = 2     # face the direction of travel, plus heading as an offset
uint8 HEADING_CONSTANT_RATE = 3  # rotate at heading_rate while the goal moves
uint8 HEADING_HOLD = 4           # keep the heading the robot had when the goal started

uint8 FRAME_FIELD = 0
uint8 FRAME_BODY = 1

# stamp: when the goal was issued; frame_id: field.
std_msgs/Header header
# Identifier echoed by MotionStatus; a new id restarts the goal [-].
uint32 goal_id
# Kind of goal [enum STOP..VELOCITY].
uint8 type
# Target points, field frame (theta and t are used by TRAJECTORY goals only).
Waypoint[] waypoints
# For VELOCITY goals: velocity [m/s, rad/s] in velocity_frame.
geometry_msgs/Twist velocity
uint8 velocity_frame
# Heading mode [enum HEADING_*], target heading or ALONG_PATH offset [rad],
# point to face (field) [m], rate [rad/s].
uint8 heading_mode
float64 heading
float64 face_x
float64 face_y
float64 heading_rate
# Limits for this goal: speed [m/s], acceleration [m/s^2], turn rate [rad/s]; 0 = controller default.
float64 max_speed
float64 max_acceleration
float64 max_omega
# Tolerances for REACHED: position [m], heading [rad]; 0 = controller default.
float64 position_tolerance
float64 heading_tolerance
