# One knot of a planned jump. World frame (z up), SI units.

# Time of this knot since the start of the plan (knot 0 = the given initial state).
builtin_interfaces/Duration time_from_start

# CoM position and body orientation (quaternion, same attitude as `euler`).
geometry_msgs/Pose pose

# The seed's ZYX angles: x = roll phi, y = pitch theta, z = yaw psi [rad].
geometry_msgs/Vector3 euler

# CoM linear velocity and body angular velocity, both in the world frame.
geometry_msgs/Twist twist

# CoM linear and body angular acceleration, world frame (zero at knot 0).
geometry_msgs/Accel accel

# Ground reaction force per contact (order of JumpTrajectory.contact_names) [N], world frame.
geometry_msgs/Vector3[] forces

# Contact point per contact, world frame [m].
geometry_msgs/Point[] feet

# Contact schedule per contact.
bool[] in_contact

uint8 PHASE_PUSH=0
uint8 PHASE_FLIGHT=1
uint8 PHASE_LANDING=2
uint8 phase

# Per joint of JumpTrajectory.joint_names (empty without them): angle [rad], rate [rad/s] and
# the feed-forward motor torque that holds this knot's contact forces [N m].
float64[] joint_positions
float64[] joint_velocities
float64[] joint_efforts
