# A planned jump: the knots of the single-rigid-body trajectory and how it was solved.

std_msgs/Header header

# Unique per solve; SimStatus and JumpResult refer to it.
string plan_id

# Robot the plan was made for (config/robots/<robot>.yaml).
string robot
float64 mass
# Body-frame inertia about the CoM, row-major 3x3 [kg m^2].
float64[9] inertia
float64 friction
geometry_msgs/Vector3 gravity

string[] contact_names

# Knot 0 is the initial state; each point's time_from_start is its knot time (every phase has
# its own time step). dt is the flight phase's step [s].
float64 dt
float64 stand_height
# How positions follow from velocities between knots: "semi_implicit_euler" (the seed's
# p(k) = p(k-1) + dt v(k); empty means this) or "zero_order_hold" (p(k) = p(k-1) +
# dt (v(k-1) + v(k)) / 2, exact for forces held over each step).
string integration
JumpTrajectoryPoint[] points

# Phase boundaries [s since start]: push ends at lift-off, flight ends at touchdown.
float64 t_liftoff
float64 t_touchdown
float64 t_end

# The request the plan answers.
string jump_type
float64 height
float64 forward
float64 lateral
float64 yaw

# Solver name (ipopt, fatrop), transcription (seed, condensed), its status and cost.
string solver
string formulation
string solver_status
bool solver_success
uint32 iterations
# Wall time of the solve [s].
float64 solve_time

# Joints of the robot's MJCF model along the plan (empty: the plan has none, e.g. a
# planning-only robot): the leg hinges of every contact in contact order, then the wheels'
# spin joints. Every point carries one joint position, velocity and effort per name.
string[] joint_names
