# Quadruped: a Mini-Cheetah-class robot (about 9 kg, four 3-DoF legs with point feet) for
# pronking jumps, all four feet together. SI units throughout.
# Mass, the composite inertia about the CoM at the default stand posture (body frame) and
# gravity are computed from the MJCF model; they are not repeated here.
name: quadruped            # must equal <mujoco model="..."> of the model

# MJCF model next to this file: bodies, joints, motors and their torque limits, foot spheres.
model: model.xml

# Coulomb friction coefficient foot/ground [-] the planner assumes, used per axis (pyramid).
# The model's floor and feet have 0.8; lower it to plan with a margin against slipping.
friction: 0.8

# Normal force upper bound per foot [N]: the vertical force a leg holds within its motor limits
# anywhere in its reach box (at least 121 N, at the deepest crouch with the foot at the far x
# corner; 165 N at the stand posture). A full friction force on top of it can exceed the hip and
# knee limits at the box corners; the pronks plan far below it (at most about 85 N, 40 % of a
# motor limit). Raising it allows higher jumps but lets the plan ask for torques the motors do
# not have.
max_normal_force: 120.0

# Contacts (the feet), in a fixed order used by every per-contact array.
# kind: point (a foot that stays where it touched down for the whole stance).
# body: MJCF body of the foot; contact point = body origin - sphere radius * z_world.
# nominal: (x, y) of the contact relative to the CoM in the body frame at stand [m]; the feet
#   stand under the hips (hip at x = +-0.19, leg plane 0.06 m outside the abad axis at
#   y = +-0.05); z follows from the stand height.
# reach: box of the contact relative to the CoM in the body frame [m],
#   [[x_min, x_max], [y_min, y_max], [z_min, z_max]]; -z_min is the extended leg (the highest
#   take-off; the knee stays 0.29 rad or more off its stop), -z_max the deepest crouch. Every
#   point of a box is reachable within the joint ranges (at least 0.2 rad from any stop).
#   x: +-0.09 m around the hip. y: 0.08 m inwards and outwards of the stance: a turn jump yaws
#   the body over feet that stay put during the push, and with less room (0.05 m) fatrop
#   stalled on the turn of 90 deg combined with a forward jump (IPOPT fallback). Narrower boxes
#   make the plans more conservative; wider ones than the legs reach make them untrue.
contacts:
  - name: front_left
    kind: point
    body: front_left_foot
    nominal: [0.19, 0.11]
    reach: [[0.10, 0.28], [0.03, 0.19], [-0.35, -0.17]]
  - name: front_right
    kind: point
    body: front_right_foot
    nominal: [0.19, -0.11]
    reach: [[0.10, 0.28], [-0.19, -0.03], [-0.35, -0.17]]
  - name: rear_left
    kind: point
    body: rear_left_foot
    nominal: [-0.19, 0.11]
    reach: [[-0.28, -0.10], [0.03, 0.19], [-0.35, -0.17]]
  - name: rear_right
    kind: point
    body: rear_right_foot
    nominal: [-0.19, -0.11]
    reach: [[-0.28, -0.10], [-0.19, -0.03], [-0.35, -0.17]]

# CoM height above the ground while standing [m]. The model's stand keyframe is the default.
# Higher stands leave less stroke for the push (take-off at most at -z_min); lower ones bend
# the knees further and raise the knee torque per newton.
stand_height:
  default: 0.27
  min: 0.22
  max: 0.30

# Largest yaw change one jump may request [rad]; beyond a half turn the attitude
# parameterisation (ZYX) and the reach box stop being meaningful.
max_yaw: 3.14
