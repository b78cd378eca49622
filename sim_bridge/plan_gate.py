"""The plan gate: what a plan must satisfy before the simulated robot may execute it.

A plan that reaches the controller is tracked with the robot's full force; one that asks for
forces beyond its motors, a CoM 50 m away, gravity pointing up or motion its own forces do not
produce is tracked into a fall. `PlanGate.check` reads a plan (`srb_jump_planner.plan.load_plan`:
form, types, shapes, size) and then runs every check below against the robot the simulation drives;
the first that fails raises `PlanRejected` (a ValueError) whose message names the field, the
knot and the bound. Each check is one small function `check_*(plan, gate)`; the allowances are
in the `plan_gate` section of config/sim.yaml, the robot's limits in its robot YAML.

Nothing here depends on ROS. The physics the checks hold a plan to is the planner's own kernel,
evaluated on the plan's arrays: `srb_jump_planner.dynamics.seed_residual` (the seed's Eqs 1-7,
DESIGN.md section 2, with each knot's own time step) and the contact expressions and bounds of
`srb_jump_planner.contact`; the gate adds only its allowances.
"""

from dataclasses import dataclass

import numpy as np

from srb_jump_planner import contact as ct
from srb_jump_planner.dynamics import seed_residual
from srb_jump_planner.plan import PHASE_NAMES, JumpPlan, load_plan
from srb_jump_planner.rotation import rotation_zyx
from srb_jump_planner.safe_io import shorten
from srb_jump_planner.schedule import Phase

PUSH, FLIGHT, LANDING = Phase.PUSH, Phase.FLIGHT, Phase.LANDING
EQUATIONS = ("eq1", "eq2", "eq3", "eq4", "eq5_7", "eq6")
_UNITS = {"eq1": "m/s^2", "eq2": "N m", "eq3": "m/s", "eq4": "rad/s", "eq5_7": "rad",
          "eq6": "m"}


class PlanRejected(ValueError):
    """A plan the gate refused; the message says which field broke which bound."""

    def __init__(self, plan_id, reason):
        super().__init__(reason)
        self.plan_id = plan_id
        self.reason = reason


def _g(x):
    """A number for a message: four significant digits, no 300-digit floats."""
    return f"{float(x):.4g}"


@dataclass(frozen=True)
class GateLimits:
    """The `plan_gate` section of config/sim.yaml as a typed object (units there).

    Read and checked with the rest of the sim config: `sim_bridge.config`, `SimConfig.plan_gate`.
    """

    max_points: int
    max_message_bytes: int
    max_file_bytes: int
    max_text: int
    max_duration: float
    min_dt: float
    mass_tolerance: float
    inertia_tolerance: float
    gravity_tolerance: float
    friction_tolerance: float
    force_margin: float
    force_tolerance: float
    reach_margin: float
    ground_tolerance: float
    wheel_slip: float
    max_tilt: float
    yaw_margin: float
    max_com_distance: float
    com_height: tuple
    start_tolerance: float
    final_speed: float
    final_rate: float
    dynamics: tuple   # ((equation, tolerance), ...) in EQUATIONS order


class PlanGate:
    """Checks plans against one robot (a RobotConfig) and the simulation's gravity.

    Keeps the last refusal (`last_rejected_plan_id`, `last_rejection`) and a count
    (`rejected`) for status reports.
    """

    def __init__(self, robot, gravity, limits):
        """limits: the GateLimits of the sim config (`SimConfig.plan_gate`)."""
        if not isinstance(limits, GateLimits):
            raise TypeError(f"plan gate: limits must be a GateLimits (SimConfig.plan_gate), "
                            f"not a {type(limits).__name__}")
        self.robot = robot
        self.gravity = np.asarray(gravity, dtype=float)
        self.limits = limits
        self.inertia = robot.inertia_matrix
        reach = [ct.reach_bound(c) for c in robot.contacts]
        self.reach_lo = np.array([b.lower for b in reach])
        self.reach_hi = np.array([b.upper for b in reach])
        self.wheels = np.array([c.rolls for c in robot.contacts])
        self.last_rejected_plan_id = ""
        self.last_rejection = ""
        self.rejected = 0

    def reject(self, plan_id, reason):
        """Record a refusal and return the `PlanRejected` to raise."""
        reason = shorten(reason, 400)
        self.last_rejected_plan_id = shorten(plan_id, self.limits.max_text)
        self.last_rejection = reason
        self.rejected += 1
        return PlanRejected(self.last_rejected_plan_id, reason)

    def check_message_size(self, plan_id, n_points, n_bytes):
        """Refuse a trajectory message by its point count and size before converting it.

        n_bytes may be a callable (called only when the point count is within the limit).
        """
        lim = self.limits
        if n_points > lim.max_points:
            raise self.reject(plan_id, f"plan: points has {n_points} entries, above the "
                                       f"limit of {lim.max_points} (plan_gate.max_points)")
        size = n_bytes() if callable(n_bytes) else n_bytes
        if size > lim.max_message_bytes:
            raise self.reject(plan_id, f"plan: the message is {size} bytes, above the limit "
                                       f"of {lim.max_message_bytes} "
                                       f"(plan_gate.max_message_bytes)")

    def check(self, plan):
        """The plan as a `JumpPlan` if it passes every check; `PlanRejected` names the first."""
        plan_id = _plan_id(plan)
        try:
            data = load_plan(plan, max_points=self.limits.max_points,
                             max_file_bytes=self.limits.max_file_bytes)
            plan_id = data.plan_id
            with np.errstate(all="ignore"):  # 1e308 and friends: reported, not warned about
                for check in CHECKS:
                    check(data, self)
        except PlanRejected:
            raise
        except ValueError as exc:
            raise self.reject(plan_id, str(exc)) from None
        return data


def _plan_id(plan):
    if isinstance(plan, JumpPlan):
        return plan.plan_id
    if isinstance(plan, dict):
        return str(plan.get("plan_id", "unnamed"))
    return str(getattr(plan, "plan_id", plan))


def _fail(message):
    raise ValueError(f"plan: {message}")


def _worst(excess):
    """Index (tuple) of the largest positive entry of `excess`, or None if none is positive."""
    excess = np.where(np.isnan(excess), np.inf, excess)
    if excess.size == 0 or not np.any(excess > 0):
        return None
    return np.unravel_index(int(np.argmax(excess)), excess.shape)


def _index(idx):
    return "".join(f"[{int(i)}]" for i in idx)


# ---- the checks, in the order they run ---------------------------------------------------

def check_size(plan, gate):
    """Knot count and plan duration within the configured bounds."""
    lim = gate.limits
    if len(plan.t) > lim.max_points:
        _fail(f"t has {len(plan.t)} knot times, above the limit of {lim.max_points} "
              f"(plan_gate.max_points)")
    if not np.isfinite(plan.t[-1]) or plan.t[-1] > lim.max_duration:
        _fail(f"t ends at {_g(plan.t[-1])} s, above the limit of {_g(lim.max_duration)} s "
              f"(plan_gate.max_duration)")


def check_robot(plan, gate):
    """Made for this robot: its name and its contact names in its order."""
    lim, robot = gate.limits, gate.robot
    for what, text in (("plan_id", plan.plan_id), ("robot.name", plan.robot_name)):
        if len(text) > lim.max_text:
            _fail(f"{what} has {len(text)} characters, above the limit of {lim.max_text}")
    if plan.robot_name != robot.name:
        _fail(f"robot.name is '{plan.robot_name}', the simulation drives '{robot.name}'")
    expected = list(robot.contact_names)
    if list(plan.contact_names) != expected:
        _fail(f"robot.contact_names {shorten(plan.contact_names, 80)} do not match the "
              f"robot's {expected}")


_FIELDS = ("t", "position", "euler", "velocity", "omega", "acceleration", "omega_dot",
           "forces", "foot_positions", "gravity", "inertia")


def check_finite(plan, gate):
    """Every number of the plan finite (no NaN or infinity)."""
    for name in ("mass", "friction", "dt", "stand_height"):
        if not np.isfinite(getattr(plan, name)):
            _fail(f"{'robot.' if name in ('mass', 'friction') else ''}{name} is "
                  f"{getattr(plan, name)}")
    for name in _FIELDS:
        arr = getattr(plan, name)
        bad = ~np.isfinite(arr)
        if bad.any():
            idx = np.unravel_index(int(np.argmax(bad)), arr.shape)
            field = "robot.inertia" if name == "inertia" else name
            _fail(f"{field}{_index(idx)} is {arr[idx]} (must be finite)")


def check_model(plan, gate):
    """Mass, inertia, friction and gravity of the plan match the robot and the simulation."""
    lim, robot = gate.limits, gate.robot
    if abs(plan.mass - robot.mass) > lim.mass_tolerance * robot.mass:
        _fail(f"robot.mass {_g(plan.mass)} kg differs from the robot's {_g(robot.mass)} kg "
              f"by more than {lim.mass_tolerance:.0%} (plan_gate.mass_tolerance)")
    ref = gate.inertia
    err = np.linalg.norm(plan.inertia - ref) / np.linalg.norm(ref)
    if not err <= lim.inertia_tolerance:
        _fail(f"robot.inertia differs from the robot's {ref.tolist()} kg m^2 by "
              f"{err:.1%}, above {lim.inertia_tolerance:.0%} (plan_gate.inertia_tolerance)")
    if not 0.0 < plan.friction <= robot.friction * (1.0 + lim.friction_tolerance):
        _fail(f"robot.friction {_g(plan.friction)} is outside (0, {_g(robot.friction)}] the "
              f"robot's friction + {lim.friction_tolerance:.0%} (plan_gate.friction_tolerance)")
    dg = float(np.linalg.norm(plan.gravity - gate.gravity))
    if dg > lim.gravity_tolerance:
        _fail(f"gravity {[float(_g(x)) for x in plan.gravity]} m/s^2 differs from the "
              f"simulation's {gate.gravity.tolist()} by {_g(dg)} m/s^2, above "
              f"{_g(lim.gravity_tolerance)} (plan_gate.gravity_tolerance)")


def check_time(plan, gate):
    """Knot times start at 0 and increase by at least min_dt."""
    lim = gate.limits
    if abs(plan.t[0]) > 1e-9:
        _fail(f"t[0] is {_g(plan.t[0])} s, must be 0")
    steps = np.diff(plan.t)
    k = _worst(lim.min_dt - steps)
    if k is not None:
        _fail(f"t[{k[0] + 1}] - t[{k[0]}] = {_g(steps[k])} s, below the smallest step "
              f"{_g(lim.min_dt)} s (plan_gate.min_dt; t must increase)")


def check_flight_step(plan, gate):
    """The plan's dt is its flight phase's step (the simulation times the take-off with it)."""
    flight = np.diff(plan.t)[plan.phase_index == FLIGHT]
    if flight.size and abs(plan.dt - float(np.median(flight))) > 0.01 * float(np.median(flight)):
        _fail(f"dt {_g(plan.dt)} s is not the flight phase's step {_g(np.median(flight))} s")


def check_phases(plan, gate):
    """Push, flight, landing in order; contact flags and forces agree with the phases."""
    ph = plan.phase_index
    if np.any((ph < PUSH) | (ph > LANDING)):
        k = int(np.argmax((ph < PUSH) | (ph > LANDING)))
        _fail(f"phase_index[{k}] is {ph[k]}, must be 0 (push), 1 (flight) or 2 (landing)")
    if np.any(np.diff(ph) < 0) or not all(np.any(ph == i) for i in (PUSH, FLIGHT, LANDING)):
        _fail("phase_index must run push (0), flight (1), landing (2), each at least one knot, "
              "in that order")
    flying = ph == FLIGHT
    contact = plan.in_contact
    wrong = np.where(flying[:, None], contact, ~contact)
    if wrong.any():
        k, i = np.unravel_index(int(np.argmax(wrong)), wrong.shape)
        rule = "no contact in flight" if flying[k] else "every contact in stance"
        _fail(f"in_contact[{k}][{i}] is {str(bool(contact[k, i])).lower()} in the "
              f"{PHASE_NAMES[ph[k]]} phase ({rule})")
    force = np.abs(plan.forces[flying]).max(initial=0.0)
    if force > gate.limits.force_tolerance:
        k = np.flatnonzero(flying)[np.argmax(np.abs(plan.forces[flying]).max(axis=(1, 2)))]
        _fail(f"forces[{k}] is {_g(force)} N in flight, must be zero (within "
              f"{_g(gate.limits.force_tolerance)} N, plan_gate.force_tolerance)")
    names = [span.name for span in plan.phases]
    if len(set(names)) != len(names):
        _fail(f"phases names {names} repeat a phase")
    for span in plan.phases:
        knots = np.flatnonzero(ph == span.phase)
        start, end = plan.t[knots[0]], plan.t[knots[-1] + 1]
        for key, value, want in (("t_start", span.t_start, start), ("t_end", span.t_end, end)):
            if abs(float(value) - want) > 1e-6:
                _fail(f"phases {span.name}.{key} is {_g(value)} s, but phase_index "
                      f"puts it at {_g(want)} s")


def check_start_and_end(plan, gate):
    """Starts at (0, 0, stand_height) at rest, ends at rest at a stand height of the robot."""
    lim, robot = gate.limits, gate.robot
    sh = robot.stand_height
    tol = lim.start_tolerance
    for what, value in (("stand_height", plan.stand_height), ("position[-1][2]",
                                                               plan.position[-1, 2])):
        if not sh.min - tol <= value <= sh.max + tol:
            _fail(f"{what} {_g(value)} m is outside the robot's stand range "
                  f"{sh.min}..{sh.max} m")
    start = np.abs(plan.position[0] - [0.0, 0.0, plan.stand_height]).max()
    if start > tol or np.abs(plan.velocity[0]).max() > tol or np.abs(plan.omega[0]).max() > tol:
        _fail(f"the CoM must start at (0, 0, stand_height) at rest (position[0], velocity[0], "
              f"omega[0] within {_g(tol)}; plan_gate.start_tolerance)")
    if np.abs(plan.euler[0, :2]).max() > tol:
        _fail(f"euler[0] {plan.euler[0].tolist()} must start level (roll, pitch 0)")
    speed, rate = np.linalg.norm(plan.velocity[-1]), np.linalg.norm(plan.omega[-1])
    if speed > lim.final_speed or rate > lim.final_rate:
        _fail(f"the plan must end at rest: |velocity[-1]| {_g(speed)} m/s (limit "
              f"{_g(lim.final_speed)}), |omega[-1]| {_g(rate)} rad/s (limit "
              f"{_g(lim.final_rate)}; plan_gate.final_speed/final_rate)")


def check_attitude(plan, gate):
    """|roll|, |pitch| within max_tilt; |yaw| within the robot's max_yaw."""
    lim = gate.limits
    k = _worst(np.abs(plan.euler[:, :2]) - lim.max_tilt)
    if k is not None:
        _fail(f"euler{_index(k)} ({('roll', 'pitch')[k[1]]}) is {_g(plan.euler[k])} rad, "
              f"beyond +-{_g(lim.max_tilt)} rad (plan_gate.max_tilt)")
    bound = gate.robot.max_yaw + lim.yaw_margin
    k = _worst(np.abs(plan.euler[:, 2]) - bound)
    if k is not None:
        _fail(f"euler[{k[0]}][2] (yaw) is {_g(plan.euler[k[0], 2])} rad, beyond +-{_g(bound)} "
              f"rad (the robot's max_yaw + plan_gate.yaw_margin)")


def check_workspace(plan, gate):
    """CoM and contact points within a sane distance of the start, the CoM at a sane height."""
    lim = gate.limits
    for name in ("position", "foot_positions"):
        arr = getattr(plan, name)
        dist = np.linalg.norm(arr[..., :2], axis=-1)
        k = _worst(dist - lim.max_com_distance)
        if k is not None:
            _fail(f"{name}{_index(k)} is {_g(dist[k])} m from the start, beyond "
                  f"{_g(lim.max_com_distance)} m (plan_gate.max_com_distance)")
    lo, hi = lim.com_height
    z = plan.position[:, 2]
    k = _worst(np.maximum(lo - z, z - hi))
    if k is not None:
        _fail(f"position[{k[0]}][2] (CoM height) is {_g(z[k])} m, outside {lo}..{hi} m "
              f"(plan_gate.com_height)")


def _stance_headings(plan):
    """Rolling direction of each knot's stance, (N, 1, 2): start yaw in the push, final after.

    Shaped to broadcast over the contacts of (N, C, 3) arrays.
    """
    yaw = np.where(plan.phase_index == PUSH, plan.euler[0, 2], plan.euler[-1, 2])
    return np.stack(ct.heading(yaw), axis=-1)[:, None, :]


def _rolls_where_it_points(plan):
    """Whether the plan's wheels roll along the body's heading at every knot.

    The kinodynamic formulation's do; the others roll along one heading per stance.
    """
    return plan.solver is not None and plan.solver.formulation == "kinodynamic"


def _step_headings(plan):
    """Rolling direction of each step between consecutive knots, (N-1, 1, 2)."""
    if _rolls_where_it_points(plan):
        yaw = plan.euler[1:, 2]
        return np.stack(ct.rolling_direction(yaw[:-1], yaw[1:]), axis=-1)[:, None, :]
    return _stance_headings(plan)[1:]


def _force_headings(plan):
    """Rolling direction each knot's forces act along, (N, 1, 2)."""
    if _rolls_where_it_points(plan):
        return np.stack(ct.heading(plan.euler[1:, 2]), axis=-1)[:, None, :]
    return _stance_headings(plan)


def check_forces(plan, gate):
    """Stance forces: 0 <= f_z <= max_normal_force, friction pyramid, wheel torque / radius."""
    lim, robot = gate.limits, gate.robot
    f, on = plan.forces, plan.in_contact
    tol = lim.force_tolerance
    fz = ct.normal_force(f)
    bound = ct.normal_bound(robot.max_normal_force)
    k = _worst(np.where(on, bound.lower - fz - tol, -1.0))
    if k is not None:
        _fail(f"forces{_index(k)}[2] (normal force of {robot.contact_names[k[1]]}) is "
              f"{_g(fz[k])} N; a contact can only push (>= -{_g(tol)} N)")
    fmax = bound.upper * (1.0 + lim.force_margin)
    k = _worst(np.where(on, fz - fmax, -1.0))
    if k is not None:
        _fail(f"forces{_index(k)}[2] (normal force of {robot.contact_names[k[1]]}) is "
              f"{_g(fz[k])} N, above the robot's max_normal_force {_g(robot.max_normal_force)}"
              f" N + {lim.force_margin:.0%} (plan_gate.force_margin)")
    mu = robot.friction
    # Rows (x+, x-, y+, y-) of the pyramid: row r bounds axis r // 2.
    pyramid = ct.friction_pyramid(f, mu) - ct.FRICTION.upper - tol
    k = _worst(np.where(on[..., None], pyramid, -1.0))
    if k is not None:
        k = (k[0], k[1], k[2] // 2)
        _fail(f"forces{_index(k)} ({'xy'[k[2]]} of {robot.contact_names[k[1]]}) is "
              f"{_g(f[k])} N, outside the friction pyramid mu f_z = {_g(mu * fz[k[:2]])} N "
              f"(robot friction {_g(mu)})")
    if gate.wheels.any():
        along = ct.rolling_force(f, _force_headings(plan))
        fwheel = ct.rolling_force_bound(robot.max_rolling_force).upper * (1.0 + lim.force_margin)
        k = _worst(np.where(on & gate.wheels, np.abs(along) - fwheel, -1.0))
        if k is not None:
            _fail(f"forces{_index(k)} along the rolling direction of {robot.contact_names[k[1]]}"
                  f" is {_g(along[k])} N, above wheel_torque_limit / wheel_radius "
                  f"{_g(robot.max_rolling_force)} N + {lim.force_margin:.0%}")


def check_contact_points(plan, gate):
    """Contact points on the ground and within reach; wheels roll, feet stay, flight waits.

    In stance inside the reach box; wheels roll along the heading, point feet stay; in flight
    each stays at its touchdown point.
    """
    lim, robot = gate.limits, gate.robot
    feet, on, ph = plan.foot_positions, plan.in_contact, plan.phase_index
    # On the ground: in stance where they push, in flight where they will touch down.
    height = ct.ground_height(feet)
    k = _worst(np.maximum(height - ct.GROUND.upper, ct.GROUND.lower - height)
               - lim.ground_tolerance)
    if k is not None:
        _fail(f"foot_positions{_index(k)}[2] ({robot.contact_names[k[1]]}) is "
              f"{_g(feet[k][2])} m, must be on the ground (within {_g(lim.ground_tolerance)} m)")
    # Reach box, body frame of knot k (the planner's: R(euler(k))^T (foot(k) - p(k))).
    rel = ct.body_offset(feet, plan.position[1:, None, :], rotation_zyx(plan.euler[1:])[:, None])
    m = lim.reach_margin
    excess = np.maximum(gate.reach_lo - m - rel, rel - gate.reach_hi - m)
    k = _worst(np.where(on[..., None], excess, -1.0))
    if k is not None:
        lo, hi = gate.reach_lo[k[1], k[2]], gate.reach_hi[k[1], k[2]]
        _fail(f"foot_positions{_index(k[:2])} ({robot.contact_names[k[1]]}) is "
              f"{_g(rel[k])} m from the CoM along body {'xyz'[k[2]]}, outside its reach "
              f"{lo}..{hi} m +- {_g(m)} m (plan_gate.reach_margin)")
    # Flight: a contact point is where its leg touches down (the simulator swings the leg to
    # it), so it stays at the first landing knot's point, which is within reach.
    flying = ph == FLIGHT
    moved = np.linalg.norm(feet[1:] - feet[:-1], axis=-1)
    k = _worst(np.where(flying[:-1, None], moved - lim.wheel_slip, -1.0))
    if k is not None:
        _fail(f"foot_positions[{k[0] + 1}][{k[1]}] ({robot.contact_names[k[1]]}) moves "
              f"{_g(moved[k])} m in flight, above {_g(lim.wheel_slip)} m (plan_gate.wheel_slip;"
              f" a contact point in flight is its touchdown point)")
    # Consecutive knots of one stance: wheels move along the heading only (the stance's, or
    # the body's over the step where the plan says so), feet not at all.
    same = (ph[1:] == ph[:-1]) & (ph[1:] != FLIGHT)
    step = feet[1:] - feet[:-1]
    roll, side = ct.roll_and_slip(step, _step_headings(plan))
    slip = np.where(gate.wheels, np.abs(side), np.linalg.norm(step, axis=-1))
    k = _worst(np.where(same[:, None], slip - lim.wheel_slip, -1.0))
    if k is not None:
        kind = "sideways (wheels roll along the heading)" if gate.wheels[k[1]] else \
            "(a point foot stays where it touched down)"
        _fail(f"foot_positions[{k[0] + 1}][{k[1]}] ({robot.contact_names[k[1]]}) moves "
              f"{_g(slip[k])} m {kind}, above {_g(lim.wheel_slip)} m (plan_gate.wheel_slip)")
    speed = np.abs(ct.rolling_speed(roll, np.diff(plan.t)[1:, None]))
    vmax = ct.rolling_speed_bound(robot.max_rolling_speed).upper * (1.0 + lim.force_margin)
    k = _worst(np.where(same[:, None] & gate.wheels, speed - vmax, -1.0))
    if k is not None:
        _fail(f"foot_positions[{k[0] + 1}][{k[1]}] ({robot.contact_names[k[1]]}) rolls at "
              f"{_g(speed[k])} m/s, above wheel_speed_limit * wheel_radius "
              f"{_g(robot.max_rolling_speed)} m/s + {lim.force_margin:.0%}")


def check_dynamics(plan, gate):
    """The plan's own motion follows from its forces: Eqs 1-7 residuals within tolerance."""
    res = seed_residuals(plan)
    for eq, tol in gate.limits.dynamics:
        r = np.abs(res[eq])
        k = _worst(r - tol)
        if k is not None:
            _fail(f"knot {k[0] + 1} breaks the plan's own dynamics: {eq} residual "
                  f"{_g(r[k])} {_UNITS[eq]}, above {_g(tol)} (plan_gate.dynamics.{eq}; "
                  f"{_EQ_FIELDS[eq]})")


_EQ_FIELDS = {"eq1": "acceleration vs forces / robot.mass + gravity",
              "eq2": "omega_dot vs the moments of forces about position",
              "eq3": "velocity vs acceleration", "eq4": "omega vs omega_dot",
              "eq5_7": "euler vs omega", "eq6": "position vs velocity"}

CHECKS = (check_size, check_robot, check_finite, check_model, check_time, check_phases,
          check_flight_step, check_start_and_end, check_attitude, check_workspace,
          check_forces, check_contact_points, check_dynamics)


# ---- the seed's equations on a plan's arrays ---------------------------------------------

def seed_residuals(plan, mass=None, inertia=None, gravity=None):
    """Residuals of the seed's Eqs 1-7 at every knot k = 1..N of `plan` (name -> (N, 3)).

    The kernel's `seed_residual` evaluated on all knots at once. `plan` has the plan's arrays
    (a JumpPlan); mass, inertia (body frame) and gravity default to the plan's own. Each
    knot uses its own step dt(k) = t[k] - t[k-1]; the contact points are the plan's per-knot
    `foot_positions`; I_w = R(α(k-1)) I R(α(k-1))ᵀ; Eq 6 as the plan's `integration` says.
    """
    body = dict(mass=plan.mass if mass is None else mass,
                inertia=plan.inertia if inertia is None else inertia,
                gravity=plan.gravity if gravity is None else gravity)
    pos, eul = np.asarray(plan.position), np.asarray(plan.euler)
    vel, omg = np.asarray(plan.velocity), np.asarray(plan.omega)
    knot = dict(pos=pos[1:], vel=vel[1:], acc=np.asarray(plan.acceleration), euler=eul[1:],
                omega=omg[1:], omega_dot=np.asarray(plan.omega_dot))
    prev = dict(pos=pos[:-1], vel=vel[:-1], euler=eul[:-1], omega=omg[:-1])
    with np.errstate(all="ignore"):
        return seed_residual(knot, prev, np.asarray(plan.forces),
                             np.asarray(plan.foot_positions), np.diff(np.asarray(plan.t)),
                             **body, integration=plan.integration)
