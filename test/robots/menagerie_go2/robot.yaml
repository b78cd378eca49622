# Unitree Go2 as MuJoCo Menagerie ships it (unitree_go2/go2.xml and scene.xml, BSD-3-Clause,
# LICENSE beside this file), with only its visual meshes removed (the <mesh> assets and the
# geoms that use them): the mesh files are not part of this folder. Its collision geoms are
# in group 3, which the renderer shows when a model has no visible geom. SI units.
name: go2                  # any name; the scene's model is called "go2 scene"

# The scene includes the robot and holds the floor; `model: go2.xml` works too (the loader
# then adds a floor plane). The floating base (the body with the free joint) and the floor
# (the world's plane) are found in the model.
model: scene.xml

# Keyframe that seeds the stand-posture solver (Menagerie's standing pose).
keyframe: home

# Coulomb friction foot/ground [-] the planner assumes (the foot geoms have 0.8).
friction: 0.8

# Normal force upper bound per foot [N]. The robot weighs 149 N (15.2 kg); a foot holds
# about 200 N vertically at the stand posture within the knee's 45.43 N m. Raising it allows
# higher jumps but lets the plan ask for torques the motors do not have.
max_normal_force: 150.0

# The feet are the sphere geoms FL, FR, RL, RR (radius 0.022 m) on each calf, 0.213 m below
# the calf's origin: the contact point is the sphere's centre less its radius.
# nominal: (x, y) of the foot from the CoM at stand, body frame [m], as the `home` keyframe
#   stands (feet under the hips, 0.142 m to each side).
# reach: box of the foot from the CoM, body frame [m]; -z_min is the extended leg (the knee
#   0.3 rad off its stop at -0.84 rad), -z_max the deepest crouch. x: +-0.09 m around the
#   hip; y: 0.08 m inwards and outwards of the stance.
contacts:
  - name: front_left
    kind: point
    geom: FL
    nominal: [0.19, 0.142]
    reach: [[0.10, 0.28], [0.062, 0.222], [-0.37, -0.20]]
  - name: front_right
    kind: point
    geom: FR
    nominal: [0.19, -0.142]
    reach: [[0.10, 0.28], [-0.222, -0.062], [-0.37, -0.20]]
  - name: rear_left
    kind: point
    geom: RL
    nominal: [-0.19, 0.142]
    reach: [[-0.28, -0.10], [0.062, 0.222], [-0.37, -0.20]]
  - name: rear_right
    kind: point
    geom: RR
    nominal: [-0.19, -0.142]
    reach: [[-0.28, -0.10], [-0.222, -0.062], [-0.37, -0.20]]

# CoM height above the ground while standing [m] (the `home` keyframe stands at 0.27).
stand_height:
  default: 0.27
  min: 0.24
  max: 0.31

# Largest yaw change one jump may request [rad].
max_yaw: 3.14
