# Default robot: a wheel-legged biped (hip and knee per leg, a driven wheel at each foot),
# leg masses lumped into the single rigid body. SI units throughout.
# The MuJoCo model sim_bridge/models/wheel_biped.xml is built against these numbers
# (test/test_sim_model.py checks mass and composite inertia at the stand posture).
name: wheel_biped

# Total mass [kg]. Heavier robots need proportionally larger force limits to jump as high.
mass: 12.0

# Composite body inertia about the CoM in the body frame at the nominal stand posture [kg m^2].
# Row-major 3x3, symmetric positive definite.
inertia:
  - [0.120, 0.0, 0.0]
  - [0.0, 0.080, 0.0]
  - [0.0, 0.0, 0.110]

# Gravity vector in the world frame [m/s^2].
gravity: [0.0, 0.0, -9.81]

# Coulomb friction coefficient wheel/ground [-]. The planner uses an inner pyramid (mu/sqrt(2)
# per axis would be conservative; here mu per axis, matching the seed).
friction: 0.8

# Contacts (the wheels' ground contact points), in a fixed order used by every array.
# kind: wheel (the contact point rolls along the body heading during stance, no sideways slip)
# or point (a foot that stays where it touched down).
contacts:
  - name: left_wheel
    kind: wheel
    # Nominal contact position relative to the CoM in the body frame at stand [m]; z is set
    # by the stand height (contact on the ground, CoM at stand_height above it).
    nominal: [0.0, 0.15]
    # Kinematic reach box of the contact relative to the CoM, body frame [m]:
    # [[x_min, x_max], [y_min, y_max], [z_min, z_max]]. z_min = -(fully extended leg).
    reach: [[-0.08, 0.08], [0.10, 0.20], [-0.30, -0.12]]
  - name: right_wheel
    kind: wheel
    nominal: [0.0, -0.15]
    reach: [[-0.08, 0.08], [-0.20, -0.10], [-0.30, -0.12]]

# Per-contact force limits.
# Normal force upper bound [N]: what the hip/knee motors can push at the stand posture.
max_normal_force: 150.0
# Horizontal force along the wheel's rolling direction is bounded by wheel torque / radius.
wheel_torque_limit: 5.0   # [N m]
wheel_radius: 0.06        # [m]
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
