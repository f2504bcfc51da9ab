# The team's fused world model (chapter 7.1). world_model -> every robot and ai_core, 30 Hz.

uint8 POSSESSION_NONE = 0
uint8 POSSESSION_OWN = 1
uint8 POSSESSION_OPPONENT = 2
uint8 POSSESSION_CONTESTED = 3

# stamp: fusion time; frame_id: field.
std_msgs/Header header
# Team this model belongs to: "cyan" or "magenta".
string team
# Own robots, active or aged out.
RobotState[] robots
# Fused ball (Kalman-filtered), field frame.
WorldObject ball
# True when some robot saw the ball recently enough for ball to be trusted.
bool ball_known
# Fused, de-duplicated opponents, field frame.
WorldObject[] opponents
# Who has the ball [enum POSSESSION_*].
uint8 possession
