# Unitree Go2 from its URDF as ROS users get it: the example-robot-data package (pip
# `example-robot-data`, BSD-3-Clause), installed by the set-up; nothing of it is copied here.
# MuJoCo's URDF import reads it with what MuJoCo needs added by the loader (see
# srb_jump_planner/model_import.py; each addition is printed once): its Collada (.dae)
# visuals dropped (the STL collision meshes are drawn), a free joint on the root link `base`,
# motors from the joints' effort limits (23.7 N m hip and thigh, 45.43 N m knee), a floor, and
# spheres for the foot meshes of the contact bodies. SI units.
name: go2_urdf

# package:// resolves through robot.yaml `package_path`, $SRB_JUMP_PACKAGE_PATH,
# $AMENT_PREFIX_PATH/share and <site-packages>/cmeel.prefix/share (where pip puts this one).
model: package://example-robot-data/robots/go2_description/urdf/go2.urdf

# Coulomb friction foot/ground [-] the planner assumes (and the simulator gives the feet).
friction: 0.8

# Normal force upper bound per foot [N]. The robot weighs 158 N (16.1 kg); a foot holds
# about 200 N vertically at the stand posture within the knee's 45.43 N m.
max_normal_force: 150.0

# The feet are the links FL_foot ... (fixed to the calves 0.213 m below the knee); their
# collision mesh is replaced by a sphere (radius 22.5 mm). nominal and reach as the
# Menagerie Go2's (test/robots/menagerie_go2/robot.yaml): the same legs.
contacts:
  - name: front_left
    kind: point
    body: FL_foot
    nominal: [0.19, 0.142]
    reach: [[0.10, 0.28], [0.062, 0.222], [-0.37, -0.20]]
  - name: front_right
    kind: point
    body: FR_foot
    nominal: [0.19, -0.142]
    reach: [[0.10, 0.28], [-0.222, -0.062], [-0.37, -0.20]]
  - name: rear_left
    kind: point
    body: RL_foot
    nominal: [-0.19, 0.142]
    reach: [[-0.28, -0.10], [0.062, 0.222], [-0.37, -0.20]]
  - name: rear_right
    kind: point
    body: RR_foot
    nominal: [-0.19, -0.142]
    reach: [[-0.28, -0.10], [-0.222, -0.062], [-0.37, -0.20]]

# CoM height above the ground while standing [m]. The URDF has no standing pose: the stand
# solver starts from the joints at zero (the knees at their stop).
stand_height:
  default: 0.27
  min: 0.24
  max: 0.31

# Largest yaw change one jump may request [rad].
max_yaw: 3.14
