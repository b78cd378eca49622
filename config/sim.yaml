# MuJoCo simulation and controller parameters of sim_bridge (SI units, angles in rad).
# Loaded by sim_bridge.config.SimConfig; every key is optional (defaults in the code).

# Control tick [s]. Physics runs at the model timestep (1 ms); control every `control_dt`.
control_dt: 0.001

balance:
  # LQR weights on the linearised MuJoCo model (state = tangent of qpos, qvel).
  # Raise q_pitch / q_x for a stiffer stance; raise r_wheel to calm the wheels.
  q_x: 200.0         # forward position [1/m^2]
  q_pitch: 200.0     # base pitch [1/rad^2]
  q_yaw: 30.0        # heading [1/rad^2]
  q_vx: 20.0         # forward velocity [s^2/m^2]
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
  kp_pos: [200.0, 200.0, 300.0]    # [1/s^2]
  kd_pos: [25.0, 25.0, 30.0]       # [1/s]
  kp_att: [10, 10, 200.0]
  kd_att: [120, 120, 25.0]
  # QP: weight of the wrench error (force rows, torque rows) and pull towards planned forces.
  w_force: 1.0
  w_torque: 20.0
  w_plan: 0.002
  min_normal_force: 2.0           # [N] per wheel in stance
  # Wheel placement (roll the wheel under the body towards the plan's foot position).
  foot_kp: 20000.0                # [N/m] on the wheel position along the rolling null space
  foot_kd: 200.0                  # [N s/m]

flight:
  # Legs go to the posture of the plan's touchdown (little leg motion keeps the base level).
  leg_kp: 100.0
  leg_kd: 3.0
  # Added to the plan's touchdown CoM height for the landing posture [m] (longer leg, more
  # stroke to absorb the impact; capped at 0.28 m).
  landing_extension: 0.0
  wheel_speed_kd: 0.05            # wheel spin matched to the forward speed [N m s/rad]
  wheel_torque: 0.5               # wheel torque limit in flight [N m] (reaction pitches the base)

landing:
  touchdown_force: 15.0           # [N] total normal force that marks touchdown
  leg_kp: 150.0                   # softer legs absorb the impact (joint impedance)
  leg_kd: 5.0
  duration: 0.4                   # [s] of impedance before the normal stance gains return

fall:
  max_tilt: 0.7                   # |roll| or |pitch| beyond this is a fall [rad]

settle:
  # "Settled" = balanced again: |pitch| and speeds below these for `hold` seconds.
  pitch: 0.035
  speed: 0.10
  rate: 0.2
  hold: 0.3
  window: 2.0                     # must settle within this time after touchdown [s]
