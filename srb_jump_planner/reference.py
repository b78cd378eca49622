"""Jump phases, contact schedule, and the reference motion / cold initial guess.

Phases are small builders (push, flight, landing) that `make_schedule` concatenates into
per-knot arrays; the take-off rows link push to flight, the goal stance flight to landing.

The reference is a ballistic interpolation of the jump.

Push: cubic Hermite from rest at the stand height to the take-off state; flight: the exact
ballistic parabola; landing: cubic Hermite from touchdown back to rest at the goal. Knot
velocities and accelerations are the backward differences of the sampled positions, so the
guess satisfies Eqs 3 and 6 exactly and Eq 1 through the stance forces; it is the seed's
X_d, Ẋ_d, Ẍ_d as well as the solver's cold start.
"""

from dataclasses import dataclass

import numpy as np

from .rotation import rot_z
from .schedule import Phase


@dataclass(frozen=True)
class PhaseBlock:
    """One contact phase: its knots share which contacts are in stance and where they are.

    Phases are linked by explicit constraints of the formulation: the take-off height and
    speed rows on the last push knot (push -> flight), and the landing contacts, fixed at the
    goal stance, that the reach box and the final rest rows tie the body to (flight ->
    landing).
    """

    phase: Phase                # push | flight | landing
    knots: int                  # number of knots
    in_contact: tuple           # per contact: in stance during this phase
    feet: np.ndarray            # (C, 3) contact points on the ground, world frame (wheels:
                                # where they start the stance; point feet: for the stance)
    heading: tuple              # (cos ψ, sin ψ) wheel rolling direction of the stance
    dt: float                   # time step of the phase's knots [s]


def _block(phase, robot, spec, feet, heading):
    """The block of `phase`: its knots and step from the spec's schedule, its contact flag."""
    return PhaseBlock(phase, spec.schedule.n(phase), (phase.in_contact,) * robot.n_contacts,
                      feet, heading, spec.schedule.dt(phase))


def push_phase(robot, spec):
    """Stance on the start feet (nominal stance under the CoM at the origin, yaw 0)."""
    feet = np.array([[c.nominal[0], c.nominal[1], 0.0] for c in robot.contacts])
    return _block(Phase.PUSH, robot, spec, feet, (1.0, 0.0))


def landing_phase(robot, spec):
    """Stance on the goal feet: the nominal stance moved by (forward, lateral), turned by yaw."""
    nominal = np.array([[c.nominal[0], c.nominal[1], 0.0] for c in robot.contacts])
    feet = nominal @ rot_z(spec.yaw).T + np.array([spec.forward, spec.lateral, 0.0])
    heading = (float(np.cos(spec.yaw)), float(np.sin(spec.yaw)))
    return _block(Phase.LANDING, robot, spec, feet, heading)


def flight_phase(robot, spec):
    """No contact; the reported contact points are the touchdown points of the landing."""
    land = landing_phase(robot, spec)
    return _block(Phase.FLIGHT, robot, spec, land.feet, land.heading)


def jump_phases(robot, spec):
    """The jump as a sequence of phase builders: push, flight, landing."""
    return [push_phase(robot, spec), flight_phase(robot, spec), landing_phase(robot, spec)]


@dataclass(frozen=True)
class ContactSchedule:
    """Per-knot contact schedule (knots 1..N) and the contact points on the ground."""

    phase_index: np.ndarray     # (N,) Phase of each knot (0 push, 1 flight, 2 landing)
    in_contact: np.ndarray      # (N, C) bool
    feet: np.ndarray            # (N, C, 3) world contact points (touchdown points in flight)
    heading: np.ndarray         # (N, 2) wheel rolling direction (cos ψ, sin ψ) of the stance
    dt: np.ndarray              # (N,) time step of the interval that ends at each knot [s]
    takeoff_knot: int           # last push knot k_to (1-based knot index)

    @property
    def t(self):
        """Knot times t[0] = 0 .. t[N] [s]."""
        return np.concatenate([[0.0], np.cumsum(self.dt)])


@dataclass(frozen=True)
class ReferenceMotion:
    """Knot arrays of the ballistic interpolation (world frame).

    The tracking reference of the cost and the solver's cold guess; knot 0 is the initial
    state, N knots follow.
    """

    t: np.ndarray               # (N+1,) knot times [s]
    position: np.ndarray        # (N+1, 3) CoM position [m]
    euler: np.ndarray           # (N+1, 3) ZYX angles [rad]
    velocity: np.ndarray        # (N+1, 3) CoM velocity [m/s]
    omega: np.ndarray           # (N+1, 3) angular velocity [rad/s]
    acceleration: np.ndarray    # (N, 3) CoM acceleration of knots 1..N [m/s^2]
    omega_dot: np.ndarray       # (N, 3) angular acceleration of knots 1..N [rad/s^2]
    forces: np.ndarray          # (N, C, 3) contact forces [N]
    feet: np.ndarray            # (N, C, 3) contact points, wheels rolled with the CoM [m]
    rolled: np.ndarray          # (N, W) how far each wheel has rolled along the heading [m]


def _hermite(t, t1, y0, v0, y1, v1):
    """Cubic Hermite on [0, t1] (vectorised over the rows of y)."""
    s = np.clip(t / t1, 0.0, 1.0)[:, None]
    h00 = 2 * s**3 - 3 * s**2 + 1
    h10 = s**3 - 2 * s**2 + s
    h01 = -2 * s**3 + 3 * s**2
    h11 = s**3 - s**2
    return h00 * y0 + h10 * t1 * v0 + h01 * y1 + h11 * t1 * v1


def goal_pose(spec):
    """Final CoM position and ZYX angles [m, rad]."""
    return (np.array([spec.forward, spec.lateral, spec.stand_height]),
            np.array([0.0, 0.0, spec.yaw]))


def make_schedule(robot, spec, phases=None):
    """Per-knot arrays of a phase sequence (default: `jump_phases`)."""
    phases = jump_phases(robot, spec) if phases is None else phases
    rep = [ph.knots for ph in phases]
    return ContactSchedule(
        phase_index=np.repeat([int(ph.phase) for ph in phases], rep),
        in_contact=np.repeat(np.array([ph.in_contact for ph in phases], bool), rep, axis=0),
        feet=np.repeat(np.stack([ph.feet for ph in phases]), rep, axis=0),
        heading=np.repeat(np.array([ph.heading for ph in phases]), rep, axis=0),
        dt=np.repeat([ph.dt for ph in phases], rep),
        takeoff_knot=int(phases[0].knots))


def reference_motion(robot, spec, schedule):
    """The ballistic interpolation of `spec` on `schedule` (a ReferenceMotion)."""
    g = robot.g
    t_p, t_f, t_l = (spec.schedule.duration(p) for p in Phase)
    t = schedule.t
    dt = schedule.dt[:, None]
    goal_pos, goal_euler = goal_pose(spec)
    start = np.array([0.0, 0.0, spec.stand_height, 0.0, 0.0, 0.0])
    goal = np.concatenate([goal_pos, goal_euler])

    # Horizontal motion and yaw: constant rate in flight, uniform speed-up/slow-down in stance.
    span = t_p / 2 + t_f + t_l / 2
    rate = (goal - start) / span
    rate[2] = 0.0
    # Vertical: take off at the spec's take-off height with the speed of its flight rise.
    z_to = spec.takeoff_height
    v_e = spec.takeoff_speed
    to = start + rate * t_p / 2
    to[2] = z_to
    v_to = rate.copy()
    v_to[2] = v_e
    td = to + rate * t_f
    td[2] = z_to + v_e * t_f - 0.5 * g * t_f**2
    v_td = rate.copy()
    v_td[2] = v_e - g * t_f

    n = len(t) - 1
    x = np.empty((n + 1, 6))
    eps = 1e-9
    push = t <= t_p + eps
    land = t >= t_p + t_f - eps
    fly = ~push & ~land
    x[push] = _hermite(t[push], t_p, start, np.zeros(6), to, v_to)
    tau = t[fly] - t_p
    x[fly] = to + np.outer(tau, v_to)
    x[fly, 2] = z_to + v_e * tau - 0.5 * g * tau**2
    x[land] = _hermite(t[land] - t_p - t_f, t_l, td, v_td, goal, np.zeros(6))
    x[0], x[-1] = start, goal

    vel = np.zeros_like(x)
    vel[1:] = np.diff(x, axis=0) / dt
    acc = np.diff(vel, axis=0) / dt
    # Only yaw moves, so ω = (0, 0, ψ̇) exactly (E(α) with φ = θ = 0).
    pos, euler = x[:, :3], x[:, 3:]
    omega = np.zeros((n + 1, 3))
    omega[:, 2] = vel[:, 5]
    omega_dot = np.diff(omega, axis=0) / dt
    # Wheels roll with the CoM's motion along the heading from where their stance starts (push)
    # to where it ends (landing); point feet stay at the phase's points.
    feet = schedule.feet.copy()
    anchor = np.where((schedule.phase_index == Phase.PUSH)[:, None], pos[0, :2], pos[-1, :2])
    along = np.sum(schedule.heading * (pos[1:, :2] - anchor), axis=1)
    rolled = np.zeros((len(along), len(robot.rolling_contacts)))
    for j, i in enumerate(robot.rolling_contacts):
        stance = schedule.in_contact[:, i]
        feet[stance, i, :2] += (schedule.heading * along[:, None])[stance]
        rolled[stance, j] = along[stance]

    c = robot.n_contacts
    total = robot.mass * (acc[:, :3] - robot.gravity_vector)
    total[:, 2] = np.clip(total[:, 2], 0.0, c * robot.max_normal_force)
    forces = np.repeat(total[:, None, :] / c, c, axis=1) * schedule.in_contact[:, :, None]
    return ReferenceMotion(t=t, position=pos, euler=euler, velocity=vel[:, :3], omega=omega,
                           acceleration=acc[:, :3], omega_dot=omega_dot, forces=forces,
                           feet=feet, rolled=rolled)
