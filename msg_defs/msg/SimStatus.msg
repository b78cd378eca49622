# State of the simulator's controller.

std_msgs/Header header

string MODE_STANDING="STANDING"
string MODE_ARMED="ARMED"
string MODE_PUSH="PUSH"
string MODE_FLIGHT="FLIGHT"
string MODE_LANDING="LANDING"
string MODE_FALLEN="FALLEN"
string mode

# Plan armed for the next trigger (empty: none).
string armed_plan_id
# Commanded CoM height while standing [m].
float64 stand_height
# Simulated time since the last reset [s].
float64 sim_time
# Simulated time / wall time over the last status period.
float64 real_time_factor
