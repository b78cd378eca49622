# MuJoCo simulation and controller parameters of sim_bridge (SI units, angles in rad).
# Loaded by sim_bridge.config.load_sim_config. This file holds the defaults: every key is here.
# A robot's own sim.yaml, a --config file and overrides may set any of them (a key not in this
# file is an error, and so is a value of another type than this file's).

# Physics time step [s]. It replaces the model's own (<option timestep>): MuJoCo's default and
# most Menagerie models have 2 ms, which would run the 1 kHz control loop at 500 Hz. 0 keeps
# the model's step (a warning says so when the control tick then differs from control_dt).
# Smaller steps make stiff contacts more accurate and the simulation slower.
timestep: 0.001
# Control tick [s]: control every `control_dt`, a whole number of physics steps.
control_dt: 0.001

balance:
  # LQR weights on the MuJoCo model linearised at the stand posture (mjd_transitionFD);
  # state = tangent of (qpos, qvel). Raise q_pitch / q_x for a stiffer stance; raise r_wheel
  # to calm the wheels.
  q_x: 500.0         # forward position [1/m^2]
  q_pitch: 200.0     # base pitch [1/rad^2]
  q_yaw: 30.0        # heading [1/rad^2]
  q_vx: 100.0        # forward velocity [s^2/m^2]
  q_pitch_rate: 2.0  # pitch rate [s^2/rad^2]
  q_yaw_rate: 1.0    # yaw rate [s^2/rad^2]
  r_wheel: 0.5       # wheel torque [1/(N m)^2]
  # Leg joint PD (hip, knee) around the stand posture, also folded into the linearisation.
  leg_kp: 300.0      # [N m/rad]
  leg_kd: 6.0        # [N m s/rad]
  # Roll is held by lengthening one leg and shortening the other: leg-length change per rad.
  roll_kp: 0.6       # [m/rad]
  roll_kd: 0.0       # [m s/rad] (damping through the legs excites the contact; keep ~0)
  # Largest rate of change of the commanded stand height [m/s].
  height_rate: 0.10

push:
  # Centroidal feedback on the plan error, added to the plan's feed-forward acceleration.
  kp_pos: [300.0, 300.0, 300.0]   # [1/s^2]  x (forward), y, z
  kd_pos: [60.0, 50.0, 30.0]      # [1/s]
  # Attitude: small P on the base angles, strong damping of the centroidal angular momentum
  # (legs included), so that the robot leaves the ground with the planned spin.
  kp_att: [10.0, 10.0, 200.0]     # [1/s^2] roll, pitch, yaw
  kd_att: [120.0, 120.0, 25.0]    # [1/s]
  # QP: weight of the wrench error (force rows, torque rows) and pull towards planned forces.
  w_force: 1.0
  w_torque: 20.0
  w_plan: 0.002
  min_normal_force: 2.0           # [N] per wheel in stance
  # Wheel placement: the wheels roll (rolling null space of the leg's contact Jacobian) to
  # the plan's feet midpoint, kept at the plan's offset from the CoM (foot_relative) so the
  # normal force has the planned lever arm, plus foot_pitch_kp per rad of pitch error
  # (nose up beyond the plan -> wheels further back), capped at foot_pitch_max.
  foot_kp: 20000.0                # [N/m]
  foot_kd: 200.0                  # [N s/m]
  foot_relative: true
  foot_pitch_kp: 0.05             # [m/rad]; 0.03-0.07 works, 0.2 robs the push
  foot_pitch_kd: 0.0              # [m s/rad]
  foot_pitch_max: 0.04            # [m]
  # Hip torque on base-pitch error (the legs' own motion turns the base) [N m/rad, N m s/rad].
  hip_pitch_kp: 20.0
  hip_pitch_kd: 0.1
  # Zero-order-hold plans (the kinodynamic formulation's): within this time before the plan's
  # take-off the push is released as soon as the measured CoM's ballistic apex, z + vz^2/2g,
  # reaches the plan's apex, so that an overshooting push does not carry on [s]. 0 releases
  # at the take-off knot only. Semi-implicit plans keep their early release (JumpState).
  apex_release_window: 0.03
  # Solver of the force QP: daqp (dual active set, exact, ~10x faster here) or osqp
  # (operator splitting to 1e-5; the forces differ from daqp's by its tolerance).
  qp_solver: daqp

flight:
  # Legs go to the posture of the plan's touchdown, re-solved for the current base pitch so
  # that the wheels land under the CoM (pitch compensation capped at max_pitch_comp).
  leg_kp: 100.0
  leg_kd: 3.0
  landing_extension: 0.0          # added to the touchdown CoM height [m] (capped at 0.28 m)
  max_pitch_comp: 0.5             # [rad]
  wheel_speed_kd: 0.05            # wheel spin matched to the forward speed [N m s/rad]
  # Wheels as reaction wheels: torque on the base-pitch error w.r.t. the plan.
  wheel_pitch_kp: 10.0            # [N m/rad]
  wheel_pitch_kd: 1.0             # [N m s/rad]
  wheel_torque: 5.0               # wheel torque limit in flight [N m]

landing:
  touchdown_force: 15.0           # [N] total normal force that marks touchdown
  # Share of the plan's landing phase tracked with the force QP (wheels rolling to the plan's
  # contact points, braking the forward speed); the wheel balance takes over for the rest,
  # where the plan is nearly at rest. 0 = balance from touchdown on.
  track_fraction: 0.8
  handover_time: 0.05             # [s] fade from the tracking torques to the balance's
  # Pitch off the plan beyond this hands over to the balance early [rad]: the wheel balance
  # catches a heavy or hard landing better than the tracking. Below ~0.1 fast landings are
  # handed over while still moving, which the balance does not take well; at 0.15 long jumps
  # at the envelope's edge (0.20 m up, 0.40 m forward) fell in 5 of 50 perturbed runs, at 0.20
  # in none (bench/edge_sweep.py), the benchmarked grids unchanged.
  max_pitch_error: 0.20
  leg_kp: 150.0                   # softer legs absorb the impact (joint impedance)
  leg_kd: 5.0
  duration: 0.4                   # [s] of impedance before the normal stance gains return
  pitch_recover_time: 0.4         # [s] to bring the touchdown pitch back to level

stance:
  # Robots on point feet (wheel robots use `balance`). Standing, a PD wrench on the CoM and the
  # base attitude is spread over the feet on the ground by the force QP (push, flight, landing
  # use the sections above). Every leg on the ground applies its foot's force plus its own
  # inverse dynamics (mass matrix x accelerations + gravity/Coriolis of the controller's model).
  # Stiffer gains pass more sensor noise into the torques (at 1000/60 the tick-to-tick torque
  # steps double) for no measurable gain in the jumps.
  kp_pos: [150.0, 150.0, 150.0]   # CoM position [1/s^2] x, y, z
  kd_pos: [25.0, 25.0, 25.0]      # CoM velocity [1/s]
  kp_att: [250.0, 250.0, 250.0]   # attitude [1/s^2] roll, pitch, yaw (times the inertia)
  kd_att: [30.0, 30.0, 30.0]      # angular rate [1/s] (times the inertia)
  joint_kd: 0.3                   # leg joint damping while standing [N m s/rad] (not in the
                                  # push: it brakes the extending legs)
  # Acceleration estimate of the legs' inertia torques: share of a new finite difference of the
  # measured velocities per tick [-] (1 = unfiltered; lower smooths sensor noise, lags more;
  # 0 drops the inertia torques and the push falls short).
  accel_filter: 0.3
  # Flight: the legs swing from their take-off posture to the plan's touchdown posture over
  # this share of the planned flight [-] (near 0 snaps them and pitches the body over) ...
  swing_fraction: 0.6
  swing_lift: 0.04                # ... with the feet raised this much halfway [m]

fall:
  max_tilt: 0.7                   # |roll| or |pitch| beyond this is a fall [rad]
  max_tilt_flight: 1.2            # the same in the air [rad]

settle:
  # "Settled" = balanced again: |pitch|, speeds and pitch rate below these for `hold` s.
  pitch: 0.035                    # [rad] (2 deg)
  speed: 0.10                     # [m/s]
  rate: 0.2                       # [rad/s]
  hold: 0.3                       # [s]
  window: 2.0                     # must settle within this time after touchdown [s]

plan_gate:
  # Every plan is checked against the robot the simulation drives before it is armed (sim_node,
  # `srb-jump sim`); a plan that fails a check is refused with the field and the bound, reported
  # on /sim/status, and the robot keeps balancing. The robot's own limits (force, friction,
  # reach, wheel torque and speed, stand range, yaw) come from its robot YAML; these are the
  # sizes and the allowances on top. Loosen an allowance only for plans of another solver that
  # are known to be safe; the planner's plans pass with orders of magnitude to spare.
  max_points: 2000             # knot times of a plan (N + 1) [-]; the planner's have ~51
  max_message_bytes: 2000000   # serialized JumpTrajectory [bytes]; 51 points are ~17 kB
  max_file_bytes: 20000000     # plan file read by `srb-jump sim --plan` [bytes]
  max_text: 128                # plan_id, robot and contact name length [characters]
  max_duration: 5.0            # plan length [s]; the planner's jumps last under 1 s
  min_dt: 0.0002               # smallest knot time step [s]
  mass_tolerance: 0.02         # |plan robot.mass - robot mass| / robot mass [-]
  inertia_tolerance: 0.05      # |plan robot.inertia - robot inertia| / |robot inertia| [-] (Frobenius)
  gravity_tolerance: 0.05      # |plan gravity - the simulation's gravity| [m/s^2]
  friction_tolerance: 0.02     # plan robot.friction may exceed the robot's by this share [-]
  force_margin: 0.05           # share above max_normal_force and wheel torque / radius [-]
  force_tolerance: 0.5         # [N] below zero normal force, outside the friction pyramid, in flight
  reach_margin: 0.02           # around each contact's reach box (relative to the CoM, body frame) [m]
  ground_tolerance: 0.01       # |height| of a stance contact point over the ground [m]
  wheel_slip: 0.002            # sideways move of a wheel per knot (wheels roll along the heading) [m]
  max_tilt: 0.35               # planned |roll| and |pitch| [rad] (the planner keeps 10 deg; a fall is 0.7)
  yaw_margin: 0.1              # planned |yaw| beyond the robot's max_yaw [rad]: a half turn
                               # may overshoot its goal by a few degrees in the landing
  max_com_distance: 2.0        # horizontal distance of CoM and contact points from the start [m]
  com_height: [0.05, 1.0]      # planned CoM height over the ground, min and max [m]
  start_tolerance: 0.002       # the plan starts at (0, 0, stand_height) at rest: [m], [m/s]
  final_speed: 0.05            # the plan ends at rest: largest CoM speed [m/s]
  final_rate: 0.1              # ... and angular rate [rad/s]
  # The plan's own dynamics: largest |residual| of the seed's Eqs 1-7 at any knot, with the
  # plan's mass, inertia, gravity and per-knot time steps. The planner's are below 1e-7; a
  # plan whose forces do not produce its motion would be tracked into a fall.
  dynamics:
    eq1: 1.0e-3                # CoM acceleration vs sum of forces / m + g [m/s^2]
    eq2: 1.0e-3                # moment balance I w_dot + w x I w - sum r x f [N m]
    eq3: 1.0e-4                # velocity update [m/s]
    eq4: 1.0e-3                # angular velocity update [rad/s]
    eq5_7: 1.0e-4              # Euler angle update from the angular velocity [rad]
    eq6: 1.0e-5                # position update [m]

result:
  # A jump result's `success` = no fall, settled (see `settle`) and these. Tighten them to
  # grade the tracking (bench/envelope.py uses 5 % and 2 cm); loosen for perturbed runs.
  apex_tolerance: 0.15         # |achieved - planned apex| / planned apex [-]
  apex_tolerance_min: 0.005    # ... but never below this [m] (very low jumps)
  landing_tolerance: 0.05      # horizontal touchdown CoM vs the plan's [m]
