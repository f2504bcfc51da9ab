# One robot's own view of the world, in the field frame (chapter 7.1). localization -> world_model.

# stamp: time of the newest observation used; frame_id: field.
std_msgs/Header header
# Team of the reporting robot: "cyan" or "magenta".
string team
# Robot name within its team, "r1".."r4".
string robot
# Own pose in the field frame with covariance (x, y, yaw used; others zero) [m, rad].
geometry_msgs/PoseWithCovariance pose
# Own velocity in the field frame [m/s, rad/s].
geometry_msgs/Twist velocity
# Confidence in the own pose, in [0, 1] [-].
float32 pose_confidence
# The ball as seen by this robot; ball_visible false when not seen this cycle.
WorldObject ball
bool ball_visible
# Other robots seen by this robot (teammates and opponents), field frame.
WorldObject[] obstacles
# True when the ball sits in one of this robot's kicker heads (ball handler sensor).
bool has_ball
