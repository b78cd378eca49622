"""JumpPlan: the solved jump trajectory and its JSON file format ``srb_jump_plan/1``.

Conventions: SI units, world frame z up, angles ZYX (roll φ, pitch θ, yaw ψ, R = Rz(ψ)Ry(θ)Rx(φ)),
angular velocity ω and forces in the world frame. N knots k = 1..N; each phase has its own
time step (its duration over its fixed number of knots), dt(k) = t[k] - t[k-1]; knot 0 is the
given initial state (CoM at (0, 0, stand_height), yaw 0, at rest). The last knot
is at rest at the stand height, displaced by (forward, lateral) and rotated by yaw.

Discretisation (the seed's Eqs 1-7, semi-implicit Euler): knot k holds Ẍ(k), Ẋ(k), X(k), F(k);
the force F(k) acts over the interval (t[k-1], t[k]] and produces the acceleration of knot k:

    p̈(k) = Σ_i f_i(k)/m + g
    I_w ω̇(k) + ω(k-1) × I_w ω(k-1) = Σ_i (foot_i(k) − p(k)) × f_i(k)
        with I_w = R(α(k-1)) I_body R(α(k-1))ᵀ
    ṗ(k) = ṗ(k-1) + dt(k) p̈(k),   ω(k) = ω(k-1) + dt(k) ω̇(k)
    p(k) = p(k-1) + dt(k) ṗ(k),   α(k) = α(k-1) + dt(k) E(α(k)) ω(k)

Because of this scheme the velocity of knot k is the mean velocity over (t[k-1], t[k]]; in
flight the knots lie exactly on the ballistic parabola that leaves p(k_to) at t[k_to] with
velocity ṗ(k_to) + g dt/2 (k_to = last push knot, dt the flight phase's step).

JSON keys (arrays are nested lists; N = number of knots, C = number of contacts):

    format          "srb_jump_plan/1"
    plan_id         string, unique per solve
    robot           {name, mass [kg], inertia (3x3 body frame, kg m^2), contact_names (C),
                     friction, max_normal_force [N], max_rolling_force [N]}
    gravity         [gx, gy, gz] m/s^2
    dt              time step of the flight phase [s] (each phase's step is in `phases`)
    stand_height    CoM height over the ground at rest [m]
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
                     takeoff_height [m] (CoM height at take-off), apex_over_stand [m] (same
                     as rise, kept for readers of older files), flight_time [s],
                     ballistic_flight_time [s] (2 v_z / g of the take-off state),
                     peak_force [N] (largest per-contact force norm), forward, lateral [m],
                     yaw [rad] (achieved), max_abs_roll, max_abs_pitch [rad],
                     max_force_step [N] (largest knot-to-knot change of a force component
                     within a stance phase), max_wheel_travel [m] (largest distance a wheel
                     rolls within a stance)}
    solver          {name, fallback_from (the solver that failed first, or null),
                     formulation, model, status, success, iterations, solve_time_s (all
                     attempts of the request), setup_time_s, solve_times_s (list; one per
                     repeat), time_limit_s, cost}
    request         the JumpSpec as a dict

Writers also offer CSV (one row per knot) and a C header; see srb_jump_planner.export.

`JumpPlan` is the one plan type of the package: the planner returns it, the simulator executes
it, message conversion and bag analysis read and write it. `load_plan` reads one from a file, a
dict or a plan object and checks its *form* (every field there with the right type and shape,
within size limits) and says which field is not; whether the numbers are safe to execute on a
robot is `sim_bridge.plan_gate`'s job.
"""

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

FORMAT = "srb_jump_plan/1"
PHASE_NAMES = ("push", "flight", "landing")
# Size limits of plans read by `load_plan` (the simulator passes its plan_gate values).
MAX_POINTS = 2000             # knot times N + 1
MAX_FILE_BYTES = 20_000_000   # plan file size [bytes]


@dataclass
class JumpPlan:
    """A solved jump; attributes mirror the JSON keys (numpy arrays for the array keys)."""

    plan_id: str
    robot: dict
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
    phases: list
    takeoff: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)
    solver: dict = field(default_factory=dict)
    request: dict = field(default_factory=dict)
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
        return list(self.robot.get("contact_names", []))

    @property
    def robot_name(self):
        """Name of the robot the plan was made for."""
        return str(self.robot.get("name", ""))

    @property
    def mass(self):
        """The plan's robot mass [kg]."""
        return float(self.robot["mass"])

    @property
    def inertia(self):
        """The plan's body-frame inertia about the CoM (3 x 3) [kg m^2]."""
        return np.asarray(self.robot["inertia"], dtype=float)

    @property
    def friction(self):
        """The friction coefficient the plan assumed [-]."""
        return float(self.robot["friction"])

    @property
    def duration(self):
        """Time of the last knot [s]."""
        return float(self.t[-1])

    def phase_time(self, name, key):
        """`t_start`/`t_end` of the phase called `name` (push, flight, landing) [s]."""
        for phase in self.phases:
            if phase.get("name") == name:
                return float(phase[key])
        idx = PHASE_NAMES.index(name)
        knots = np.nonzero(self.phase_index == idx)[0]
        if len(knots) == 0:
            raise ValueError(f"plan: no '{name}' phase")
        return float(self.t[knots[0]] if key == "t_start" else self.t[knots[-1] + 1])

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

    def to_dict(self):
        """Plain JSON-ready dict (format srb_jump_plan/1)."""
        out = {"format": self.format, "plan_id": self.plan_id, "robot": _plain(self.robot),
               "gravity": self.gravity.tolist(), "dt": float(self.dt),
               "stand_height": float(self.stand_height)}
        for key in ("t", "position", "euler", "velocity", "omega", "acceleration", "omega_dot",
                    "forces", "in_contact", "foot_positions", "phase_index"):
            out[key] = np.asarray(getattr(self, key)).tolist()
        out["phases"] = _plain(self.phases)
        out["takeoff"] = _plain(self.takeoff)
        out["metrics"] = _plain(self.metrics)
        out["solver"] = _plain(self.solver)
        out["request"] = _plain(self.request)
        return out

    @classmethod
    def from_dict(cls, data):
        """Rebuild a plan from `to_dict()` output; ValueError names a bad field."""
        return load_plan(data)

    def save_json(self, path):
        """Write the plan as JSON (format srb_jump_plan/1)."""
        with open(path, "w", encoding="utf-8") as fh:
            json.dump(self.to_dict(), fh, indent=1)
            fh.write("\n")

    @classmethod
    def load_json(cls, path):
        """Read a plan written by `save_json`."""
        return load_plan(Path(path))

    def summary(self):
        """One-line human summary: rise, flight, peak force, solve time, iterations.

        The rise is the apex over the start (stand) height, the requested `height`; the
        flight rise in brackets is the part above the take-off height.
        """
        m, s = self.metrics, self.solver
        nan = float("nan")
        return (f"rise {m.get('rise', nan) * 100:.1f} cm (flight rise "
                f"{m.get('flight_rise', nan) * 100:.1f} cm from take-off at "
                f"{m.get('takeoff_height', nan) * 100:.1f} cm), flight "
                f"{m.get('flight_time', nan) * 1e3:.0f} ms, peak force "
                f"{m.get('peak_force', nan):.1f} N, solve "
                f"{s.get('solve_time_s', nan) * 1e3:.1f} ms "
                f"({s.get('name', '?')}/{s.get('formulation', '?')}, "
                f"{s.get('iterations', '?')} iterations, {s.get('status', '?')})")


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
        for key in ("t_start", "t_end"):
            _number(phase, key, f"phases[{i}].{key}")
        out.append(phase)
    return out


def load_plan(plan, max_points=None, max_file_bytes=None):
    """Read `plan` into a `JumpPlan`, checking its form; ValueError names the bad field.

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
    if fmt != FORMAT:
        raise ValueError(f"plan: format is {str(fmt)[:40]!r}, expected '{FORMAT}'")
    rob = d.get("robot")
    if not isinstance(rob, dict):
        raise ValueError("plan: missing 'robot' object")
    name = _text(rob, "name", "robot.name")
    names = rob.get("contact_names")
    if not isinstance(names, list) or not names or len(names) > 64 \
            or not all(isinstance(c, str) for c in names):
        raise ValueError(f"plan: robot.contact_names must be a list of 1..64 strings, got "
                         f"{type(names).__name__} {str(names)[:60]}")
    c = len(names)
    n = _length(d, "t", "t", None, max_points) - 1
    if n < 2:
        raise ValueError(f"plan: field 't' needs at least 3 knot times, got {n + 1}")
    t = _array(d, "t", (n + 1,))
    plan_id = d.get("plan_id", "unnamed")
    if not isinstance(plan_id, str):
        raise ValueError(f"plan: plan_id is a {type(plan_id).__name__}, not a string")
    mass = _number(rob, "mass", "robot.mass")
    inertia = _array(rob, "inertia", (3, 3), where="robot.inertia")
    friction = _number(rob, "friction", "robot.friction")
    robot = dict(rob, name=name, mass=mass, inertia=inertia.tolist(), friction=friction,
                 contact_names=list(names))
    extras = {key: d.get(key) if isinstance(d.get(key), dict) else {}
              for key in ("takeoff", "metrics", "solver", "request")}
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
        **extras,
    )
