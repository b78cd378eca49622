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

# The plan gate: the last plan it refused (empty: none since start), why (the field and the
# bound it broke), and how many plans it has refused since start. A refused plan changes
# nothing: the robot keeps balancing with what was armed before.
string last_rejected_plan_id
string last_rejection
uint32 rejected_plans

# Messages the node refused on any topic or service it takes in: samples that could not be
# decoded, values out of range, handlers that failed. Plans the gate refused are counted in
# rejected_plans, not here. The last one names the topic or service and the reason.
uint32 rejected_messages
string last_rejected_message
