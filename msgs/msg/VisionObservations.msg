# Everything the vision node extracted from one omni-camera image. vision -> localization.

# stamp: the image's stamp; frame_id: <team>/<robot>/base_link (bearings are in that frame).
std_msgs/Header header
# Goals seen (0, 1 or 2).
GoalObservation[] goals
# Corner flags seen.
FlagObservation[] flags
# Ball, robots and obstacles seen.
ObjectObservation[] objects
