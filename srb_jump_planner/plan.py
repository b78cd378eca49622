"""JumpPlan: the solved jump trajectory and its JSON file format ``srb_jump_plan/2``.

Conventions: SI units, world frame z up, angles ZYX (roll φ, pitch θ, yaw ψ, R = Rz(ψ)Ry(θ)Rx(φ)),
angular velocity ω and forces in the world frame. N knots k = 1..N; each phase has its own
time step (its duration over its fixed number of knots), dt(k) = t[k] - t[k-1]; knot 0 is the
given initial state (CoM at (0, 0, stand_height), yaw 0, at rest). The last knot
is at rest at the stand height, displaced by (forward, lateral) and rotated by yaw.

Discretisation (the seed's Eqs 1-7, semi-implicit Euler; written once in
`srb_jump_planner.dynamics`, summarised here): knot k holds Ẍ(k), Ẋ(k), X(k), F(k);
the force F(k) acts over the interval (t[k-1], t[k]] and produces the acceleration of knot k:

    p̈(k) = Σ_i f_i(k)/m + g
    I_w ω̇(k) + ω(k-1) × I_w ω(k-1) = Σ_i (foot_i(k) − p(k)) × f_i(k)
        with I_w = R(α(k-1)) I_body R(α(k-1))ᵀ
    ṗ(k) = ṗ(k-1) + dt(k) p̈(k),   ω(k) = ω(k-1) + dt(k) ω̇(k)
    p(k) = p(k-1) + dt(k) ṗ(k),   α(k) = α(k-1) + dt(k) E(α(k)) ω(k)

Because of this scheme the velocity of knot k is the mean velocity over (t[k-1], t[k]]; in
flight the knots lie exactly on the ballistic parabola that leaves p(k_to) at t[k_to] with
velocity ṗ(k_to) + g dt/2 (k_to = last push knot, dt the flight phase's step).

A plan's `integration` names how its positions follow (`srb_jump_planner.dynamics`):
"semi_implicit_euler" is the scheme above (the seed's; the default, and what a file without
the key means); "zero_order_hold" replaces Eq 6 by p(k) = p(k-1) + dt(k) (ṗ(k-1) + ṗ(k)) / 2,
exact for forces held over each interval, so knot states are the instantaneous ones and the
take-off leaves p(k_to) with ṗ(k_to) itself (the kinodynamic formulation's plans).

JSON keys (arrays are nested lists; N = number of knots, C = number of contacts):

    format          "srb_jump_plan/2" (written); "srb_jump_plan/1" files (no `joints`) load
    plan_id         string, unique per solve
    robot           {name, mass [kg], inertia (3x3 body frame, kg m^2), contact_names (C),
                     friction, max_normal_force [N], max_rolling_force [N]}
    gravity         [gx, gy, gz] m/s^2
    dt              time step of the flight phase [s] (each phase's step is in `phases`)
    stand_height    CoM height over the ground at rest [m]
    integration     "semi_implicit_euler" | "zero_order_hold" (see above; absent: the first)
    t               (N+1) knot times [s], t[0] = 0 is the initial state
    position        (N+1)x3 CoM position [m]
    euler           (N+1)x3 ZYX angles [φ, θ, ψ] [rad]
    velocity        (N+1)x3 CoM velocity [m/s]
    omega           (N+1)x3 angular velocity, world frame [rad/s]
    acceleration    N x3 CoM acceleration of knots 1..N [m/s^2]
    omega_dot       N x3 angular acceleration of knots 1..N [rad/s^2]
    forces          N x C x 3 contact forces on the robot, world frame [N] (zero in flight)
    in_contact      N x C booleans
    foot_positions  N x C x 3 contact points on the ground, world frame [m]; in flight the
                    touchdown points of the landing. Wheels roll: their points move along
                    the heading during a stance; point feet stay where they touched down
    phase_index     N ints: 0 push (stance), 1 flight, 2 landing (stance)
    phases          [{name: "push"|"flight"|"landing", t_start, t_end [s], dt [s], knots}]
    takeoff         {knot, time, position, velocity} ballistic take-off state (see above)
    metrics         {rise [m] (apex over the start (stand) height: the requested `height`),
                     flight_rise [m] (apex over the take-off height, v_z^2 / 2g of the
                     take-off state), apex_height [m] (CoM height at the apex),
                     takeoff_height [m] (CoM height at take-off), flight_time [s],
                     ballistic_flight_time [s] (2 v_z / g of the take-off state),
                     peak_force [N] (largest per-contact force norm), forward, lateral [m],
                     yaw [rad] (achieved), max_abs_roll, max_abs_pitch [rad],
                     max_force_step [N] (largest knot-to-knot change of a force component
                     within a stance phase), max_wheel_travel [m] (largest distance a wheel
                     rolls within a stance)}; older files also have apex_over_stand (the
                     rise under its former name), read as the rise and no longer written
    solver          {name, fallback_from (the solver that failed first, or null),
                     formulation, model, status, success, iterations, solve_time_s (all
                     attempts of the request), setup_time_s, solve_times_s (list; one per
                     repeat), time_limit_s, cost}
    request         the resolved JumpSpec: jump_type, height, forward, lateral, yaw,
                    stand_height, <phase>_duration, dt_<phase>, n_<phase> (the schedule),
                    flight_from_rise, takeoff_height, flight_rise, robot_name, g, weights
    joints          (new in /2) the joint trajectory of the robot's MJCF model, or null (a
                    planning-only robot, or not computed): {names (J) MJCF joint names: the
                    leg hinges of every contact in contact order (base to contact), then the
                    wheels' spin joints in contact order; position (N+1)xJ [rad], velocity
                    (N+1)xJ [rad/s], effort (N+1)xJ feed-forward motor torques [N m];
                    source "nlp" | "ik" (the NLP's joint angles, or inverse kinematics of
                    the contact points); max_contact_error [m] (largest distance between a
                    stance contact point of the plan and that of the joint angles)}. Row k is
                    knot k, on the knot times `t`; see `srb_jump_planner.joint_plan`.

Unknown values are null. A "srb_jump_plan/1" file loads with `joints` None: loading never
needs the robot's model; `joint_plan.attach_joints(plan, robot)` computes them for a known
robot. The phases and their indices are `srb_jump_planner.schedule.Phase`.

Writers also offer CSV (one row per knot) and a C header; see srb_jump_planner.export.

`JumpPlan` is the one plan type of the package: the planner returns it, the simulator executes
it, message conversion and bag analysis read and write it. Each object of the file is a frozen
record (`PlanRobot`, `PhaseSpan`, `Takeoff`, `PlanMetrics`, `SolverInfo`, `JumpRequest`,
`JointTrajectory`);
dicts exist only at the JSON edge (`to_dict`, `load_plan`). `load_plan` reads one from a file,
its parsed JSON object or a plan object and checks its *form* (every field there with the
right type and shape, within size limits) and says which field is not; whether the numbers
are safe to execute on a robot is `sim_bridge.plan_gate`'s job.
"""

import json
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from .dynamics import INTEGRATIONS, SEMI_IMPLICIT
from .planner_config import Weights
from .safe_io import write_atomic
from .schedule import PHASE_NAMES, PHASES, Phase, Schedule

FORMAT = "srb_jump_plan/2"     # what `to_dict` and `save_json` write
FORMATS = ("srb_jump_plan/1", FORMAT)   # what `load_plan` reads (/1: no joints)
# Size limits of plans read by `load_plan` (the simulator passes its plan_gate values).
MAX_POINTS = 2000             # knot times N + 1
MAX_JOINTS = 256              # joints of a joint trajectory (64 contacts x 3 hinges + wheels)
# 2000 knot times of 48 contacts with 3-hinge legs (144 joints) are 38.4 MB (safe_io).
MAX_FILE_BYTES = 50_000_000   # plan file size [bytes]

__all__ = ["FORMAT", "FORMATS", "PHASE_NAMES", "JointTrajectory", "JumpPlan", "JumpRequest",
           "PhaseSpan", "PlanMetrics", "PlanRobot", "SolverInfo", "Takeoff", "load_plan",
           "read_plan_file"]


# ---- the sub-records of a plan (the objects of the JSON file) ------------------------------

@dataclass(frozen=True)
class PlanRobot:
    """The robot a plan was made for (`robot` of the file); C contacts in array order."""

    name: str
    mass: float                         # [kg]
    inertia: tuple                      # 3 x 3 body-frame inertia about the CoM [kg m^2]
    contact_names: tuple                # (C,)
    friction: float                     # Coulomb coefficient [-]
    contact_kinds: tuple = None         # (C,) wheel | point (None: not known, e.g. a message)
    max_normal_force: float = None      # per contact [N]
    max_rolling_force: float = None     # along a wheel's rolling direction [N]

    @classmethod
    def of_robot(cls, robot):
        """The record of a RobotConfig."""
        return cls(name=robot.name, mass=float(robot.mass),
                   inertia=tuple(tuple(float(v) for v in row) for row in robot.inertia),
                   contact_names=tuple(robot.contact_names), friction=float(robot.friction),
                   contact_kinds=tuple(c.kind for c in robot.contacts),
                   max_normal_force=float(robot.max_normal_force),
                   max_rolling_force=float(robot.max_rolling_force))

    def to_dict(self):
        """The `robot` object of the file."""
        return {"name": self.name, "mass": self.mass, "inertia": [list(r) for r in self.inertia],
                "contact_names": list(self.contact_names),
                "contact_kinds": None if self.contact_kinds is None else list(self.contact_kinds),
                "friction": self.friction, "max_normal_force": self.max_normal_force,
                "max_rolling_force": self.max_rolling_force}


@dataclass(frozen=True)
class PhaseSpan:
    """One phase of a plan (`phases[]` of the file): its times and knots."""

    phase: Phase
    t_start: float              # [s]
    t_end: float                # [s]
    dt: float = None            # time step of its knots [s] (None: not in the file)
    knots: int = None           # [-]

    @property
    def name(self):
        """The phase's name in files: push | flight | landing."""
        return self.phase.label

    def to_dict(self):
        """The `phases[]` object of the file."""
        return {"name": self.name, "t_start": self.t_start, "t_end": self.t_end, "dt": self.dt,
                "knots": self.knots}


@dataclass(frozen=True)
class Takeoff:
    """The ballistic take-off state (`takeoff` of the file), see the module docstring."""

    knot: int                   # last push knot k_to
    time: float                 # t[k_to] [s]
    position: tuple             # CoM position at k_to [m]
    velocity: tuple             # velocity of the parabola through the flight knots [m/s]

    @classmethod
    def of_knots(cls, t, position, velocity, knot, dt_flight, gravity,
                 integration=SEMI_IMPLICIT):
        """The take-off of knot arrays: it leaves p(k_to) with v(k_to) + g dt_flight / 2.

        With zero-order-hold integration knot velocities are instantaneous: v(k_to) itself.
        """
        v = np.asarray(velocity[knot], dtype=float)
        if integration == SEMI_IMPLICIT:
            v = v + 0.5 * dt_flight * np.asarray(gravity, dtype=float)
        return cls(knot=int(knot), time=float(t[knot]),
                   position=tuple(float(x) for x in position[knot]),
                   velocity=tuple(float(x) for x in v))

    @property
    def height(self):
        """CoM height at take-off [m]."""
        return self.position[2]

    def flight_rise(self, g):
        """Apex of the flight over the take-off height, v_z^2 / 2g [m] (g [m/s^2])."""
        return max(self.velocity[2], 0.0) ** 2 / (2 * g)

    def flight_time(self, g):
        """Time of the ballistic flight back to the take-off height, 2 v_z / g [s]."""
        return 2 * max(self.velocity[2], 0.0) / g

    def to_dict(self):
        """The `takeoff` object of the file."""
        return {"knot": self.knot, "time": self.time, "position": list(self.position),
                "velocity": list(self.velocity)}


@dataclass(frozen=True)
class PlanMetrics:
    """What the plan achieves (`metrics` of the file); None where a file does not say."""

    rise: float = None                  # apex over the start (stand) height [m]
    flight_rise: float = None           # apex over the take-off height [m]
    apex_height: float = None           # CoM height at the apex [m]
    flight_time: float = None           # planned flight [s]
    ballistic_flight_time: float = None  # 2 v_z / g of the take-off [s]
    peak_force: float = None            # largest per-contact force norm [N]
    forward: float = None               # achieved displacement [m]
    lateral: float = None               # [m]
    yaw: float = None                   # achieved heading change [rad]
    takeoff_height: float = None        # CoM height at take-off [m]
    max_abs_roll: float = None          # [rad]
    max_abs_pitch: float = None         # [rad]
    max_force_step: float = None        # knot-to-knot force change within a stance [N]
    max_wheel_travel: float = None      # largest roll of a wheel within a stance [m]

    def to_dict(self):
        """The `metrics` object of the file."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class SolverInfo:
    """How the plan was solved (`solver` of the file); None where a file does not say."""

    name: str = None                    # ipopt | fatrop
    fallback_from: str = None           # the solver that failed first (None: none failed)
    formulation: str = None             # seed | condensed
    model: str = None                   # srb | xyz
    status: str = None                  # the solver's return status
    success: bool = None
    iterations: int = None
    solve_time_s: float = None          # all attempts of the request [s]
    setup_time_s: float = None          # NLP construction paid by this request [s]
    nlp_setup_time_s: float = None      # NLP construction [s]
    solve_times_s: tuple = None         # one per repeat [s]
    warm_start: bool = None
    cost: float = None
    n_variables: int = None
    n_constraints: int = None
    time_limit_s: float = None          # [s]

    def to_dict(self):
        """The `solver` object of the file."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        if self.solve_times_s is not None:
            out["solve_times_s"] = list(self.solve_times_s)
        return out


@dataclass(frozen=True)
class JumpRequest:
    """The request the plan answers (`request` of the file): the resolved JumpSpec.

    A plan received as a message carries the six request numbers only; the rest is None.
    """

    jump_type: str = None               # vertical | forward | turn
    height: float = None                # requested apex rise over the stand height [m]
    forward: float = None               # [m]
    lateral: float = None               # [m]
    yaw: float = None                   # [rad]
    stand_height: float = None          # [m]
    schedule: Schedule = None           # knots and durations per phase
    flight_from_rise: bool = None       # flight duration derived from the flight rise
    takeoff_height: float = None        # [m]
    flight_rise: float = None           # [m]
    robot_name: str = None
    g: float = None                     # [m/s^2]
    weights: Weights = None             # cost weights (a file may lack some: None)

    def to_dict(self):
        """The `request` object of the file (the schedule as <phase>_duration, dt_, n_)."""
        s = self.schedule
        out = {"jump_type": self.jump_type, "height": self.height, "forward": self.forward,
               "lateral": self.lateral, "yaw": self.yaw, "stand_height": self.stand_height}
        for p in PHASES:
            out[f"{p.label}_duration"] = None if s is None else s.durations[p]
        for p in PHASES:
            out[f"dt_{p.label}"] = None if s is None else s.dt(p)
        for p in PHASES:
            out[f"n_{p.label}"] = None if s is None else s.knots[p]
        out.update(flight_from_rise=self.flight_from_rise, takeoff_height=self.takeoff_height,
                   flight_rise=self.flight_rise, robot_name=self.robot_name, g=self.g,
                   weights=None if self.weights is None else
                   {f.name: _list(getattr(self.weights, f.name)) for f in fields(Weights)})
        return out


@dataclass(frozen=True, eq=False)
class JointTrajectory:
    """The robot's joints along the plan (`joints` of the file): one row per knot time.

    Compared by identity like the plan (compare `to_dict()`s for equal content).
    """

    names: tuple                        # (J,) MJCF joint names
    position: np.ndarray                # (N+1, J) [rad]
    velocity: np.ndarray                # (N+1, J) backward differences on `t` [rad/s]
    effort: np.ndarray                  # (N+1, J) feed-forward motor torques [N m]
    source: str = None                  # nlp | ik (None: not known, e.g. a message)
    max_contact_error: float = None     # largest stance contact point miss [m]

    @property
    def n_joints(self):
        """Number of joints J."""
        return len(self.names)

    def to_dict(self):
        """The `joints` object of the file."""
        return {"names": list(self.names), "position": np.asarray(self.position).tolist(),
                "velocity": np.asarray(self.velocity).tolist(),
                "effort": np.asarray(self.effort).tolist(), "source": self.source,
                "max_contact_error": None if self.max_contact_error is None
                else float(self.max_contact_error)}


# ---- the plan ------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class JumpPlan:
    """A solved jump: the knot arrays (numpy) and the typed records of the file.

    Compared by identity (its arrays have no single truth value); compare `to_dict()`s for
    equal content.
    """

    plan_id: str
    robot: PlanRobot
    gravity: np.ndarray
    dt: float
    stand_height: float
    t: np.ndarray
    position: np.ndarray
    euler: np.ndarray
    velocity: np.ndarray
    omega: np.ndarray
    acceleration: np.ndarray
    omega_dot: np.ndarray
    forces: np.ndarray
    in_contact: np.ndarray
    foot_positions: np.ndarray
    phase_index: np.ndarray
    phases: tuple = ()                          # PhaseSpan per phase in the file
    takeoff: Takeoff = None                     # None: not in the file (see `takeoff_state`)
    metrics: PlanMetrics = None                 # None: not in the file (e.g. a message)
    solver: SolverInfo = field(default_factory=SolverInfo)
    request: JumpRequest = field(default_factory=JumpRequest)
    joints: JointTrajectory = None              # None: no MJCF model, or not computed
    integration: str = SEMI_IMPLICIT            # how the positions follow (dynamics)
    format: str = FORMAT

    @property
    def n_knots(self):
        """Number of knots N (the initial state is not a knot)."""
        return int(len(self.t) - 1)

    @property
    def n_contacts(self):
        """Number of contacts C."""
        return int(self.forces.shape[1])

    @property
    def contact_names(self):
        """Contact names in array order."""
        return list(self.robot.contact_names)

    @property
    def robot_name(self):
        """Name of the robot the plan was made for."""
        return self.robot.name

    @property
    def mass(self):
        """The plan's robot mass [kg]."""
        return float(self.robot.mass)

    @property
    def inertia(self):
        """The plan's body-frame inertia about the CoM (3 x 3) [kg m^2]."""
        return np.asarray(self.robot.inertia, dtype=float)

    @property
    def friction(self):
        """The friction coefficient the plan assumed [-]."""
        return float(self.robot.friction)

    @property
    def g(self):
        """Magnitude of the plan's gravity [m/s^2]."""
        return float(np.linalg.norm(self.gravity))

    @property
    def duration(self):
        """Time of the last knot [s]."""
        return float(self.t[-1])

    def phase_start(self, phase):
        """Time `phase` (a Phase) starts [s]: its span in `phases`, else its first knot."""
        return self._phase_time(Phase(phase), "t_start")

    def phase_end(self, phase):
        """Time `phase` (a Phase) ends [s]: its span in `phases`, else its last knot."""
        return self._phase_time(Phase(phase), "t_end")

    def _phase_time(self, phase, key):
        for span in self.phases:
            if span.phase is phase:
                return float(getattr(span, key))
        knots = np.nonzero(self.phase_index == phase)[0]
        if len(knots) == 0:
            raise ValueError(f"plan: no '{phase.label}' phase")
        return float(self.t[knots[0]] if key == "t_start" else self.t[knots[-1] + 1])

    @property
    def takeoff_state(self):
        """The take-off: `takeoff` of the file, else from the knots (last push knot)."""
        if self.takeoff is not None:
            return self.takeoff
        knot = int(np.count_nonzero(self.phase_index == Phase.PUSH))
        return Takeoff.of_knots(self.t, self.position, self.velocity, knot, self.dt,
                                self.gravity, self.integration)

    @property
    def rise(self):
        """The planned apex rise over the plan's start height [m].

        `metrics.rise` (the planner's), else the ballistic apex of the take-off state: the
        one definition of the planned apex that the planner reports and the simulation grades.
        """
        if self.metrics is not None and self.metrics.rise is not None:
            return float(self.metrics.rise)
        to = self.takeoff_state
        return float(to.height + to.flight_rise(self.g) - self.position[0, 2])

    def knot_state(self, t):
        """Interpolated position, euler, velocity, omega at time t (clamped to the plan)."""
        tt = min(max(float(t), self.t[0]), self.t[-1])
        k = min(max(int(np.searchsorted(self.t, tt, side="right")) - 1, 0), len(self.t) - 2)
        a = (tt - self.t[k]) / (self.t[k + 1] - self.t[k])
        lerp = lambda arr: (1 - a) * arr[k] + a * arr[k + 1]  # noqa: E731
        return lerp(self.position), lerp(self.euler), lerp(self.velocity), lerp(self.omega)

    def knot_index(self, t):
        """Index into the N per-interval arrays for time t (zero-order hold on (t[k], t[k+1]])."""
        k = int(np.searchsorted(self.t, t, side="left") - 1)
        return min(max(k, 0), len(self.t) - 2)

    @property
    def joint_names(self):
        """Joint names of the joint trajectory ([] without one)."""
        return [] if self.joints is None else list(self.joints.names)

    def to_dict(self):
        """Plain JSON-ready dict (format srb_jump_plan/2)."""
        out = {"format": self.format, "plan_id": self.plan_id, "robot": self.robot.to_dict(),
               "gravity": self.gravity.tolist(), "dt": float(self.dt),
               "stand_height": float(self.stand_height), "integration": self.integration}
        for key in ("t", "position", "euler", "velocity", "omega", "acceleration", "omega_dot",
                    "forces", "in_contact", "foot_positions", "phase_index"):
            out[key] = np.asarray(getattr(self, key)).tolist()
        out["phases"] = [span.to_dict() for span in self.phases]
        for key in ("takeoff", "metrics", "solver", "request"):
            record = getattr(self, key)
            out[key] = {} if record is None else _plain(record.to_dict())
        out["joints"] = None if self.joints is None else self.joints.to_dict()
        return out

    def save_json(self, path, indent=1):
        """Write the plan as JSON (format srb_jump_plan/2), whole or not at all.

        indent: of json.dumps (None: one line, the smallest file).
        """
        text = json.dumps(self.to_dict(), indent=indent)
        write_atomic(path, text if indent is None else text + "\n")

    def summary(self):
        """One-line human summary: rise, flight, peak force, solve time, iterations.

        The rise is the apex over the start (stand) height, the requested `height`; the
        flight rise in brackets is the part above the take-off height.
        """
        m, s = self.metrics or PlanMetrics(), self.solver
        nan = float("nan")

        def num(x):
            return nan if x is None else x

        return (f"rise {num(m.rise) * 100:.1f} cm (flight rise "
                f"{num(m.flight_rise) * 100:.1f} cm from take-off at "
                f"{num(m.takeoff_height) * 100:.1f} cm), flight "
                f"{num(m.flight_time) * 1e3:.0f} ms, peak force "
                f"{num(m.peak_force):.1f} N, solve "
                f"{num(s.solve_time_s) * 1e3:.1f} ms "
                f"({s.name or '?'}/{s.formulation or '?'}, "
                f"{'?' if s.iterations is None else s.iterations} iterations, "
                f"{s.status or '?'})")


def _list(values):
    """A tuple of a record as a JSON list (None stays null)."""
    return None if values is None else list(values)


def _plain(obj):
    """Convert numpy scalars/arrays inside dicts and lists to JSON-serialisable values."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def read_plan_file(path, max_bytes=None):
    """The JSON object of a plan file; refuses files above `max_bytes` before reading them.

    At most max_bytes + 1 bytes are read (the file may grow after stat), and JSON nested
    deeper than safe_io.MAX_DEPTH levels is refused (a plan nests 4 deep).
    """
    from .safe_io import MAX_DEPTH, json_depth_ok

    limit = int(MAX_FILE_BYTES if max_bytes is None else max_bytes)
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"plan: no such file '{path}'")
    too_big = f"above the limit of {limit / 1e6:g} MB (plan_gate.max_file_bytes)"
    size = path.stat().st_size
    if size > limit:
        raise ValueError(f"plan: '{path}' is {size / 1e6:.1f} MB, {too_big}")
    try:
        with open(path, "rb") as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise ValueError(f"plan: cannot read '{path}' ({exc.strerror})") from None
    if len(data) > limit:
        raise ValueError(f"plan: '{path}' grew while it was read, {too_big}")
    too_deep = f"plan: '{path}' nests JSON too deeply (more than {MAX_DEPTH} levels)"
    try:
        value = json.loads(data)
    except RecursionError:
        raise ValueError(too_deep) from None
    except ValueError as exc:  # bad JSON, bad UTF-8, an integer of too many digits
        raise ValueError(f"plan: '{path}' is not valid JSON ({str(exc)[:160]})") from None
    if not json_depth_ok(value, MAX_DEPTH):
        raise ValueError(too_deep)
    return value


def _as_dict(plan, max_file_bytes):
    if isinstance(plan, (str, Path)):
        return read_plan_file(plan, max_file_bytes)
    if isinstance(plan, dict):
        return plan
    for attr in ("to_dict", "as_dict", "to_json_dict"):
        if hasattr(plan, attr):
            return getattr(plan, attr)()
    raise ValueError(f"plan: cannot read a plan from {type(plan).__name__}")


def _text(obj, key, where):
    value = obj.get(key)
    if not isinstance(value, str):
        kind = "missing" if value is None else f"a {type(value).__name__}, not a string"
        raise ValueError(f"plan: {where} is {kind}")
    return value


def _number(obj, key, where, default=None):
    value = obj.get(key, default)
    if value is None:
        raise ValueError(f"plan: {where} is missing")
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"plan: {where} is a {type(value).__name__}, not a number")
    try:
        return float(value)
    except OverflowError:
        raise ValueError(f"plan: {where} is too large for a float") from None


def _length(obj, key, where, n, max_points):
    """len() of a list field, checked against the expected length before any conversion."""
    value = obj.get(key)
    if value is None:
        raise ValueError(f"plan: missing field '{where}'")
    if not isinstance(value, (list, tuple, np.ndarray)):
        raise ValueError(f"plan: field '{where}' is a {type(value).__name__}, not an array")
    size = len(value)
    if n is None and size > max_points:
        raise ValueError(f"plan: field '{where}' has {size} entries, above the limit of "
                         f"{max_points} (plan_gate.max_points)")
    if n is not None and size != n:
        raise ValueError(f"plan: field '{where}' has {size} entries, expected {n}")
    return size


_KINDS = {float: "iuf", bool: "b", int: "iu"}
_KIND_NAMES = {float: "numbers", bool: "booleans", int: "integers"}


def _array(obj, key, shape, dtype=float, where=None, max_points=None):
    """Field `key` as an array of `shape`; ValueError names the field, its shape or type."""
    where = where or key
    _length(obj, key, where, shape[0], max_points)
    try:
        arr = np.asarray(obj[key])
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"plan: field '{where}' is not a regular array of "
                         f"{_KIND_NAMES[dtype]}") from None
    if arr.shape != shape:
        raise ValueError(f"plan: field '{where}' has shape {arr.shape}, expected {shape}")
    if arr.dtype.kind not in _KINDS[dtype]:
        raise ValueError(f"plan: field '{where}' holds {arr.dtype.name} values, expected "
                         f"{_KIND_NAMES[dtype]}")
    return arr.astype(dtype)


def _optional(obj, key, where, kind):
    """obj[key] as `kind` (float, int, bool, str), None when absent or null."""
    value = obj.get(key)
    if value is None:
        return None
    if kind is float:
        return _number(obj, key, where)
    if kind is bool:
        if not isinstance(value, (bool, np.bool_)):
            raise ValueError(f"plan: {where} is a {type(value).__name__}, not a boolean")
        return bool(value)
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise ValueError(f"plan: {where} is a {type(value).__name__}, not an integer")
        return int(value)
    return _text(obj, key, where)


def _numbers(obj, key, where, n=None):
    """obj[key] as a tuple of floats (of length n), None when absent or null."""
    value = obj.get(key)
    if value is None:
        return None
    if not isinstance(value, (list, tuple)) or (n is not None and len(value) != n) \
            or len(value) > MAX_POINTS:
        size = f"{n} " if n is not None else f"at most {MAX_POINTS} "
        raise ValueError(f"plan: {where} must be a list of {size}numbers")
    return tuple(_number({"v": v}, "v", f"{where}[{i}]") for i, v in enumerate(value))


def _object(d, key):
    """d[key] when it is a non-empty object, else None (the record is not in the file)."""
    value = d.get(key)
    if value is None:
        return None
    if not isinstance(value, dict):
        raise ValueError(f"plan: field '{key}' is a {type(value).__name__}, not an object")
    return value or None


def _typed(cls, obj, where, kinds):
    return cls(**{name: _optional(obj, name, f"{where}.{name}", kind)
                  for name, kind in kinds.items()})


_METRIC_KINDS = {f.name: float for f in fields(PlanMetrics)}
_SOLVER_KINDS = {"name": str, "fallback_from": str, "formulation": str, "model": str,
                 "status": str, "success": bool, "iterations": int, "solve_time_s": float,
                 "setup_time_s": float, "nlp_setup_time_s": float, "warm_start": bool,
                 "cost": float, "n_variables": int, "n_constraints": int,
                 "time_limit_s": float}


def _robot(d):
    rob = d.get("robot")
    if not isinstance(rob, dict):
        raise ValueError("plan: missing 'robot' object")
    name = _text(rob, "name", "robot.name")
    names = rob.get("contact_names")
    if not isinstance(names, list) or not names or len(names) > 64 \
            or not all(isinstance(c, str) for c in names):
        raise ValueError(f"plan: robot.contact_names must be a list of 1..64 strings, got "
                         f"{type(names).__name__} {str(names)[:60]}")
    kinds = rob.get("contact_kinds")
    if kinds is not None and (not isinstance(kinds, list) or len(kinds) != len(names)
                              or not all(isinstance(k, str) for k in kinds)):
        raise ValueError("plan: robot.contact_kinds must be a list of one string per contact")
    mass = _number(rob, "mass", "robot.mass")
    inertia = _array(rob, "inertia", (3, 3), where="robot.inertia")
    friction = _number(rob, "friction", "robot.friction")
    return PlanRobot(name=name, mass=mass, inertia=tuple(tuple(r) for r in inertia.tolist()),
                     contact_names=tuple(names), friction=friction,
                     contact_kinds=None if kinds is None else tuple(kinds),
                     max_normal_force=_optional(rob, "max_normal_force",
                                                "robot.max_normal_force", float),
                     max_rolling_force=_optional(rob, "max_rolling_force",
                                                 "robot.max_rolling_force", float))


def _phases(d):
    phases = d.get("phases", [])
    if not isinstance(phases, list) or len(phases) > len(PHASE_NAMES):
        raise ValueError(f"plan: field 'phases' must be a list of at most {len(PHASE_NAMES)} "
                         f"phases")
    out = []
    for i, phase in enumerate(phases):
        if not isinstance(phase, dict):
            raise ValueError(f"plan: phases[{i}] is a {type(phase).__name__}, not an object")
        name = _text(phase, "name", f"phases[{i}].name")
        if name not in PHASE_NAMES:
            raise ValueError(f"plan: phases[{i}].name '{name[:40]}' is not one of "
                             f"{', '.join(PHASE_NAMES)}")
        out.append(PhaseSpan(phase=Phase.of_label(name),
                             t_start=_number(phase, "t_start", f"phases[{i}].t_start"),
                             t_end=_number(phase, "t_end", f"phases[{i}].t_end"),
                             dt=_optional(phase, "dt", f"phases[{i}].dt", float),
                             knots=_optional(phase, "knots", f"phases[{i}].knots", int)))
    return tuple(out)


def _takeoff(d):
    obj = _object(d, "takeoff")
    if obj is None:
        return None
    knot = _optional(obj, "knot", "takeoff.knot", int)
    time = _optional(obj, "time", "takeoff.time", float)
    position = _numbers(obj, "position", "takeoff.position", 3)
    velocity = _numbers(obj, "velocity", "takeoff.velocity", 3)
    if None in (knot, time, position, velocity):
        return None  # a partial take-off is recomputed from the knots
    return Takeoff(knot=knot, time=time, position=position, velocity=velocity)


def _metrics(d):
    obj = _object(d, "metrics")
    if obj is None:
        return None
    if obj.get("rise") is None and obj.get("apex_over_stand") is not None:
        obj = dict(obj, rise=obj["apex_over_stand"])  # older files name the rise so
    return _typed(PlanMetrics, obj, "metrics", _METRIC_KINDS)


def _solver(d):
    obj = _object(d, "solver") or {}
    info = _typed(SolverInfo, obj, "solver", _SOLVER_KINDS)
    times = _numbers(obj, "solve_times_s", "solver.solve_times_s")
    return info if times is None else replace(info, solve_times_s=times)


def _request(d):
    obj = _object(d, "request") or {}
    kinds = {"jump_type": str, "height": float, "forward": float, "lateral": float,
             "yaw": float, "stand_height": float, "flight_from_rise": bool,
             "takeoff_height": float, "flight_rise": float, "robot_name": str, "g": float}
    values = {k: _optional(obj, k, f"request.{k}", kind) for k, kind in kinds.items()}
    knots = [_optional(obj, f"n_{p.label}", f"request.n_{p.label}", int) for p in PHASES]
    durations = [_optional(obj, f"{p.label}_duration", f"request.{p.label}_duration", float)
                 for p in PHASES]
    schedule = None
    if None not in knots and None not in durations and min(knots) > 0:
        schedule = Schedule(knots=tuple(knots), durations=tuple(durations))
    return JumpRequest(schedule=schedule, weights=_weights(obj.get("weights")), **values)


def _weights(obj):
    """The request's cost weights; a weight the file does not give is None."""
    if obj is None:
        return None
    if not isinstance(obj, dict):
        raise ValueError(f"plan: request.weights is a {type(obj).__name__}, not an object")
    return Weights(**{f.name: _numbers(obj, f.name, f"request.weights.{f.name}", 3)
                      for f in fields(Weights)})


def _joints(d, n):
    """The `joints` object of a /2 file as a JointTrajectory (None when null or absent)."""
    obj = d.get("joints")
    if obj is None:
        return None
    if not isinstance(obj, dict):
        raise ValueError(f"plan: field 'joints' is a {type(obj).__name__}, not an object")
    names = obj.get("names")
    if not isinstance(names, list) or not 1 <= len(names) <= MAX_JOINTS \
            or not all(isinstance(j, str) for j in names):
        raise ValueError(f"plan: joints.names must be a list of 1..{MAX_JOINTS} strings, got "
                         f"{type(names).__name__} {str(names)[:60]}")
    if len(set(names)) != len(names):
        raise ValueError("plan: joints.names has duplicate joint names")
    shape = (n + 1, len(names))
    source = _optional(obj, "source", "joints.source", str)
    if source is not None and source not in ("nlp", "ik"):
        raise ValueError(f"plan: joints.source {source[:40]!r} is not one of nlp, ik")
    return JointTrajectory(
        names=tuple(names),
        position=_array(obj, "position", shape, where="joints.position"),
        velocity=_array(obj, "velocity", shape, where="joints.velocity"),
        effort=_array(obj, "effort", shape, where="joints.effort"),
        source=source,
        max_contact_error=_optional(obj, "max_contact_error", "joints.max_contact_error",
                                    float))


def load_plan(plan, max_points=None, max_file_bytes=None):
    """Read `plan` into a `JumpPlan`, checking its form; ValueError names the bad field.

    plan: a JumpPlan (returned as it is), a plan file's path or its parsed JSON object.
    max_points: largest number of knot times (N + 1), checked before any array is converted;
    max_file_bytes: largest plan file read.
    """
    if isinstance(plan, JumpPlan):
        return plan
    max_points = int(MAX_POINTS if max_points is None else max_points)
    d = _as_dict(plan, max_file_bytes)
    if not isinstance(d, dict):
        raise ValueError(f"plan: top level is a {type(d).__name__}, not a JSON object")
    fmt = d.get("format")
    if fmt not in FORMATS:
        raise ValueError(f"plan: format is {str(fmt)[:40]!r}, expected one of "
                         f"{', '.join(FORMATS)}")
    robot = _robot(d)
    c = len(robot.contact_names)
    n = _length(d, "t", "t", None, max_points) - 1
    if n < 2:
        raise ValueError(f"plan: field 't' needs at least 3 knot times, got {n + 1}")
    t = _array(d, "t", (n + 1,))
    plan_id = d.get("plan_id", "unnamed")
    if not isinstance(plan_id, str):
        raise ValueError(f"plan: plan_id is a {type(plan_id).__name__}, not a string")
    return JumpPlan(
        plan_id=plan_id,
        robot=robot,
        gravity=_array(d, "gravity", (3,)),
        dt=_number(d, "dt", "dt"),
        stand_height=_number(d, "stand_height", "stand_height"),
        t=t,
        position=_array(d, "position", (n + 1, 3)),
        euler=_array(d, "euler", (n + 1, 3)),
        velocity=_array(d, "velocity", (n + 1, 3)),
        omega=_array(d, "omega", (n + 1, 3)),
        acceleration=_array(d, "acceleration", (n, 3)),
        omega_dot=_array(d, "omega_dot", (n, 3)),
        forces=_array(d, "forces", (n, c, 3)),
        in_contact=_array(d, "in_contact", (n, c), dtype=bool),
        foot_positions=_array(d, "foot_positions", (n, c, 3)),
        phase_index=_array(d, "phase_index", (n,), dtype=int),
        phases=_phases(d),
        takeoff=_takeoff(d),
        metrics=_metrics(d),
        solver=_solver(d),
        request=_request(d),
        joints=None if fmt == FORMATS[0] else _joints(d, n),  # /1 has no joints
        integration=_integration(d),
    )


def _integration(d):
    value = d.get("integration", SEMI_IMPLICIT)
    if value not in INTEGRATIONS:
        raise ValueError(f"plan: integration is {str(value)[:40]!r}, expected one of "
                         f"{', '.join(INTEGRATIONS)}")
    return value
