# Three drive-motor voltages for one robot (chapter eq. 30: u_i = v_i + w).
# control -> sim_bridge or motor_board, one message per control tick.

# stamp: the sensor tick (encoder JointState stamp) this command answers, so the lockstep
#   simulator can match command and tick; frame_id: <team>/<robot>/base_link.
std_msgs/Header header

# Motor voltages of drive wheels 1..3 (wheel i mounted at (i-1)*120 deg in base_link) [V].
# Always finite and within +-u_max; a driver must refuse anything else.
float64[3] voltages

# Lockstep tick index of the sensor data this command answers (0 when not in lockstep) [-].
uint64 tick
