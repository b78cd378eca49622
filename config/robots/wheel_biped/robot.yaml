# Default robot: a wheel-legged biped (hip and knee per leg, a driven wheel at each foot),
# leg masses lumped into the single rigid body. SI units throughout.
# Mass (12 kg), the composite inertia about the CoM at the default stand posture, gravity, the
# wheel radius and the wheel torque limit are computed from the MJCF model next to this file.
name: wheel_biped

# The MuJoCo model (relative to this folder); its <mujoco model="..."> is this robot's name.
model: model.xml

# Coulomb friction coefficient wheel/ground [-]. The planner uses an inner pyramid (mu/sqrt(2)
# per axis would be conservative; here mu per axis, matching the seed).
friction: 0.8

# Contacts (the wheels' ground contact points), in a fixed order used by every array.
# kind: wheel (the contact point rolls along the body heading during stance, no sideways slip)
# or point (a foot that stays where it touched down).
contacts:
  - name: left_wheel
    kind: wheel
    # MJCF body whose collision sphere touches the ground (default: the contact's name); for
    # a wheel its own hinge is the wheel joint.
    body: left_wheel
    # Nominal contact position relative to the CoM in the body frame at stand [m]; z is set
    # by the stand height (contact on the ground, CoM at stand_height above it).
    nominal: [0.0, 0.15]
    # Kinematic reach box of the contact relative to the CoM, body frame [m]:
    # [[x_min, x_max], [y_min, y_max], [z_min, z_max]]. z_min = -(fully extended leg).
    reach: [[-0.08, 0.08], [0.10, 0.20], [-0.30, -0.12]]
  - name: right_wheel
    kind: wheel
    body: right_wheel
    nominal: [0.0, -0.15]
    reach: [[-0.08, 0.08], [-0.20, -0.10], [-0.30, -0.12]]

# Per-contact force limits.
# Normal force upper bound [N]: what the hip/knee motors can push at the stand posture.
max_normal_force: 150.0
# The force along a wheel's rolling direction is bounded by its motor's torque limit (the
# MJCF ctrlrange, 5 N m) over its radius (the collision sphere, 0.06 m).
# Largest wheel spin [rad/s]: with the radius it bounds how fast a rolling contact point moves
# (30 rad/s = 1.8 m/s). Lower it to keep the planned wheel motion gentle.
wheel_speed_limit: 30.0

# CoM height above the ground while standing [m]. The seed's 16-20 cm lie inside the range.
stand_height:
  default: 0.18
  min: 0.15
  max: 0.24

# Largest yaw change one jump may request [rad]; beyond a half turn the attitude
# parameterisation (ZYX) and the reach box stop being meaningful.
max_yaw: 3.14
