# Jump planner settings (the NLP of DESIGN.md section 2). SI units; "knot" = one time step.
# Every value can be overridden per request where the JumpSpec has a field for it.

# Robot to plan for: a name (config/robots/NAME.yaml) or a path to a robot YAML file (a
# relative path is taken from the folder of this file). The planner node and `srb-jump plan`
# read it unless a robot is given explicitly.
robot: wheel_biped

# NLP solver: ipopt | fatrop. fatrop exploits the stage structure and needs the condensed
# formulation; ipopt solves either. Switch to ipopt when fatrop reports restoration failures.
solver: fatrop

# Transcription: seed (the seed's per-knot [Xdd, Xd, X, F] vector, solved by ipopt) |
# condensed (multiple shooting, state [p, euler, v, omega], control [F, euler_rate]) |
# kinodynamic (condensed plus the legs: joint angles per knot within the MJCF ranges, contact
# points from the legs' kinematics, motor torque limits, wheels rolling where the body points;
# settings in `kinodynamic` below).
formulation: condensed

# Dynamics model: srb (full single rigid body, Eqs 1-7) | xyz (the seed's translation-only
# variant: no attitude, no moment balance; turn jumps are rejected).
model: srb

# Knots per phase [-]. The counts are fixed, so one built NLP serves every request of the
# robot; each phase's time step is a parameter (phase duration / knots). More knots give finer
# plans and slower solves (about linear in the total).
knots:
  push: 18
  flight: 14
  landing: 18

# Largest |roll| and |pitch| of the planned body [deg]. Lower keeps the body flatter at the
# price of less reachable jumps (forward force then needs the wheels further behind the CoM).
max_tilt_deg: 10.0

# Cost on the rolling speed of wheel contacts [s^2/m^2]: keeps the wheels from rolling back
# and forth without need. Raise it for calmer wheels; 0 leaves their motion to the forces.
rolling_weight: 0.02

# Default phase durations [s]. Push must be long enough to crouch and extend: raise it for
# jumps close to the height bound. Landing must absorb the touchdown speed within the stroke.
# flight: null derives the flight time from the flight rise (t = 2 sqrt(2 h_f / g), h_f the
# apex rise over the take-off height, see takeoff_fraction).
durations:
  push: 0.25
  flight: null
  landing: 0.30

# Take-off CoM height [-, fraction of the legs' travel above the stand height]. A request's
# height (apex rise over the stand height) is split into the lift of the push and the
# ballistic flight rise: lift = min(takeoff_fraction * (leg_extension - stand_height),
# height / 2), flight rise = height - lift, take-off height = stand_height + lift. Raise it
# for lower take-off speeds and push forces (a longer push stroke: with 0.6 instead of 0.8
# jumps of 0.25 m from a 0.24 m stand and 0.278 m from any stand were infeasible); lower it
# to keep the legs further from full extension (the knee stop) at take-off. Range [0, 1).
takeoff_fraction: 0.8

# Cost weights (seed cost: tracking of X_d, Xd_d, Xdd_d plus F' W_f F), per knot.
# Units are 1/(unit of the tracked quantity)^2. Raise a tracking weight to pull the motion
# towards the reference (ballistic interpolation); raise force to get smoother, lower forces.
weights:
  position: [1.0, 1.0, 1.0]      # [1/m^2]
  euler: [1.0, 1.0, 1.0]         # [1/rad^2] roll, pitch, yaw
  velocity: [0.1, 0.1, 0.1]      # [s^2/m^2]
  omega: [0.01, 0.01, 0.01]      # [s^2/rad^2]
  acceleration: [1.0e-3, 1.0e-3, 1.0e-3]   # [s^4/m^2] smoothness of the CoM motion
  omega_dot: [1.0e-4, 1.0e-4, 1.0e-4]      # [s^4/rad^2] smoothness of the rotation
  force: [1.0e-4, 1.0e-4, 1.0e-5]          # [1/N^2] force regularisation per axis x, y, z

# Wall-clock limit for a whole request [s]: the solver and, when it fails, the fallback
# solver, which only gets the time that is left (IPOPT stops itself there; fatrop has no
# clock option and is bounded by fatrop_max_iter). A request that succeeds within it is a
# success; one that does not is SolverError(timeout=True) (TIMEOUT at the service). Grid
# jumps take 15-60 ms with fatrop; long jumps that need the fallback about 0.5-0.8 s.
time_limit_s: 2.0

# Convergence tolerance of the solver (KKT error) [-]. The plan's dynamics residuals are of
# this order; tighter costs iterations.
tolerance: 1.0e-7

# Iteration cap of IPOPT [-]. Converged default solves need ~10-30 iterations; jumps near
# the height bound can need ~150.
max_iter: 300

# Iteration cap of fatrop [-]. When fatrop stalls it rarely recovers; a low cap leaves time
# for the fallback solver.
fatrop_max_iter: 50

# How many built NLPs to keep [-]. One NLP (about 0.6 s to build, a few tens of MB) serves
# every request with the configured knots and weights; only requests with other cost weights
# (CLI, scripts) build another. The least recently used is dropped beyond this number.
max_built_nlps: 4

# Solver that gets the same NLP when the first one fails: ipopt | null (fail instead).
# fatrop is fastest on ordinary jumps but has no restoration phase as robust as IPOPT's.
fallback_solver: ipopt

# Start from the previous solution (primal and constraint multipliers) of the NLP [bool].
# Measured over 20 varied requests on the one built NLP: 9.05 iterations warm against 9.2 cold
# and no faster solves (the barrier restarts at mu_init), so it is off; turn it on for streams
# of requests that change little. --repeat always starts cold.
warm_start: false

# Expand the NLP to scalar (SX) graphs before solving [bool]: much faster function
# evaluations, slightly slower construction. Turn off only to debug.
expand: true

# IPOPT linear solver [mumps]: the one shipped in the casadi wheel.
linear_solver: mumps

# The legs of formulation kinodynamic (ignored by the others).
kinodynamic:
  # Kept off each joint stop of the MJCF ranges [rad]. Larger keeps the plan further from the
  # stops (room for the tracking controller), at the price of a smaller reach.
  joint_margin: 0.05
  # Cost on joint speeds where a leg is in the air [s^2/rad^2] (in stance the contact fixes
  # them): smooth flight postures. Raise it for calmer swings; 0 leaves them arbitrary.
  joint_rate_weight: 1.0e-3
  # The robot's reach box (robot.yaml) stays a coarse bound beside the legs' kinematics; each
  # face moved out by this much [m]. At 0 it still binds the far jumps (the 0.45 m forward
  # jumps, the quadruped's turns) before a joint does; raise it to let the joints' ranges
  # and torques decide (the spec's reach-based refusals stay as they are).
  reach_margin: 0.0
  # Share of each limit the plan leaves to the tracking controller [-]: the plan's normal
  # forces, wheel rolling forces and motor torques stay within (1 - force_headroom) of
  # max_normal_force, the wheel torque and each motor's limit. Without it a push planned at
  # the limit leaves the feedback no room, and the legs' own dynamics take part of the force
  # (the high jumps then rise 5-10 % short). Range [0, 0.5].
  force_headroom: 0.0
  # fatrop stops at an acceptable point when its KKT error stays below acceptable_tol [-] for
  # acceptable_iter [-] iterations in a row, the constraints within `tolerance` (as IPOPT's
  # Solved_To_Acceptable_Level). The legs' curvature can stall its dual convergence just
  # above `tolerance` (turns of 3 rad, the lateral jumps of the biped); a normal solve passes
  # from 1e-5 to `tolerance` in two or three iterations and never stops here.
  acceptable_tol: 1.0e-5
  acceptable_iter: 8
