# Three drive-motor voltages for one robot (chapter eq. 30: u_i = v_i + w).
# control -> sim_bridge or motor_board, one message per control tick.

# stamp: the stamp of the sensor tick (encoder JointState, and the pose computed from it) this
#   command answers: the lockstep simulator matches command and tick by it;
#   frame_id: <team>/<robot>/base_link.
std_msgs/Header header

# Motor voltages of drive wheels 1..3 (wheel i mounted at (i-1)*120 deg in base_link) [V].
# Always finite and within +-u_max; a driver must refuse anything else.
float64[3] voltages
