# The outcome of one executed jump, published once per jump by the simulator.

std_msgs/Header header
string plan_id
bool success
bool fell

# CoM rise above its start height [m].
float64 planned_apex
float64 achieved_apex
float64 apex_error

# Horizontal distance between planned and achieved landing point [m].
float64 landing_error
# Achieved minus planned yaw change [rad].
float64 yaw_error
float64 max_abs_pitch
float64 max_abs_roll
# RMS CoM position error while the plan ran [m].
float64 tracking_rms
# Balanced again within 2 s of touchdown.
bool settled
